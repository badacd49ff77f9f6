"""Task files, checkpoints, summary: atomic writes, layout, round trips; scheduling plan."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from spvmpi.ensemble import taskfile as taskfile, runner
from spvmpi.io.atomic import atomic_write


def test_atomic_write_keeps_old_file_on_error(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(p) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert p.read_text() == "old"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]  # no temporary left behind
    with atomic_write(p, keep_previous=True) as tmp:
        tmp.write_text("new")
    assert p.read_text() == "new" and (tmp_path / "a.txt.prev").read_text() == "old"


def test_task_file_layout(tmp_path):
    n_f, n = 3, 16
    series = {"step": np.arange(0, 50, 10), "phi": np.linspace(0, 1, 5), "q": np.full(5, 3.9)}
    frames = {"step": np.array([0, 10, 20]), "positions": np.random.default_rng(0).random((n_f, n, 2))}
    attrs = {"task_id": "N0_p000_J000_r000", "grid_index": np.zeros(10, np.int64), "p0": 3.8,
             "n_cells": n, "status": "done", "reason": "", "observables": ["phi", "q", "msd"]}
    path = taskfile.write_task(tmp_path / "tasks" / "t.h5", attrs, series, frames)
    with h5py.File(path, "r") as f:
        assert f["series/step"].dtype == np.int64 and f["series/phi"].dtype == np.float64
        assert f["frames/positions"].shape == (n_f, n, 2) and f["frames/step"].dtype == np.int64
        assert "theta" not in f["frames"]  # only the fields asked for
        assert f.attrs["status"] == "done" and f.attrs["n_cells"] == n
        assert list(f.attrs["observables"]) == ["phi", "q", "msd"]
    back = taskfile.read_task(path)
    assert back["attrs"]["task_id"] == "N0_p000_J000_r000"
    assert np.array_equal(back["frames"]["positions"], frames["positions"])
    assert taskfile.task_status(path) == "done"
    assert taskfile.task_status(tmp_path / "missing.h5") is None
    taskfile.write_task(tmp_path / "u.h5", {"status": "done"}, None, None)
    with h5py.File(tmp_path / "u.h5", "r") as f:
        assert "series" not in f and "frames" not in f


def test_checkpoint_round_trip_and_prev(tmp_path):
    rng = np.random.default_rng(3)
    rng.standard_normal(5)
    state = {"x": rng.random((8, 2)), "step": np.int64(40), "box_size": np.float64(4.0),
             "counters": np.array([1, 2, 3]), "n": 7, "name": "abc"}
    acc = {"series_step": np.arange(4), "series_phi": rng.random(4)}
    meta = {"step": 40, "rng_state": json.dumps(rng.bit_generator.state), "task_id": "t"}
    p = tmp_path / "checkpoints" / "t.h5"
    taskfile.save_checkpoint(p, state, acc, meta)
    ck, notes = taskfile.load_checkpoint(p)
    assert notes == []
    for k, v in state.items():
        assert type(ck["state"][k]) is type(v) or isinstance(ck["state"][k], np.ndarray)
        assert np.array_equal(ck["state"][k], v)
    assert ck["state"]["n"] == 7 and ck["state"]["name"] == "abc"
    assert np.array_equal(ck["acc"]["series_phi"], acc["series_phi"])
    st = json.loads(ck["meta"]["rng_state"])
    r2 = np.random.Generator(np.random.PCG64())
    r2.bit_generator.state = st
    assert np.array_equal(r2.random(3), rng.random(3))
    # second save keeps the first as .prev; a corrupt main file falls back to .prev
    taskfile.save_checkpoint(p, dict(state, step=np.int64(80)), acc, dict(meta, step=80))
    assert p.with_name("t.h5.prev").exists()
    p.write_bytes(b"garbage")
    ck, notes = taskfile.load_checkpoint(p)
    assert ck["meta"]["step"] == 40 and len(notes) == 1 and notes[0].startswith("t.h5: unreadable")
    taskfile.remove_checkpoint(p)
    assert taskfile.load_checkpoint(p) == (None, [])


def test_summary_files(tmp_path):
    rows = [{"task_id": "a", "status": "done", "mean_phi": 0.5, "p0": 3.8},
            {"task_id": "b", "status": "failed", "reason": "SimulationError: x"}]
    taskfile.write_summary(tmp_path, rows, {"name": "j"})
    assert taskfile.read_summary(tmp_path)["tasks"][1]["status"] == "failed"
    lines = (tmp_path / "summary.csv").read_text().splitlines()
    assert lines[0].startswith("task_id,status") and len(lines) == 3
    taskfile.write_row(tmp_path, rows[0])
    assert taskfile.read_rows(tmp_path)["a"]["mean_phi"] == 0.5


# ---------------------------------------------------------------- scheduling logic (fake costs)
def test_schedule_equal_tasks_balance():
    plan = runner.plan_schedule([1.0] * 8, 2)
    assert plan["loads"] == [4.0, 4.0] and plan["makespan"] == plan["ideal"]
    assert sorted(plan["assignment"]).count(0) == 4


def test_schedule_largest_first_bound():
    rng = np.random.default_rng(1)
    for m in (2, 3, 7):
        costs = sorted(rng.integers(1, 100, 40).tolist(), reverse=True)
        plan = runner.plan_schedule(costs, m)
        opt_lb = max(max(costs), sum(costs) / m)
        assert plan["makespan"] <= (4 / 3 - 1 / (3 * m)) * opt_lb + 1e-9 or plan["makespan"] <= opt_lb + max(costs)
        assert sum(plan["loads"]) == pytest.approx(sum(costs))


def test_order_tasks_largest_first_stable():
    from spvmpi.ensemble import jobspec

    spec = jobspec.parse({"n_cells": [16, 64], "p0": [3.8, 3.9], "J": 0.0, "seed": 1,
                          "production_steps": 10, "output": "o"})
    order = runner.order_tasks(jobspec.expand(spec))
    assert [t.n_cells for t in order] == [64, 64, 16, 16]
    assert [t.task_id for t in order][:2] == ["N64_p0=3.8_J=0_r0", "N64_p0=3.9_J=0_r0"]
