"""The [refine] onset line over several sizes (spvmpi.refine.onset): the round logic on
synthetic Binder curves with a known J_c(∞), the stop rule (only when J_c(∞) reaches its target
with the spacing the target needs), bad onset lines refused with exit 2, and a tiny real run."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from spvmpi import cli
from spvmpi.refine import onset

BASE = """name = "onset"
n_cells = {sizes}
seed = 3
equilibration_steps = 200
production_steps = {prod}
series_every = 2
observables = ["polarisation"]
output = "{out}"
[refine]
"""
GOOD = {"onset_p0": "3.1", "onset_J": "[0.0, 3.0]", "onset_target": "0.3",
        "onset_initial_points": "4", "budget_cell_steps": "1e9", "max_rounds": "3"}


def _job(tmp_path: Path, sizes="[16, 25]", prod=600, **over) -> Path:
    keys = {**GOOD, **over}
    body = "".join(f"{k} = {v}\n" for k, v in keys.items() if v is not None)
    p = tmp_path / "job.toml"
    p.write_text(BASE.format(sizes=sizes, prod=prod, out=tmp_path / "run") + body)
    return p


XC = 1.0
SIZES = (64, 256, 1024)


def _synthetic(noise=0.01, corr=0.0, seed=0):
    """measure(line) of Binder curves U = 1/3 + (1/6)(1 + tanh(z/2)) (+ corr N^-1/2 e^{-z²}),
    z = (J − 1)√N, each point with error noise/√replicas and a fixed draw of that noise."""
    def measure(line):
        vals = {}
        for n in SIZES:
            for x, r in line.points.items():
                z = (x - XC) * math.sqrt(n)
                u = 1 / 3 + (1 + math.tanh(z / 2)) / 6 + corr * n ** -0.5 * math.exp(-z * z)
                e = noise / math.sqrt(r)
                g = np.random.default_rng([seed, n, int(round(x * 1e6)), r])
                vals[(n, x)] = (u + e * g.standard_normal(), e)
        return onset.measure(line, SIZES, vals, n_boot=100)
    return measure


def _os(**over):
    base = dict(p0=3.1, bracket=(0.5, 1.5), target=0.01, budget=1e15, initial_points=5,
                resolution=1e-4, replicas=1, crossing_replicas=4, max_replicas=64, max_rounds=30)
    return onset.OnsetSpec(**(base | over))


class _Spec:
    n_cells = SIZES
    total_steps = 1000


def test_rounds_converge_on_the_known_onset():
    """The line places points around the crossing until the spacing is ≤ target·√6, adds
    replicas until J_c(∞)'s total error is ≤ target, and then contains the known J_c = 1."""
    os_ = _os()
    ran = []
    rep = onset.onset_rounds(_Spec, os_, lambda line: ran.append(dict(line.points)) or "complete",
                             _synthetic())
    row = rep["lines"][0]
    assert row["status"] == "target", row
    assert row["err"] <= os_.target
    assert row["spacing"] <= os_.h_target + 1e-12
    assert abs(row["value"] - XC) < 3 * row["err"]
    assert all(row["points"][repr(x)] >= os_.crossing_replicas for x in row["fixing"])
    assert len(ran) == rep["rounds"] >= 3
    # it stopped the first round its total error was within the target, not before
    assert all(h["err"] > os_.target for h in rep["history"][:-1] if h["round"] < 2)


def test_a_drift_across_sizes_stops_as_systematic():
    """A correction to scaling moves the small pairs' crossings: replicas cannot bring J_c(∞)'s
    systematic error below the target, so the line stops as "systematic", with J_c = 1 inside
    its stated error."""
    os_ = _os()
    rep = onset.onset_rounds(_Spec, os_, lambda line: "complete", _synthetic(corr=0.3))
    row = rep["lines"][0]
    assert row["status"] == "systematic", row
    assert row["err_sys"] > os_.target and row["err_stat"] <= 0.5 * row["err_sys"]
    assert abs(row["value"] - XC) < 2 * row["err"]


