"""run_task with the real engine on tiny tissues: storage per observable, halves, failures."""
from __future__ import annotations

import json

import numpy as np
import pytest

from spvmpi.ensemble import taskfile, jobspec, runfolder, runner, simulate

ALL_SERIES = {"phi", "q", "energy", "speed"}


def tiny(observables, tmp_path, **kw):
    raw = {"n_cells": [16], "p0": 3.8, "J": [1.0], "seed": 3, "equilibration_steps": 20,
           "production_steps": 60, "segment_steps": 25, "series_every": 4,
           "observables": observables, "frames": {"every": 20}, "output": str(tmp_path / "run")}
    raw.update(kw)
    return jobspec.parse(raw)


@pytest.mark.parametrize("obs", sorted(jobspec.OBSERVABLES))
def test_each_observable_stores_only_what_it_needs(tmp_path, obs):
    need = jobspec.OBSERVABLES[obs]
    others = [o for o in jobspec.OBSERVABLES if o != obs]
    for asked in ([obs], [o for o in others if not (set(jobspec.OBSERVABLES[o].series) & set(need.series))
                          and not (set(jobspec.OBSERVABLES[o].frames) & set(need.frames))]):
        spec = tiny(asked, tmp_path / "_".join(asked)[:40])
        res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
        assert res["status"] == "complete"
        t = jobspec.expand(spec)[0]
        data = taskfile.read_task(taskfile.task_path(res["run_dir"], t.task_id))
        have_series = set(data["series"] or {}) - {"step"}
        have_frames = set(data["frames"] or {}) - {"step"}
        if asked == [obs]:
            assert have_series == set(need.series) and have_frames == set(need.frames)
        else:  # a job not asking for obs stores nothing for it
            assert not (have_series & set(need.series)) and not (have_frames & set(need.frames))
        if not have_frames:
            assert data["frames"] is None  # no /frames group at all
        if not have_series:
            assert data["series"] is None


def _run(task, run_dir, stop_after=None, seed=0):
    seen = {"cells": 0}
    sizes = np.random.default_rng(seed)  # chunks of 1..9 steps: some hold no series sample

    def between(cells):
        seen["cells"] += cells
        return stop_after is not None and seen["cells"] >= stop_after

    return simulate.run_task(task, run_dir, spec_hash="h", between=between,
                             chunk_steps=lambda: int(sizes.integers(1, 10)))


