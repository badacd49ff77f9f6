"""The [refine] job mode: round logic on synthetic lines with a known answer, budget and stop
rules, the a-priori estimate, and bad input (exit 2, nothing written)."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from spvmpi import cli
from spvmpi.ensemble import jobspec
from spvmpi.refine import onset
from spvmpi.refine import plan as refine, run as refine_run
from spvmpi.ensemble.jobspec import JobSpecError
from refine_jobs import BASE, GOOD  # noqa: E402


def _job(tmp_path: Path, **over) -> Path:
    keys = {**GOOD, **over}
    body = "".join(f"{k} = {v}\n" for k, v in keys.items() if v is not None)
    p = tmp_path / "job.toml"
    p.write_text(BASE.format(out=tmp_path / "run") + body)
    return p


def _rs(**over) -> refine.RefineSpec:
    base = dict(J=(0.0,), p0=(3.0, 4.2), target=0.005, budget=1e12, replicas=1, crossing_replicas=4,
                max_replicas=16, initial_points=3, resolution=1e-4)
    return refine.RefineSpec(**(base | over))


def _synthetic(log_d, rel_err=0.05, peak=None):
    """measure(lines) of a known curve: D_self(p0) = 10**log_d(p0) with a relative error
    rel_err/√replicas (p_c lines); χ(J) = peak(J) with error 0.02/√replicas (J_flock lines)."""
    def measure(lines):
        out = []
        for ln in lines:
            if ln.kind == "p_c":
                vals = {x: (10 ** log_d(x), rel_err * 10 ** log_d(x) / math.sqrt(r)) for x, r in ln.points.items()}
            else:
                vals = {x: (peak(x), 0.02 / math.sqrt(r)) for x, r in ln.points.items()}
            out.append(refine.measure_line(ln, vals, n_boot=200))
        return out
    return measure


def _spec(tmp_path):
    spec, _ = refine_run.load(str(_job(tmp_path)))
    return spec


@pytest.mark.parametrize("log_d, p_c", [
    (lambda x: -3 + 4.0 * (x - 3.81), 3.81),                   # log-linear: the secant is exact
    (lambda x: -3 + 3.0 * np.tanh(2.5 * (x - 3.655)), 3.655),  # curved: interpolation error matters
])
def test_rounds_converge_on_a_known_crossing(tmp_path, log_d, p_c):
    rs = _rs()
    rep = refine_run.refine_rounds(_spec(tmp_path), rs, lambda lines: "complete", _synthetic(log_d))
    (row,) = rep["lines"]
    assert row["status"] == "target"
    assert row["err"] <= rs.target
    assert abs(row["value"] - p_c) <= 3 * row["err"]
    # the points that fix the crossing carry the replicas policy, the others do not
    assert all(row["points"][repr(x)] >= rs.crossing_replicas for x in row["fixing"])
    assert sum(1 for n in row["points"].values() if n >= rs.crossing_replicas) <= 4
    # every added value is canonical (6 decimals) and inside the bracket
    assert all(float(k) == round(float(k), 6) and 3.0 <= float(k) <= 4.2 for k in row["points"])
    assert rep["ratio"] > 1


def test_rounds_locate_a_chi_peak():
    # issue 15's rules: a broad peak (width 0.6) is fixed by three points far apart; under
    # rules 2 the spacing must come down to target·√6 = 0.049, where a peak this broad cannot
    # be read to 0.02 from points with 2 % errors (test_rules2_* below)
    rs = _rs(J=(), flock_p0=(3.1,), flock_J=(0.0, 4.0), flock_target=0.02, flock_resolution=1e-3,
             initial_points=5, rules=1)
    measure = _synthetic(None, peak=lambda J: math.exp(-(J - 1.37) ** 2 / (2 * 0.6 ** 2)))
    rep = refine_run.refine_rounds(_fake_spec(), rs, lambda lines: "complete", measure)
    (row,) = rep["lines"]
    assert row["status"] == "target" and row["err"] <= 0.02
    assert abs(row["value"] - 1.37) <= 3 * row["err"] + 0.01


def _fake_spec():
    from spvmpi.ensemble import jobspec

    return jobspec.parse({"n_cells": 16, "p0": 3.1, "J": 0.0, "seed": 1, "production_steps": 100,
                          "output": "unused"})


def test_rounds_are_a_function_of_the_results_only(tmp_path):
    """Two refinements of the same curve plan the same points; a different curve other points."""
    spec = _spec(tmp_path)
    f = lambda x: -3 + 3.0 * np.tanh(2.5 * (x - 3.7))  # noqa: E731
    a = refine_run.refine_rounds(spec, _rs(), lambda ls: "complete", _synthetic(f))
    b = refine_run.refine_rounds(spec, _rs(), lambda ls: "complete", _synthetic(f))
    c = refine_run.refine_rounds(spec, _rs(), lambda ls: "complete", _synthetic(lambda x: f(x - 0.05)))
    assert a["lines"][0]["points"] == b["lines"][0]["points"]
    assert a["lines"][0]["points"] != c["lines"][0]["points"]


def test_budget_stops_the_line_and_says_so(tmp_path):
    spec = _spec(tmp_path)
    per_task = spec.n_cells[0] * spec.total_steps
    rs = _rs(budget=5 * per_task)
    rep = refine_run.refine_rounds(spec, rs, lambda ls: "complete",
                                   _synthetic(lambda x: -3 + 4.0 * (x - 3.81)))
    assert rep["lines"][0]["status"] == "budget"
    assert rep["cell_steps"] <= rs.budget


def test_interrupted_round_returns_the_runner_status(tmp_path):
    rep = refine_run.refine_rounds(_spec(tmp_path), _rs(), lambda ls: "interrupted",
                                   _synthetic(lambda x: -3 + x))
    assert rep["status"] == "interrupted" and rep["rounds"] == 0


def test_a_bracket_that_does_not_bracket_is_named_after_round_0(tmp_path):
    with pytest.raises(JobSpecError, match=r"refine\.p0: \[3, 4\.2\] does not bracket p_c\(J=0\)"):
        refine_run.refine_rounds(_spec(tmp_path), _rs(), lambda ls: "complete",
                                 _synthetic(lambda x: -1.0))  # liquid everywhere


def test_a_round_is_one_spec_of_every_line_s_points(tmp_path):
    """A round's spec shares the job's settings (same spec hash: one run folder); its tasks are
    exactly the lines' tasks, a point shared by two lines once, at the larger replica count;
    it survives job.json (canonical form) unchanged, and counts its tasks without expanding."""
    from spvmpi.ensemble import estimate, jobspec

    spec = _spec(tmp_path)
    pc, fl = refine.make_lines(_rs(J=(1.0,), flock_p0=(3.6,), flock_J=(0.0, 2.0)))
    pc.points[3.5] = 4
    fl.points[1.0] = 2                               # (p0, J) = (3.6, 1): also a point of pc
    rs = refine_run.round_spec(spec, [pc, fl])
    assert jobspec.spec_hash(rs) == jobspec.spec_hash(spec)
    tasks = [t.task_id for t in jobspec.expand(rs)]
    assert sorted(tasks) == sorted([f"N16_p0={x}_J=1_r0" for x in ("3", "4.2")]
                                   + [f"N16_p0=3.5_J=1_r{r}" for r in range(4)]
                                   + [f"N16_p0=3.6_J=1_r{r}" for r in range(2)]
                                   + [f"N16_p0=3.6_J={j}_r0" for j in ("0", "2")])
    assert estimate.count_tasks(rs) == len(tasks)
    back = jobspec.from_canonical(jobspec.canonical(rs), rs.output, rs.name)
    assert back == rs


@pytest.mark.parametrize("rules, confirmation", [(1, 0), (2, 2 * 4)])
def test_estimate_is_cheaper_than_the_grid_of_the_same_precision(rules, confirmation):
    rs = _rs(rules=rules)
    e = refine.estimate_tasks(refine.make_lines(rs)[0], rs)
    # spacing target·√6 = 0.0122 over 1.2: 100 grid points, 4 replicas each
    assert e["grid_points"] == math.ceil(1.2 / (0.005 * math.sqrt(6))) + 1
    assert e["grid"] == 4 * e["grid_points"]
    # rules 2 add the confirmation round: 4 more replicas at the 2 fixing points
    assert e["adaptive"] == 3 + math.ceil(math.log2(0.6 / (0.005 * math.sqrt(6)))) + 2 * 3 + confirmation
    assert e["adaptive"] < e["grid"]


@pytest.mark.parametrize("over, field", [
    ({"p0": "[4.2, 3.0]"}, "refine.p0"),
    ({"p0": "[3.5, 3.5]"}, "refine.p0"),
    ({"target": "0.0"}, "refine.target"),
    ({"target": "-1"}, "refine.target"),
    ({"J": "[]"}, "refine.J"),
    ({"budget_cell_steps": "1000"}, "refine.budget_cell_steps"),
    ({"budget_cell_steps": None}, "refine.budget_cell_steps"),
    ({"replicas": "0"}, "refine.replicas"),
    ({"colour": "1"}, "refine.colour"),
    ({"rules": "4"}, "refine.rules"),
    ({"rules": "true"}, "refine.rules"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, over, field):
    job = _job(tmp_path, **over)
    for extra in ([], ["--dry-run"]):
        assert cli.main(["run", str(job), "--no-mpi", *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: {field}:"), err
    assert not (tmp_path / "run").exists()


def test_p0_given_outside_the_refine_table_is_refused(tmp_path, capsys):
    job = _job(tmp_path)
    job.write_text("p0 = 3.8\n" + job.read_text())
    assert cli.main(["run", str(job), "--no-mpi"]) == 2
    assert "error: p0: set by the [refine] table" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_run_job_refuses_a_refine_file(tmp_path):
    from spvmpi.ensemble import jobspec

    with pytest.raises(JobSpecError, match="refine"):
        jobspec.load(_job(tmp_path))


def test_dry_run_prices_adaptive_against_grid_and_writes_nothing(tmp_path, capsys):
    assert cli.main(["run", str(_job(tmp_path)), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "p_c(J=0): at least" in out and "full grid of the same precision" in out and "ratio" in out
    assert "simulated refinements" in out  # the estimate (spvmpi.refine.forecast), not only its lower bound
    assert not (tmp_path / "run").exists()


def test_shipped_refine_jobs_are_valid_and_cheaper_than_their_grid():
    root = Path(__file__).resolve().parents[2] / "jobs"
    files = [f for f in sorted(root.rglob("*.toml")) if refine_run.is_refine_job(str(f))]
    onsets = [f for f in files if onset.is_onset_table(jobspec.read_toml(str(f))["refine"])]
    files = [f for f in files if f not in onsets]
    assert root / "paper" / "lines_N400.toml" in files
    for f in onsets:  # onset lines across sizes (priced by their own planner): valid, round 0 in budget
        spec, os_ = onset.load(str(f))
        assert len(spec.n_cells) >= 2 and onset.plan_cost(spec, onset.initial_line(os_)) < os_.budget, f
    for f in files:
        pr = refine_run.price(str(f), 3.2e6, output="/nonexistent/refine-price", simulate=False)
        assert pr["grid_tasks"] > pr["adaptive_tasks"] and pr["budget"] > pr["adaptive_cell_steps"], f
    spec, rs = refine_run.load(str(root / "paper" / "lines_N400.toml"))
    assert spec.n_cells == (400,) and spec.production_steps >= 2 ** 17 and rs.crossing_replicas >= 4
    assert {0.0, 0.5, 1.0, 2.0, 4.0, 8.0} <= set(rs.J) and len(rs.J) >= 11


def test_committed_price_table_is_what_its_command_gives(capsys):
    """docs/refine/prices.md is generated by the command on its first line, from the committed
    job files and refine reports; rerun that command if this fails."""
    import shlex

    root = Path(__file__).resolve().parents[2]
    committed = (root / "docs" / "refine" / "prices.md").read_text()
    cmd = shlex.split(committed.splitlines()[0].removeprefix("Generated by `").removesuffix("`."))
    assert cmd[:3] == ["python", "-m", "spvmpi.refine.run"]
    cwd = Path.cwd()
    try:
        os.chdir(root)
        assert refine_run.main(cmd[3:]) == 0
    finally:
        os.chdir(cwd)
    assert capsys.readouterr().out == committed


def test_max_rounds_reports_only_the_tasks_that_ran(tmp_path):
    """A line stopped by max_rounds: the report's points and task count are those of the rounds
    that ran, not the plan of a round that never did."""
    spec = _spec(tmp_path)
    ran: list[int] = []

    def run_round(lines):
        ran.append(len(refine_run._task_keys(spec, lines)))
        return "complete"

    rep = refine_run.refine_rounds(spec, _rs(max_rounds=2, target=1e-6), run_round,
                                   _synthetic(lambda x: -3 + 2 * (x - 3.5)))
    assert rep["lines"][0]["status"] == "max rounds" and rep["rounds"] == 2
    assert rep["tasks"] == ran[-1] and len(ran) == 2


# ---- issue 23's rules (rules = 2) ------------------------------------------------------------
def _loglinear(x):
    return -3 + 4.0 * (x - 3.81)


@pytest.mark.parametrize("rules", [1, 2])
def test_rules2_do_not_stop_while_the_fixing_points_are_wider_apart_than_the_target_needs(tmp_path, rules):
    # a log-linear D_self: the secant is exact, so the error is the point error alone and
    # rules 1 stop on a bracket far wider than target·√6; rules 2 go on bisecting
    rs = _rs(rules=rules, target=0.01)
    rep = refine_run.refine_rounds(_spec(tmp_path), rs, lambda lines: "complete", _synthetic(_loglinear, rel_err=0.01))
    (row,) = rep["lines"]
    a, b = row["fixing"]
    assert row["status"] == "target"
    if rules == 1:
        assert b - a > 0.01 * math.sqrt(6)      # the defect: stopped on a coarse bracket
    else:
        assert b - a <= 0.01 * math.sqrt(6) * (1 + 1e-9)
        assert row["spacing"] == pytest.approx(b - a) and row["confirmed"]
        assert abs(row["value"] - 3.81) <= 3 * row["err"]


def test_rules2_confirm_with_fresh_replicas_before_stopping():
    rs = _rs(rules=2, target=0.01)
    (ln,) = refine.make_lines(rs)
    ln.points = {3.6: 1, 3.80: 4, 3.82: 4, 4.2: 1}
    good = refine.LineResult(3.81, 0.005, 0.005, 0.0, (3.80, 3.82), spacing=0.02)
    first = refine.next_points(ln, good, rs)
    assert first == {3.80: 8, 3.82: 8} and ln.status == "running" and ln.confirmed
    ln.points.update(first)
    # the target still met on the grown data: stop, confirmed
    assert refine.next_points(ln, good, rs) == {} and ln.status == "target" and ln.stopped_confirmed
    # not met after the confirmation round: the line goes on (and confirms again later)
    ln.status, ln.confirmed = "running", True
    bad = refine.LineResult(3.81, 0.02, 0.02, 0.0, (3.80, 3.82), spacing=0.02)
    assert refine.next_points(ln, bad, rs) and ln.status == "running" and not ln.confirmed


def test_rules2_a_peak_needs_five_local_points():
    rs = _rs(J=(), flock_p0=(3.1,), flock_J=(0.0, 1.0), flock_target=0.05, rules=2)
    (ln,) = refine.make_lines(rs)
    ln.points = {0.0: 4, 0.4: 4, 0.5: 4, 0.6: 4, 1.0: 4}
    vals = {x: (1 - (x - 0.5) ** 2, 1e-4) for x in ln.points}
    res = refine.measure_line(ln, vals)
    assert res.n_local == 5 and res.value == pytest.approx(0.5, abs=1e-3)
    ln.points = {0.0: 4, 0.45: 4, 0.5: 4, 0.55: 4}
    res = refine.measure_line(ln, {x: (1 - (x - 0.5) ** 2, 1e-4) for x in ln.points})
    assert res.n_local == 4
    plan = refine.next_points(ln, res, rs)
    assert set(plan) == {0.475, 0.525} and ln.status == "running"  # bisect beside the maximum


# --------------------------------------------------------------------------------------------
# The analysis settings the rounds are planned with: recorded, and a change refused on resume
# --------------------------------------------------------------------------------------------
def test_analysis_settings_are_recorded_and_a_change_is_named(tmp_path):
    settings = refine_run.analysis_settings()
    assert settings["quantity"] == refine_run.QUANTITY and "delta" in settings["analysis"]
    assert "make_figures" not in settings["analysis"]  # figures change no value
    refine_run.check_analysis_settings(tmp_path, settings)  # nothing recorded yet: fine
    refine_run.record_analysis_settings(tmp_path, settings)
    refine_run.check_analysis_settings(tmp_path, settings)  # the same settings: fine
    changed = {**settings, "analysis": {**settings["analysis"], "delta": 0.5}}
    with pytest.raises(JobSpecError, match=r"analysis\.delta: 0\.66 -> 0\.5.*refine_analysis\.json"):
        refine_run.check_analysis_settings(tmp_path, changed)
    refine_run.record_analysis_settings(tmp_path, changed)  # never overwrites the record
    refine_run.check_analysis_settings(tmp_path, settings)


def test_a_resumed_refine_under_other_analysis_settings_is_refused_before_it_runs(tmp_path, capsys, monkeypatch):
    """A run folder whose earlier rounds were planned under another analysis (here: another
    code version's default delta) is refused with one line, exit 2, nothing run or written."""
    job = _job(tmp_path)
    run = tmp_path / "run"
    run.mkdir()
    old = refine_run.analysis_settings()
    old["analysis"]["delta"] = 0.5
    refine_run.record_analysis_settings(run, old)
    before = sorted(p.name for p in run.iterdir())
    from spvmpi.ensemble import runner

    monkeypatch.setattr(runner, "run_job", lambda *a, **k: pytest.fail("a round ran"))
    assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "other analysis settings (analysis.delta: 0.5 -> 0.66" in err
    assert sorted(p.name for p in run.iterdir()) == before


def test_the_planner_rules_are_recorded_and_a_folder_of_rules_1_is_refused_to_rules_2(tmp_path):
    # a folder refined before refine.rules existed records no planner section: the same as a
    # rules-1 job, so that job resumes it; a rules-2 job is refused, naming the field
    old = refine_run.analysis_settings(1)
    assert "planner" not in old
    refine_run.record_analysis_settings(tmp_path, old)
    refine_run.check_analysis_settings(tmp_path, refine_run.analysis_settings(1))
    with pytest.raises(JobSpecError, match=r"planner\.rules: None -> 2"):
        refine_run.check_analysis_settings(tmp_path, refine_run.analysis_settings(2))


# ---- rules 3: window fits, the whole location resampled ------------------------------------
def test_rules3_resume_a_folder_under_the_rules_it_records(tmp_path, monkeypatch):
    """A job that leaves refine.rules out takes the newest rules for a new folder and, on
    resume, the rules its folder records (rules 2 here; a folder recorded before the planner
    section existed: rules 1); a job that states other rules is refused, naming the field."""
    assert refine.parse_refine({**{k: eval(v) for k, v in GOOD.items()}}).rules == refine.RULES[-1] == 3
    seen = []

    def fake_rounds(spec, rs, *a, **k):
        seen.append(rs.rules)
        return {"status": "stopped", "lines": []}

    monkeypatch.setattr(refine_run, "refine_rounds", fake_rounds)
    job = _job(tmp_path)
    run = tmp_path / "run"
    refine_run.run_refine(str(job), use_mpi=False, progress=False, install_signals=False)
    run.mkdir(exist_ok=True)
    refine_run.record_analysis_settings(run, refine_run.analysis_settings(2))
    refine_run.run_refine(str(job), use_mpi=False, progress=False, install_signals=False)
    assert seen == [3, 2]
    with pytest.raises(JobSpecError, match=r"planner\.rules: 2 -> 3"):
        refine_run.run_refine(str(_job(tmp_path, rules="3")), use_mpi=False, progress=False, install_signals=False)
    assert refine_run.recorded_rules(tmp_path / "new", 3) == 3
    old = tmp_path / "old"
    old.mkdir()
    refine_run.record_analysis_settings(old, refine_run.analysis_settings(1))
    assert refine_run.recorded_rules(old, 3) == 1


@pytest.mark.parametrize("shape", ["skewed", "lorentz"])
def test_rules3_peak_window_fit_recovers_known_peaks_without_noise(shape):
    from spvmpi.analysis import local_models as lm
    from spvmpi.studies import refine_calibration as rc

    fn = rc.peak_truth if shape == "skewed" else rc.lorentz_truth
    rng = np.random.default_rng(3)
    d = []
    for _ in range(20):
        J_c, off = rng.uniform(0.4, 0.7), rng.uniform(0.0, 0.0245)
        x = np.arange(off, 1.5, 0.0245)
        y = fn(x, J_c)
        d.append(lm.peak_window_fit(x, y[None, :], 0.03 * y)[0][0] - J_c)
    # the model bias at the spacing the target 0.01 needs: well below a third of that target
    assert abs(np.mean(d)) < 0.001 and np.max(np.abs(d)) < 0.002


#: the points of a rules-2 refinement that stopped at its target on a false maximum: run 0 of
#: J_flock, coarse grid, rules 2 of ``spvmpi.studies.refine_calibration`` sorted by |pull| (the
#: worst of 300, seed 23), true peak at J_c = 0.67681: (J, χ, err)
FALSE_MAXIMUM = [
    (0.0, 0.1837, 0.0336), (0.375, 1.8508, 0.6085), (0.46875, 4.4649, 0.6110), (0.515625, 5.0564, 0.2835),
    (0.539062, 6.8869, 0.2667), (0.5625, 7.1506, 0.1652), (0.574219, 7.8011, 0.2408),
    (0.585938, 7.7357, 0.1923), (0.588867, 7.5239, 0.3210), (0.591797, 7.5918, 0.3528),
    (0.594727, 8.2653, 0.2433), (0.597657, 8.0731, 0.2291), (0.600587, 8.0819, 0.2162),
    (0.603516, 8.6432, 0.2074), (0.604981, 8.7137, 0.4016), (0.606445, 8.1590, 0.2626),
    (0.60791, 8.0887, 0.5208), (0.609375, 7.7014, 0.2156), (0.65625, 7.7401, 1.0492),
    (0.75, 2.5232, 0.4598), (0.9375, 0.1826, 0.0289), (1.125, 0.1582, 0.0520), (1.5, 0.1639, 0.0506)]


def test_rules3_a_false_maximum_on_the_flat_side_does_not_set_the_peak():
    """Rules 2 read the five points around the noisy grid maximum on the flat side and state
    an error 40× too small; the rules-3 window (the top 30 %) reaches the lone point beyond the
    true maximum, states an error that nearly covers it, and the planner fills the wide gap."""
    from spvmpi.analysis import local_models as lm

    J_c = 0.6768115
    x, y, e = (np.array(c) for c in zip(*FALSE_MAXIMUM))
    r2 = lm.peak_line(x, y, e, seed=1)
    r3 = lm.window_line("peak", x, y, e, seed=1)
    assert abs(r2["x_peak"] - J_c) > 20 * r2["err"]          # the defect of rules 2
    assert abs(r3["value"] - J_c) < 3 * r3["err"]
    assert x[r3["window"][1]] == 0.65625
    rs = _rs(J=(), flock_p0=(3.1,), flock_J=(0.0, 1.5), flock_target=0.01, rules=3, max_replicas=32)
    (ln,) = refine.make_lines(rs)
    ln.points = {float(v): 8 for v in x}
    plan = refine.next_points(ln, refine.measure_line(ln, {float(a): (b, c) for a, b, c in FALSE_MAXIMUM}), rs)
    assert plan == {0.632812: 1}  # the midpoint of the one wide gap, beside the true maximum


def test_rules3_crossing_window_fit_is_exact_on_a_log_linear_curve_and_never_a_point_mass():
    from spvmpi.analysis import local_models as lm

    x = np.array([3.0, 3.5, 3.7, 3.75, 3.8, 3.85, 4.2])
    y = 10.0 ** (-3 + 2.0 * (x - 3.77))
    loc, lo, hi, chi2, dof = lm.crossing_window_fit(x, y[None, :], 0.05 * y)
    # exact up to the log-bias correction of noisy values, 0.05²/(2 ln 10) decades / 2 per p0
    assert loc[0] == pytest.approx(3.77 - 0.05 ** 2 / (2 * math.log(10)) / 2, abs=1e-6) and chi2[0] < 1e-12
    # the window: the points within half a decade of 1e-3 (3.52 < x < 4.02)
    assert (x[lo[0]], x[hi[0]]) == (3.7, 3.85)
    # the root beyond the window's last point: extrapolated, not clipped (resamples spread)
    y2 = 10.0 ** (-3 + 2.0 * (x - 3.86))
    r = lm.window_line("crossing", x, y2, 0.05 * y2)
    assert r["value"] == pytest.approx(3.86, abs=0.01) and r["err"] > 0


def test_birge_ratio():
    from spvmpi.analysis.local_models import birge_ratio

    assert birge_ratio(2.0, 4) == 1.0 and birge_ratio(16.0, 4) == 2.0 and birge_ratio(5.0, 0) == 1.0


def test_rules3_fill_the_peak_window_and_stop_only_when_it_is_fine():
    rs = _rs(J=(), flock_p0=(3.1,), flock_J=(0.0, 1.0), flock_target=0.01, rules=3)
    (ln,) = refine.make_lines(rs)
    ln.points = {x: 4 for x in (0.0, 0.3, 0.4, 0.45, 0.5, 0.55, 0.6, 0.7, 1.0)}
    vals = {x: (10 * math.exp(-((x - 0.5) / 0.15) ** 2), 0.01) for x in ln.points}
    res = refine.measure_line(ln, vals)
    assert res.value == pytest.approx(0.5, abs=1e-3) and res.n_local >= 6
    plan = refine.next_points(ln, res, rs)  # gaps of 0.05 > 0.0245 in the window: fill them
    assert plan and all(rs.replicas == r for r in plan.values())
    assert all(min(res.fixing) < x < max(res.fixing) for x in plan)


def test_summary_line_of_a_lost_line_says_the_grid_is_not_defined(capsys):
    """A lost line has no grid of the same precision: the summary says so, not "nan tasks"."""
    from spvmpi.refine.run import _print_lines

    report = {"lines": [{"line": "p_c(J=0)", "status": "lost", "target": 0.01, "tasks": 9}],
              "tasks": 9, "cell_steps": 9e6, "budget_cell_steps": 1e9,
              "grid_equivalent_tasks": math.nan, "ratio": math.nan, "run_dir": "runs/x"}
    _print_lines(report)
    out = capsys.readouterr().out
    assert "nan" not in out and "not defined (a line was not located)" in out
    _print_lines({**report, "grid_equivalent_tasks": 27.0, "ratio": 3.0})
    assert "27 tasks (ratio 3)" in capsys.readouterr().out
