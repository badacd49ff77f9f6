"""Onset lines to committed data (analysis.onset_reduce, analysis.onset_claims, paper_scale):
the estimator on synthetic Binder curves with a known J_c(∞) first, the claims' arithmetic on
known answers, a tiny real onset run (N = 16, 36) reduced end to end to onsets.json and the
report's section, a line in progress said to be one, and bad input refused with exit 2."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from spvmpi import cli
from spvmpi.analysis import onset_claims, paper_scale

REPO = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------------------------
# Synthetic reduced lines with a known answer
# --------------------------------------------------------------------------------------------
def _synthetic(xc=1.0, sizes=(100, 400, 1600), Js=None, noise=0.004, Dr=0.5,
               p0=3.1, state="stopped", line_status="target", shift=0.0, seed=0, run="synthetic"):
    """A reduced onset line of U_P = 1/3 + (1/6)(1 + tanh(z/2)), z = (J − xc)√N (crossing at xc
    for every pair), χ_P and χ_φ with peaks at known positions, D_self of a solid."""
    Js = np.linspace(xc - 0.2, xc + 0.2, 17) if Js is None else Js
    rng = np.random.default_rng(seed)
    pts = []
    for n in sizes:
        for J in Js:
            z = (J - xc - shift) * math.sqrt(n)
            u = 1 / 3 + (1 + math.tanh(z / 2)) / 6
            chiP = 10 * math.exp(-((J - xc - 0.1) ** 2) / 0.02) + 1
            chiphi = 20 * math.exp(-((J - xc + 0.1) ** 2) / 0.02) + 1
            P = 0.5 * (1 + math.tanh(z / 2)) * n ** -0.0 + 0.01
            pts.append({"N": n, "J": float(J), "n_replicas": 4, "planned_replicas": 4,
                        "binder_P": u + noise * rng.standard_normal(), "binder_P_err": noise,
                        "chi_P": chiP, "chi_P_err": 0.1, "chi": chiphi, "chi_err": 0.2,
                        "P": P, "P_err": 0.005, "phi": P, "phi_err": 0.005,
                        "d_self": 1e-4, "d_self_err": 1e-5, "d_nn": 1e-5, "d_nn_err": 1e-6})
    line = ({"state": "stopped", "line_status": line_status, "target": 0.02} if state == "stopped" else
            {"state": "in progress", "rounds_started": 1, "tasks_done": 10, "tasks_planned": 20,
             "note": "round 0 is running (10 of 20 tasks of its plan done); the line has not stopped", "target": 0.02})
    return {"kind": "onset line", "format": 1, "run": run,
            "settings": {"sizes": list(sizes), "p0": p0, "Dr": Dr, "v0": 1.0, "dt": 0.01, "seed": 1,
                         "equilibration_steps": 10, "production_steps": 100, "observables": ["polarisation"]},
            "provenance": {"run": run}, "line": line,
            "cost": {"tasks": 10, "cell_steps": 1000, "task_cpu_s": 36.0, "by_size": {}, "failed_tasks": 0},
            "points": pts}


def test_known_onset_recovered_within_its_error():
    e = onset_claims.onset_entry(_synthetic(xc=1.0), n_boot=100)
    assert e["status"] == "target reached" and e["sizes"] == [100, 400, 1600]
    assert abs(e["J_c_inf"] - 1.0) <= 3 * e["error"] and e["error"] < 0.1
    assert e["error"] == pytest.approx(math.hypot(e["error_stat"], e["error_syst"]))
    # the susceptibility peaks are where they were put, and are not the onset
    assert all(abs(pk["x"] - 1.1) < 0.02 for pk in e["chi_P_peaks"].values())
    assert all(abs(pk["x"] - 0.9) < 0.02 for pk in e["chi_phi_peaks"].values())
    assert all(pk["resolved"] for pk in [*e["chi_P_peaks"].values(), *e["chi_phi_peaks"].values()])
    assert e["phase"] == "solid" and e["phase_points"]["solid_by_d_nn"] == e["phase_points"]["points"]


def test_a_peak_narrower_than_the_grid_is_flagged_unresolved():
    """χ_φ a spike at J = 1 on a grid of spacing 0.1: the parabola through five points misses it;
    the entry says so and the table gives the grid maximum."""
    red = _synthetic(xc=1.0, Js=np.linspace(0.6, 1.4, 9))
    for p in red["points"]:
        p["chi"] = 1.0 + (50.0 if abs(p["J"] - 1.0) < 1e-9 else 0.0)
    e = onset_claims.onset_entry(red, n_boot=50)
    pk = e["chi_phi_peaks"]["400"]
    assert pk["resolved"] is False and pk["grid_x"] == pytest.approx(1.0) and pk["grid_height"] == pytest.approx(51.0)
    md = "\n".join(onset_claims.report_lines(onset_claims.onsets_document([e], [])))
    assert "unresolved: grid maximum at 1.000 (spacing 0.1); 51 ± 0.2" in md


def test_in_progress_line_says_so_and_gives_no_verdict():
    red = _synthetic(xc=0.5, state="in progress")
    doc = onset_claims.onsets_document([onset_claims.onset_entry(red, n_boot=50)], [])
    assert doc["entries"][0]["status"] == "in progress"
    row = [r for r in onset_claims.claim_rows(doc) if r["claim"].startswith("J_c(∞) = D_r")][0]
    assert row["verdict"].startswith("no verdict yet") and "in progress" in row["verdict"]


def test_no_crossing_gives_a_bound_on_the_right_side():
    """Every size ordered over the whole range (crossing at J = 0.2, below it): a bound J_c < 0.6."""
    Js = np.linspace(0.6, 1.4, 9)
    e = onset_claims.onset_entry(_synthetic(xc=0.2, Js=Js, line_status="no crossing"), n_boot=50)
    assert e["J_c_inf"] is None and e["status"] == "bound only"
    assert e["bound"]["relation"] == "<" and e["bound"]["J"] == pytest.approx(0.6)
    e = onset_claims.onset_entry(_synthetic(xc=2.0, Js=Js, line_status="no crossing"), n_boot=50)
    assert e["bound"]["relation"] == ">" and e["bound"]["J"] == pytest.approx(1.4)


@pytest.mark.parametrize("xc, verdict", [(0.5, "agrees"), (0.9, "disagrees")])
def test_jc_equals_dr_verdict(xc, verdict):
    doc = onset_claims.onsets_document([onset_claims.onset_entry(_synthetic(xc=xc, Dr=0.5), n_boot=100)], [])
    row = [r for r in onset_claims.claim_rows(doc) if r["claim"].startswith("J_c(∞) = D_r")][0]
    assert row["verdict"] == verdict


def test_local_exponent_and_liquid_later_on_known_lines():
    """J_c ∝ D_r exactly (α = 1) between D_r = 0.25 and 0.5; a liquid 0.3 later than the solid."""
    ents = [onset_claims.onset_entry(_synthetic(xc=Dr * 2, Dr=Dr, run=f"s{Dr}"), n_boot=100) for Dr in (0.25, 0.5)]
    liq = _synthetic(xc=1.6, p0=3.7, run="liq")
    for p in liq["points"]:
        p["d_self"] = 0.05
    ents.append(onset_claims.onset_entry(liq, n_boot=100))
    rows = onset_claims.claim_rows(onset_claims.onsets_document(ents, []))
    alpha = [r for r in rows if r["claim"].startswith("J_c ∝ D_r")][0]
    assert alpha["verdict"] == "agrees" and abs(alpha["z"]) <= 3
    later = [r for r in rows if r["claim"].startswith("J_c(liquid)")][0]
    assert later["verdict"] == "agrees" and later["z"] > 3


def test_pending_lines_are_listed_not_judged(monkeypatch):
    from spvmpi.refine import costs

    monkeypatch.chdir(REPO)
    planned = costs.plan_document(sorted(str(p.relative_to(REPO)) for p in (REPO / "jobs" / "paper").glob("*.toml")),
                                  3.2e6)["onset_lines"]
    assert {p["run"] for p in planned} >= {"fss_solid_p3p1_Dr0p5", "fss_liquid_p3p7_Dr0p5"}
    doc = onset_claims.onsets_document([], planned)
    rows = onset_claims.claim_rows(doc)
    assert rows and all(r["verdict"].startswith("not yet measured at N → ∞ (run ") for r in rows)
    assert {r["claim"] for r in rows} >= {"J_c(∞) = D_r in the solid", "J_c(∞) independent of p0 in the solid",
                                          "J_c ∝ D_r: local exponent d ln J_c / d ln D_r", "J_c(liquid) > J_c(solid)"}


# --------------------------------------------------------------------------------------------
# A tiny real onset run, end to end
# --------------------------------------------------------------------------------------------
JOB = """name = "tiny_onset"
n_cells = [16, 36]
seed = 5
equilibration_steps = 200
production_steps = 400
series_every = 2
observables = ["polarisation", "phi", "chi_phi", "msd", "d_self"]
output = "{out}"
[frames]
origin_every = 100
max_lag = 200
per_decade = 4
[refine]
onset_p0 = 3.1
onset_J = [0.0, 1.5]
onset_target = 0.2
onset_initial_points = 4
replicas = 2
max_rounds = 1
budget_cell_steps = 1e9
"""


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from spvmpi.analysis import fss

    tmp = tmp_path_factory.mktemp("onset")
    job = tmp / "tiny_onset.toml"
    job.write_text(JOB.format(out=tmp / "tiny_onset"))
    mp = pytest.MonkeyPatch()
    mp.setattr(fss, "MIN_CHANGE_Z", 0.0)  # a crossing at this size is noise: the mechanics are under test
    try:
        code = cli.main(["run", str(job), "--no-mpi", "--quiet"])
    finally:
        mp.undo()
    assert code == 0
    return tmp


def test_tiny_run_reduced_to_onsets_json_and_the_report(tiny_run, tmp_path, capsys):
    from spvmpi.refine import costs

    out = tmp_path / "paper"  # the onset line alone (the other runs' sections: test_analysis_paper_scale)
    out.mkdir()
    assert costs.main([str(tiny_run / "tiny_onset.toml"), "--plan", str(out / "plan.json")]) == 0
    assert "| `tiny_onset.toml` | onset line (round 0) | 16, 36 | 16 |" in capsys.readouterr().out
    code = paper_scale.main(["reduce", str(tiny_run / "tiny_onset"), "--out", str(out), "--n-boot", "40"])
    assert code == 0
    red = json.loads((out / "reduced" / "onsets" / "tiny_onset.json").read_text())
    assert red["kind"] == "onset line" and red["settings"]["sizes"] == [16, 36]
    assert red["provenance"]["spec_hash"] and red["provenance"]["reduced_by"]
    ref = json.loads((tiny_run / "tiny_onset" / "refine.json").read_text())
    plan = {float(J): r for J, r in ref["lines"][0]["points"].items()}
    assert {(p["N"], p["J"]) for p in red["points"]} == {(n, J) for n in (16, 36) for J in plan}
    for p in red["points"]:
        assert p["n_replicas"] == plan[p["J"]] and p["binder_P"] is not None and p["chi_P"] is not None
        assert 0 <= p["binder_phi"] <= 2 / 3 + 0.1 and p["d_self"] is not None
    steps = red["settings"]["equilibration_steps"] + red["settings"]["production_steps"]
    assert red["cost"]["cell_steps"] == sum(n * steps * r for n in (16, 36) for r in plan.values())
    assert red["line"]["state"] == "stopped" and red["line"]["line_status"] == ref["lines"][0]["status"]
    doc = json.loads((out / "onsets.json").read_text())
    (e,) = [e for e in doc["entries"] if e["run"] == "tiny_onset"]
    assert e["sizes"] == [16, 36] and {"J_c_inf", "error_stat", "error_syst", "method", "status"} <= set(e)
    assert set(e["chi_phi_peaks"]) == set(e["chi_P_peaks"]) == {"16", "36"}
    report = (out / "REPORT.md").read_text()
    assert "# Onsets in the thermodynamic limit" in report and "| tiny_onset | 3.1 | 0.5 |" in report
    assert "### Susceptibility peaks per N" in report and "## Cost of the planned runs" in report
    assert red["line"]["target"] == 0.2
    assert (out / "figures" / "onset_tiny_onset.png").exists()


def test_a_round_in_progress_is_reduced_as_in_progress(tiny_run, tmp_path):
    """The same folder without its report and with a task file gone: a line in progress."""
    from spvmpi.analysis.onset_reduce import reduce_onset_run

    run = tmp_path / "tiny_onset"
    shutil.copytree(tiny_run / "tiny_onset", run)
    (run / "refine.json").unlink()
    sorted((run / "tasks").glob("*.h5"))[0].unlink()
    red = reduce_onset_run(run, target=0.2)
    assert red["line"]["state"] == "in progress" and red["line"]["target"] == 0.2
    assert red["line"]["tasks_done"] == red["line"]["tasks_planned"] - 1
    assert "running" in red["line"]["note"]


def test_bad_input_is_refused_with_exit_2(tiny_run, tmp_path, capsys):
    from spvmpi.analysis.onset_reduce import OnsetInputError, reduce_onset_run

    out = tmp_path / "paper"
    foreign = tmp_path / "notes.txt"
    foreign.write_text("not a run")
    assert paper_scale.main(["reduce", str(foreign), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "not an spvmpi run folder" in err and err.count("\n") == 1
    assert not out.exists()  # nothing written
    # a plain single-size run folder is not an onset line
    single = tmp_path / "single"
    shutil.copytree(tiny_run / "tiny_onset", single)
    job = json.loads((single / "job.json").read_text())
    job["spec"]["n_cells"] = [16]
    (single / "job.json").write_text(json.dumps(job))
    with pytest.raises(OnsetInputError, match="not an onset line"):
        reduce_onset_run(single)
    # a foreign file among the reduced onset lines
    (out / "reduced" / "onsets").mkdir(parents=True)
    (out / "reduced" / "onsets" / "x.json").write_text(json.dumps({"hello": 1}))
    assert paper_scale.main(["render", str(out)]) == 2
    assert "is not a reduced onset line" in capsys.readouterr().err