def test_no_stop_while_the_spacing_is_coarse():
    """A tiny point error with a coarse grid: J_c's error is already below target at round 0,
    but the line refines the spacing before it may stop."""
    os_ = _os(target=0.05, initial_points=4, bracket=(0.7, 1.3))
    rep = onset.onset_rounds(_Spec, os_, lambda line: "complete", _synthetic(noise=1e-4))
    hist = rep["history"]
    assert hist[0]["err"] < os_.target and rep["rounds"] > 1
    assert rep["lines"][0]["status"] == "target" and rep["lines"][0]["spacing"] <= os_.h_target


def test_budget_stops_the_line():
    os_ = _os(budget=5 * sum(SIZES) * 1000 * 1.5)
    rep = onset.onset_rounds(_Spec, os_, lambda line: "complete", _synthetic())
    assert rep["lines"][0]["status"] == "budget"
    assert rep["cell_steps"] <= os_.budget


def test_no_crossing_in_round_0_is_refused():
    from spvmpi.ensemble.jobspec import JobSpecError

    with pytest.raises(JobSpecError, match="refine.onset_J"):
        onset.onset_rounds(_Spec, _os(bracket=(2.0, 3.0)), lambda line: "complete", _synthetic())


@pytest.mark.parametrize("sizes, over, field", [
    ("[16]", {}, "n_cells"),
    ("[16, 25]", {"onset_J": '{16 = [0.0, 1.0], 25 = [2.0, 3.0]}'}, "refine.onset_J"),
    ("[16, 25]", {"onset_J": '{16 = [0.0, 1.0]}'}, "refine.onset_J"),
    ("[16, 25]", {"onset_target": "1e-5"}, "refine.onset_target"),
    ("[16, 25]", {"onset_target": "0"}, "refine.onset_target"),
    ("[16, 25]", {"onset_initial_points": "3"}, "refine.onset_initial_points"),
    ("[16, 25]", {"flock_p0": "[3.1]"}, "refine.flock_p0"),
    ("[16, 25]", {"budget_cell_steps": "10"}, "refine.budget_cell_steps"),
])
def test_bad_onset_line_exits_2_and_writes_nothing(tmp_path, capsys, sizes, over, field):
    job = _job(tmp_path, sizes=sizes, **over)
    for extra in ([], ["--dry-run"]):
        assert cli.main(["run", str(job), "--no-mpi", *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: {field}:"), err
    assert not (tmp_path / "run").exists()


def test_common_part_of_per_size_brackets_is_the_bracket(tmp_path):
    job = _job(tmp_path, onset_J='{16 = [0.0, 3.0], 25 = [0.5, 4.0]}')
    spec, os_ = onset.load(str(job))
    assert os_.bracket == (0.5, 3.0) and spec.n_cells == (16, 25)
    assert spec.grid["J"] == tuple(np.linspace(0.5, 3.0, 4).round(6))


def test_tiny_real_run_end_to_end(tmp_path, monkeypatch, capsys):
    """N = 16 and 25 on the real engine: round 0, then new J values placed at BOTH sizes, the
    report written, and a rerun that reuses every task file and gives the same report. At this
    size and run length U_P is too noisy for a significant crossing, so the test lowers the
    significance threshold (the mechanics are under test here, the statistics above)."""
    from spvmpi.analysis import fss

    monkeypatch.setattr(fss, "MIN_CHANGE_Z", 0.0)
    job = _job(tmp_path, prod=400, onset_J="[0.0, 1.5]", onset_target="0.2",
               max_rounds="2", replicas="2")
    assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 0
    rep = json.loads((tmp_path / "run" / "refine.json").read_text())
    row = rep["lines"][0]
    assert rep["rounds"] == 2 and len(rep["history"]) == 2
    assert row["sizes"] == [16, 25] and len(row["points"]) > 4  # round 1 added J values
    tasks = {p.stem for p in (tmp_path / "run" / "tasks").glob("*.h5")}
    for J, reps in row["points"].items():
        for n in (16, 25):
            for r in range(reps):
                tag = onset.jobspec.value_tag(float(J))
                assert f"N{n}_p0=3.1_J={tag}_r{r}" in tasks
    mtimes = {p: p.stat().st_mtime_ns for p in (tmp_path / "run" / "tasks").glob("*.h5")}
    assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 0
    again = json.loads((tmp_path / "run" / "refine.json").read_text())
    assert {k: v for k, v in again.items() if k != "run_dir"} == {k: v for k, v in rep.items() if k != "run_dir"}
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    assert "J_c(inf; p0=3.1)" in capsys.readouterr().out
