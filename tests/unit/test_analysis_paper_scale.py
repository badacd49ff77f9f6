"""The paper-scale report (analysis.paper_scale): the committed report is what its committed data
gives (byte for byte), and each claim's arithmetic on synthetic runs with a known answer.

If the regeneration test fails after a change to the analysis or the theory, re-render with
``python -m spvmpi.analysis.paper_scale render docs/reproduction/paper`` and commit the result."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from spvmpi.analysis import paper_scale

DOCS = Path(__file__).resolve().parents[2] / "docs" / "reproduction" / "paper"


# --------------------------------------------------------------------------------------------
# The committed report cannot go stale
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    if not list((DOCS / "reduced").glob("*.json")):
        pytest.fail("docs/reproduction/paper/reduced/ holds no data: the paper-scale report has no source")
    out = tmp_path_factory.mktemp("paper")
    shutil.copytree(DOCS / "reduced", out / "reduced")
    shutil.copy(DOCS / "plan.json", out / "plan.json")
    paper_scale.render(out)
    return out


@pytest.mark.parametrize("name", ["REPORT.md", "claims.json", "onsets.json", "theory/theory_report.md"])
def test_committed_report_is_what_its_data_gives(rendered, name):
    assert (rendered / name).read_text() == (DOCS / name).read_text(), (
        f"docs/reproduction/paper/{name} differs from its re-rendering; run "
        "python -m spvmpi.analysis.paper_scale render docs/reproduction/paper")


def test_committed_plan_is_what_its_job_files_give(monkeypatch):
    """plan.json (the planned runs' onset lines and prices) is what its command gives today."""
    from spvmpi._format import document_json
    from spvmpi.refine import costs

    plan = json.loads((DOCS / "plan.json").read_text())
    monkeypatch.chdir(DOCS.parents[2])
    assert document_json(costs.plan_document(plan["jobs"], plan["rate"])) == (DOCS / "plan.json").read_text(), (
        "docs/reproduction/paper/plan.json is stale; rerun the command in its made_by field")


def test_committed_figures_are_the_rendered_ones(rendered):
    assert sorted(p.name for p in (rendered / "figures").glob("*.png")) == \
        sorted(p.name for p in (DOCS / "figures").glob("*.png"))


# --------------------------------------------------------------------------------------------
# Claims on synthetic runs
# --------------------------------------------------------------------------------------------
def _run(name, N=400, Dr=0.5, dt=0.01, seed=1, lines=(), points=()):
    rows = [{"kind": k, "fixed": f, "value": v, "err": e, "status": "target", "fixing": [], "tasks": 10,
             "target": 0.02, "grid_equivalent": {"points": 50, "replicas": 4, "tasks": 200,
                                                 "target_points": 30, "target_tasks": 120}}
            for k, f, v, e in lines]
    return {"run": name, "settings": {"N": N, "Dr": Dr, "dt": dt, "v0": 1.0, "seed": seed,
                                      "equilibration_steps": 10, "production_steps": 100},
            "points": list(points),
            "cost": {"tasks": 10 * len(rows), "cell_steps": 1000, "task_cpu_s": 1.0, "span_s": 1.0, "ranks": 1},
            "refine": {"status": "complete", "rounds": 2, "lines": rows, "tasks": 10 * len(rows),
                       "cell_steps": 1000, "task_cell_steps": 100, "grid_equivalent_tasks": 200.0 * len(rows),
                       "ratio": 20.0, "grid_at_target_tasks": 120.0 * len(rows), "ratio_at_target": 12.0,
                       "history": [{"round": 0, "tasks": 5, "lines": [[v, 2 * e] for _, _, v, e in lines]},
                                   {"round": 1, "tasks": 10, "lines": [[v, e] for _, _, v, e in lines]}]}}


def _claims(runs):
    lines = paper_scale.lines_of({r["run"]: r for r in runs})
    return lines, paper_scale.onset_rows(lines) + paper_scale.dr_rows(lines)


def _one(rows, start):
    got = [r for r in rows if r["claim"].startswith(start)]
    assert len(got) == 1, [r["claim"] for r in rows]
    return got[0]


@pytest.mark.parametrize("J_inf, agrees", [(0.5, True), (0.42, False)])
def test_size_fit_extrapolates_a_known_limit(J_inf, agrees):
    runs = [_run(f"onset_N{n}", N=n, lines=[("J_flock", 3.1, J_inf - 8.0 / n, 0.005)]) for n in (100, 256, 400, 900)]
    _, rows = _claims(runs)
    fit = _one(rows, "J_c → D_r")
    assert f"J_∞ = {J_inf:.3f}" in fit["measured"]
    assert (fit["verdict"] == "agrees") == agrees
    assert len([r for r in rows if r["claim"].startswith("flocking onset")]) == 4


@pytest.mark.parametrize("alpha", [1.0, 0.5])
def test_Dr_exponent_of_a_power_law(alpha):
    runs = [_run(f"dr{d}", Dr=d, lines=[("J_flock", 3.1, 0.9 * d ** alpha, 0.01)]) for d in (0.25, 0.5, 1.0)]
    _, rows = _claims(runs)
    row = _one(rows, "J_c ∝ D_r in the solid: exponent")
    value = float(row["measured"].split("=")[1].split("±")[0])
    assert value == pytest.approx(alpha, abs=1e-9)
    assert (row["verdict"] == "agrees") == (alpha == 1.0)


def test_later_onset_in_the_liquid_at_each_Dr():
    runs = [_run(f"dr{d}", Dr=d, lines=[("J_flock", 3.1, d, 0.01), ("J_flock", 3.7, 2 * d + 0.2, 0.01)])
            for d in (0.25, 1.0)]
    _, rows = _claims(runs)
    later = [r for r in rows if r["claim"].startswith("later onset")]
    assert [r["measured"] for r in later] == ["+0.450 ± 0.014", "+1.200 ± 0.014"]
    assert all(r["verdict"] == "agrees" for r in later)


def test_pairs_compare_like_with_like():
    """dt pairs: same line, N and D_r; seed pairs: also the same dt. Nothing across N."""
    a = _run("a", N=100, dt=0.01, seed=1, lines=[("p_c", 1.0, 3.40, 0.01)])
    b = _run("b", N=100, dt=0.005, seed=2, lines=[("p_c", 1.0, 3.45, 0.01)])
    c = _run("c", N=100, dt=0.01, seed=3, lines=[("p_c", 1.0, 3.41, 0.01)])
    d = _run("d", N=400, dt=0.01, seed=4, lines=[("p_c", 1.0, 3.60, 0.01)])
    lines = paper_scale.lines_of({r["run"]: r for r in (a, b, c, d)})
    rows = paper_scale.check_rows(lines)
    dt_rows = [r for r in rows if r["claim"].startswith("time step")]
    seed_rows = [r for r in rows if r["claim"].startswith("independent")]
    assert len(dt_rows) == 2 and len(seed_rows) == 1          # b-a, b-c; c-a
    assert all("N=100" in r["where"] for r in rows)
    ba = next(r for r in dt_rows if "(b − a)" in r["where"])
    assert ba["measured"] == "+0.050 ± 0.014" and ba["verdict"] == "beyond its uncertainty"


def test_q_on_the_line_is_interpolated_at_the_crossing():
    """q linear in p0 at J = 2: q at p_c = 3.55 is exactly 3.8 + 0.1·(3.55 − 3.5)/0.1."""
    pts = [{"p0": p0, "J": 2.0, "n_replicas": 4, "q": 3.8 + (p0 - 3.5), "q_err": 0.001, "phi": 0.9,
            "phi_err": 0.001, "solid": p0 < 3.55} for p0 in (3.4, 3.5, 3.6, 3.7)]
    run = _run("main", lines=[("p_c", 0.0, 3.3, 0.01), ("p_c", 2.0, 3.55, 0.01)], points=pts)
    lines = paper_scale.lines_of({"main": run})
    rows, mine = paper_scale.main_run_rows(paper_scale.main_run({"main": run}, lines), lines)
    q = _one(rows, "q on the solid–liquid line")
    assert q["measured"].startswith(f"{3.85:.4f} ±")
    err = float(q["measured"].split("±")[1].split()[0])
    assert err == pytest.approx(math.hypot(math.hypot(0.5 * 0.001, 0.5 * 0.001), 1.0 * 0.01), rel=0.05)
    # judged against the tolerance fixed beforehand (3.813 ± 0.005): 0.032 outside it, ~3.2 σ
    assert "(q − 3.813 = +0.0370)" in q["measured"] and q["paper"] == "3.813 ± 0.005 (tolerance)"
    assert q["z"] == pytest.approx((0.037 - 0.005) / err, rel=0.01) and q["verdict"].startswith("disagrees")
    rise = _one(rows, "alignment promotes")
    assert rise["z"] == pytest.approx(0.25 / math.hypot(0.01, 0.01)) and rise["verdict"] == "agrees"
    assert len(mine) == 2


@pytest.mark.parametrize("x, err, z", [(3.816, 0.001, 0.0), (3.823, 0.001, 5.0), (3.803, 0.002, 2.5)])
def test_tolerance_z_is_the_distance_outside_the_band(x, err, z):
    from spvmpi.analysis.paper_claims import tolerance_z

    assert tolerance_z(x, err, 3.813, 0.005) == pytest.approx(z)


def test_gas_rows_are_differences_not_z_scores():
    run = _run("gas", points=[{"p0": 4.4, "J": 0.0, "n_replicas": 4, "q": 4.3946, "q_err": 1.3e-4},
                              {"p0": 4.2, "J": 0.0, "n_replicas": 4, "q": 4.188, "q_err": 1.3e-4}])
    far, near = sorted(paper_scale.gas_rows({"gas": run}), key=lambda r: r["where"], reverse=True)
    assert far["z"] is None and far["measured"].startswith("q − q_rand = +0.209, q − p0 = -0.005")
    assert far["verdict"] == "differs by +0.209 (> 0.005); q is nearer p0"
    assert near["verdict"] == "agrees; q is nearer q_rand"


def test_render_is_deterministic_and_complete(tmp_path):
    runs = [_run(f"onset_N{n}", N=n, seed=n, lines=[("J_flock", 3.1, 0.5 - 8.0 / n, 0.005)]) for n in (100, 256, 400)]
    (tmp_path / "reduced").mkdir()
    for r in runs:
        (tmp_path / "reduced" / f"{r['run']}.json").write_text(json.dumps(r))
    paper_scale.render(tmp_path)
    first = {n: (tmp_path / n).read_text() for n in ("REPORT.md", "claims.json")}
    paper_scale.render(tmp_path)
    assert first == {n: (tmp_path / n).read_text() for n in ("REPORT.md", "claims.json")}
    doc = json.loads(first["claims.json"])
    # three sizes, the size fit, J_c / D_r at N = 400: finite-N peaks, shown as data without a verdict
    assert doc["claims"] == [] and len(doc["finite_size_peaks"]) == 5
    assert all(r["z"] is None and r["verdict"] == paper_scale.FINITE_N for r in doc["finite_size_peaks"])
    assert "## Finite-size χ_φ peaks (data, not verdicts)" in first["REPORT.md"]
    assert (tmp_path / "figures" / "onset_vs_N.png").exists()
    assert (tmp_path / "figures" / "error_vs_cost.png").exists()


def test_reduce_a_real_run(tmp_path):
    """reduce_run on the tiny tool-chain run: one point per (p0, J), replicas combined, cost counted."""
    from toolchain_run import make_tiny_run

    red = paper_scale.reduce_run(make_tiny_run(tmp_path))
    assert red["run"] == "run" and red["settings"]["N"] == 16
    assert [(p["p0"], p["J"], p["n_replicas"]) for p in red["points"]] == [(3.7, 1.0, 2), (3.9, 1.0, 2)]
    assert red["cost"]["tasks"] == 4 and red["cost"]["cell_steps"] == 4 * 16 * 230
    assert all(np.isfinite(p["q"]) and p["q_err"] is not None for p in red["points"])
    assert "refine" not in red