def test_halves_equal_unbroken_run(tmp_path):
    spec = tiny(["phi", "q", "energy", "speed", "msd", "msd_theta"], tmp_path, series_every=6,
                frames={"every": 10, "max_lag": 40, "per_decade": 3})
    task = jobspec.expand(spec)[0]
    full = simulate.run_task(task, tmp_path / "a", spec_hash="h")  # one call per segment
    assert full.status == "done"
    half = _run(task, tmp_path / "b", stop_after=task.cost // 2, seed=1)
    assert half.status == "interrupted"
    assert taskfile.load_checkpoint(taskfile.checkpoint_path(tmp_path / "b", task.task_id))[0] is not None
    again = _run(task, tmp_path / "b", seed=2)
    assert again.status == "done" and 0 < again.cell_steps < task.cost
    A = taskfile.read_task(taskfile.task_path(tmp_path / "a", task.task_id))
    B = taskfile.read_task(taskfile.task_path(tmp_path / "b", task.task_id))
    for g in ("series", "frames"):
        assert set(A[g]) == set(B[g])
        for k in A[g]:
            assert np.array_equal(A[g][k], B[g][k]), (g, k)
    assert A["frames"]["step"][0] == 0 and A["frames"]["step"][-1] == task.production_steps
    st = A["series"]["step"]  # production steps whose absolute step is a multiple of 6
    assert st.dtype == np.int64 and st[0] == 4 and np.all((st + 20) % 6 == 0) and st[-1] < 60
    assert not taskfile.checkpoint_path(tmp_path / "b", task.task_id).exists()


def test_failed_task_recorded_and_job_goes_on(tmp_path, monkeypatch):
    spec = tiny(["phi"], tmp_path, J=[0.0, 1.0])
    real = simulate._engine

    def engine():
        Tissue, MP = real()

        class Bad(Tissue):
            def advance(self, params, *a, **k):
                if params.J > 0 and self.step >= 10:  # not in the warm-up
                    raise FloatingPointError("non-finite state (test)")
                return super().advance(params, *a, **k)
        return Bad, MP

    monkeypatch.setattr(simulate, "_engine", engine)
    res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    assert res["status"] == "failed" and res["counts"] == {"done": 1, "failed": 1, "pending": 0, "interrupted": 0}
    t_bad = [t for t in jobspec.expand(spec) if t.params["J"] > 0][0]
    d = taskfile.read_task(taskfile.task_path(res["run_dir"], t_bad.task_id))
    assert d["attrs"]["status"] == "failed" and "non-finite state" in d["attrs"]["reason"]
    summ = taskfile.read_summary(res["run_dir"])
    assert {r["status"] for r in summ["tasks"]} == {"done", "failed"}
    # resume: nothing is recomputed
    monkeypatch.setattr(simulate, "_engine", real)
    again = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    assert again["n_run"] == 0


def test_task_file_attrs(tmp_path):
    spec = tiny(["phi", "q"], tmp_path)
    res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    t = jobspec.expand(spec)[0]
    a = taskfile.read_task(taskfile.task_path(res["run_dir"], t.task_id))["attrs"]
    for k in ("task_id", "grid_index", "p0", "J", "v0", "Dr", "KA", "KP", "A0", "mu", "n_cells",
              "box_size", "dt", "scheme", "equilibration_steps", "production_steps", "replica",
              "seed_entropy", "spawn_key", "spvmpi_version", "numpy_version", "numba_version",
              "h5py_version", "wall_time_s", "cell_steps_per_s", "flips", "substeps", "rebuilds",
              "status", "reason", "observables"):
        assert k in a, k
    assert list(a["spawn_key"]) == list(t.spawn_key) and a["seed_entropy"] == 3
    assert a["spec_hash"] == jobspec.spec_hash(spec) and a["task_id"] == "N16_p0=3.8_J=1_r0"
    assert a["box_size"] == 4.0 and a["status"] == "done"
    row = taskfile.read_summary(res["run_dir"])["tasks"][0]
    assert row["mean_phi"] is not None and row["mean_q"] is not None
    prov = json.loads(a["provenance"])
    # a serial run: one rank; the MPI library is named only when mpi4py.MPI was already started in
    # this process (by another test), and a None value is left out of the flat attributes
    from spvmpi.provenance import provenance

    assert prov["mpi_size"] == 1 and prov["mpi_library"] == provenance()["mpi_library"]
    assert ("mpi_library" in a) == (prov["mpi_library"] is not None)
    assert a["host"] == prov["host"] and a["python_version"] and a["scipy_version"]


def test_every_dataset_has_units_description_and_a_step_scale(tmp_path):
    import h5py

    from spvmpi.engine.series import SERIES

    spec = tiny(["phi", "q", "energy", "msd", "msd_theta"], tmp_path)
    res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    path = taskfile.task_path(res["run_dir"], jobspec.expand(spec)[0].task_id)
    with h5py.File(path, "r") as f:
        seen = []
        f.visititems(lambda name, obj: seen.append(name) if isinstance(obj, h5py.Dataset) else None)
        assert len(seen) > 15 and any(n.startswith("state/") for n in seen)
        for name in seen:
            ds = f[name]
            assert ds.attrs["units"] and ds.attrs["description"], name
        assert f["series/phi"].attrs["description"] == SERIES["phi"].description
        assert f["series/energy"].attrs["units"] == SERIES["energy"].units
        assert f["frames/positions"].attrs["units"] == "sqrt(A0)"
        for g, dim in (("series", "step"), ("frames", "frame")):
            assert f[f"{g}/step"].is_scale
            for k in f[g]:
                if k != "step":
                    assert f[g][k].dims[0].label == dim and f[g][k].dims[0][0] == f[f"{g}/step"], (g, k)
        assert [d.label for d in f["frames/positions"].dims] == ["frame", "cell", "xy"]
    # attributes are not data: the file still passes its checksums and identity checks
    assert runfolder.finished_file_problem(path, jobspec.expand(spec)[0], jobspec.spec_hash(spec)) is None


def test_status_command_and_resume_is_noop(tmp_path, capsys):
    from spvmpi import cli

    spec = tiny(["phi", "q"], tmp_path, J=[0.0, 0.5])
    res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    assert res["status"] == "complete" and res["n_run"] == 2
    assert cli.main(["status", res["run_dir"]]) == 0
    out = capsys.readouterr().out
    assert "2 tasks: 2 done, 0 failed, 0 interrupted, 0 pending" in out and "N16_p0=3.8_J=0.5_r0" in out
    files = sorted((tmp_path / "run" / "tasks").glob("*.h5"))
    stamp = [(f.stat().st_mtime_ns, f.read_bytes()) for f in files]
    again = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    assert again["n_run"] == 0 and [(f.stat().st_mtime_ns, f.read_bytes()) for f in files] == stamp
    assert cli.main(["status", str(tmp_path / "nowhere")]) == 2


def test_kill_between_task_file_and_row_is_repaired(tmp_path):
    spec = tiny(["phi", "q"], tmp_path, J=[0.0, 0.5])
    res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    run_dir = tmp_path / "run"
    t = jobspec.expand(spec)[1]
    row = taskfile.read_rows(run_dir)[t.task_id]
    (run_dir / "status" / f"{t.task_id}.json").unlink()  # as if killed before the row
    ck = taskfile.checkpoint_path(run_dir, t.task_id)
    ck.parent.mkdir(exist_ok=True)
    ck.write_bytes(b"stale")  # ... and before the checkpoint was removed
    again = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    assert again["n_run"] == 0 and again["counts"]["done"] == 2 and not ck.exists()
    rebuilt = taskfile.read_rows(run_dir)[t.task_id]
    assert rebuilt["mean_phi"] == row["mean_phi"] and rebuilt["status"] == "done"
    assert res["status"] == "complete"


def test_grown_run_reuses_finished_tasks_and_equals_a_fresh_run(tmp_path):
    """A job with a new p0 value and a new replica on the same folder runs only the new tasks;
    the old task files are untouched (bytes) and the folder equals a fresh run of the grown job."""
    small = tiny(["phi", "q"], tmp_path, p0=[3.8], replicas=1, production_steps=40)
    grown = tiny(["phi", "q"], tmp_path, p0=[3.7, 3.8], replicas=2, production_steps=40)
    runner.run_job(small, use_mpi=False, progress=False, install_signals=False)
    before = {p.name: p.read_bytes() for p in taskfile.task_files(tmp_path / "run")}
    res = runner.run_job(grown, use_mpi=False, progress=False, install_signals=False)
    assert res["status"] == "complete" and res["n_run"] == 3
    after = {p.name: p.read_bytes() for p in taskfile.task_files(tmp_path / "run")}
    assert all(after[k] == v for k, v in before.items()) and len(after) == 4
    fresh = runner.run_job(grown, output=tmp_path / "fresh", use_mpi=False, progress=False,
                           install_signals=False)
    for p in taskfile.task_files(fresh["run_dir"]):
        a, b = taskfile.read_task(p), taskfile.read_task(tmp_path / "run" / "tasks" / p.name)
        assert a["frames"] is None and b["frames"] is None
        assert set(a["series"]) == set(b["series"]) == {"step", "phi", "q"}
        assert all(np.array_equal(a["series"][k], b["series"][k]) for k in a["series"])
    other = tiny(["phi", "q"], tmp_path, p0=[3.8], replicas=1, production_steps=40, seed=4)
    with pytest.raises(jobspec.JobSpecError, match="differs in: seed"):
        runner.run_job(other, use_mpi=False, progress=False, install_signals=False)


def _datasets(path):
    """Every dataset of a task file (series, frames, final state) as {group/name: value}."""
    data = taskfile.read_task(path)
    return {f"{g}/{k}": v for g in (*taskfile.GROUPS, taskfile.STATE) for k, v in (data[g] or {}).items()}


def _same_datasets(a, b):
    assert set(a) == set(b)
    for k in a:
        assert (a[k] == b[k]) if isinstance(a[k], str) else np.array_equal(a[k], b[k]), k


def test_extended_run_equals_one_long_run(tmp_path):
    """production_steps 40 -> 100 on the same folder continues the finished task from its
    stored final state: series, frames and final state bit-identical to a fresh 100-step run."""
    kw = dict(observables=["phi", "q", "msd"], frames={"every": 20, "max_lag": 30, "per_decade": 3},
              series_every=3, segment_steps=17)
    short, long_ = tiny(tmp_path=tmp_path, production_steps=40, **kw), tiny(tmp_path=tmp_path, production_steps=100, **kw)
    def run(spec, **o):
        return runner.run_job(spec, use_mpi=False, progress=False, install_signals=False, **o)

    assert run(short)["status"] == "complete"
    t = jobspec.expand(long_)[0]
    path = taskfile.task_path(tmp_path / "run", t.task_id)
    assert taskfile.read_state(path)["step"] == 20 + 40  # the final state is kept
    # the progress line's ETA prices only the 60 steps left, not the whole 120 (it counts
    # the cell-steps integrated now); a task never started is priced whole
    assert runfolder.remaining_cost(t, tmp_path / "run") == 16 * 60 == t.cost - 16 * 60
    assert runfolder.remaining_cost(t, tmp_path / "elsewhere") == t.cost
    res = run(long_)
    assert res["status"] == "complete" and res["n_run"] == 1 and res["cell_steps"] == 16 * 60
    assert "extended from production_steps = 40" in taskfile.read_attrs(path)["notes"]
    fresh = run(long_, output=tmp_path / "fresh")
    _same_datasets(_datasets(path), _datasets(taskfile.task_path(fresh["run_dir"], t.task_id)))
    assert run(long_)["n_run"] == 0  # nothing left
    with pytest.raises(jobspec.JobSpecError, match="^production_steps: may only grow"):
        run(short)
    other = tiny(tmp_path=tmp_path, production_steps=200, **{**kw, "frames": {"every": 10}})
    with pytest.raises(jobspec.JobSpecError, match="^frames: .*must contain the finished tasks' frames"):
        run(other)


def _init_file(path, n=16, box=None, seed=5):
    from spvmpi import ModelParams, Tissue
    from spvmpi.io.gsd import tissue_to_gsd

    t = Tissue.random(n, seed=seed, box_size=box)
    t.advance(ModelParams(p0=3.8, J=1.0), 7, dt=0.01, seed=1)  # unwrapped centres, step 7
    return tissue_to_gsd(t, path), t


def test_tasks_start_from_the_init_gsd_file(tmp_path, capsys):
    pytest.importorskip("gsd.hoomd")
    from spvmpi import Tissue

    path, t = _init_file(tmp_path / "init.gsd")
    spec = tiny(["phi", "msd", "msd_theta"], tmp_path, init=str(path), equilibration_steps=0, production_steps=20,
                replicas=2)
    assert spec.init_sha256 and "init_sha256" in jobspec.settings(spec) and "init" not in jobspec.settings(spec)
    res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    assert res["status"] == "complete"
    start = Tissue(t.unwrapped_positions, 4.0, theta=t.theta)
    finals = []
    for task in jobspec.expand(spec):  # both replicas start there (their noise differs)
        fr = taskfile.read_task(taskfile.task_path(res["run_dir"], task.task_id))["frames"]
        assert fr["step"][0] == 0 and np.array_equal(fr["positions"][0], start.unwrapped_positions)
        assert np.array_equal(fr["theta"][0], t.theta)
        finals.append(fr["positions"][-1])
    assert not np.array_equal(*finals)
    # a changed file is a different job: refused on resume, naming the hash
    _init_file(path, seed=6)
    with pytest.raises(jobspec.JobSpecError, match="differs in: init_sha256"):
        runner.run_job(jobspec.parse({**_raw(spec), "init": str(path)}), use_mpi=False, progress=False,
                       install_signals=False)


def _raw(spec):
    return {"n_cells": list(spec.n_cells), "p0": 3.8, "J": [1.0], "seed": 3, "equilibration_steps": 0,
            "production_steps": 20, "segment_steps": 25, "series_every": 4, "replicas": 2,
            "observables": ["phi", "msd", "msd_theta"], "frames": {"every": 20}, "output": spec.output}


@pytest.mark.parametrize("change, field, words", [
    ({"n_cells": [25]}, "init", "holds N = 16 cells; the job's n_cells must be [16]"),
    ({"init_frame": 3}, "init_frame", "frame must be in [-1, 1)"),
    ({"box": 5.0}, "init", "box of side 5; the tasks' box for N = 16 has side sqrt(N) = 4"),
    ({"init": "missing.gsd"}, "init", "cannot read"),
    ({"init": "job.toml"}, "init", "not a readable GSD file"),
])
def test_bad_init_refused_with_one_line_nothing_written(tmp_path, capsys, change, field, words):
    pytest.importorskip("gsd.hoomd")
    from spvmpi import cli

    _init_file(tmp_path / "init.gsd", box=change.pop("box", None))
    lines = ['n_cells = %s' % change.pop("n_cells", [16]), 'p0 = 3.8', 'J = 1.0', 'seed = 1',
             'production_steps = 20', f'output = "{tmp_path / "out"}"', '[system]',
             'init = "%s"' % change.pop("init", "init.gsd")]
    lines += [f"{k} = {v}" for k, v in change.items()]
    (tmp_path / "job.toml").write_text("\n".join(lines) + "\n")
    assert cli.main(["run", str(tmp_path / "job.toml"), "--no-mpi"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {field}: ") and words in err and "\n" not in err, err
    assert not (tmp_path / "out").exists()


def test_summary_csv_has_every_recorded_observable_with_its_error(tmp_path):
    import csv

    from spvmpi.analysis.stats import time_average, variance_error

    spec = tiny(["phi", "chi_phi", "q", "energy", "speed"], tmp_path, production_steps=400, series_every=2)
    res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
    (row,) = csv.DictReader((tmp_path / "run" / "summary.csv").open())
    series = taskfile.read_task(taskfile.task_path(res["run_dir"], row["task_id"]))["series"]
    for s in ("phi", "q", "energy", "speed"):
        assert float(row[f"mean_{s}"]) == float(np.mean(series[s]))
        assert float(row[f"mean_{s}_err"]) == time_average(series[s]).err > 0
    assert float(row["chi_phi"]) == 16 * float(np.var(series["phi"]))
    assert float(row["chi_phi_err"]) == variance_error(series["phi"], 16)["sem"] > 0
    only_q = tiny(["q"], tmp_path / "q")
    runner.run_job(only_q, use_mpi=False, progress=False, install_signals=False)
    (row,) = csv.DictReader((tmp_path / "q" / "run" / "summary.csv").open())
    assert row["mean_q"] and row["mean_q_err"] and row["mean_phi"] == row["chi_phi_err"] == ""  # not recorded
