"""`spvmpi theory` output: every closed form round-trips through sympy.sympify from its JSON
string; status, domain and checks are listed; Markdown and LaTeX state the findings."""
import json

import sympy as sp

from spvmpi.theory import findings, render, results


def test_json_sympy_round_trip_and_fields():
    recs = json.loads(render.render("json"))
    assert [r["name"] for r in recs] == list(results.names())
    for r in recs:
        assert sp.sympify(r["sympy"]) == results.get(r["name"]).expr, r["name"]
        assert r["status"] in ("derived", "postulate (restated, not derived)")
    by = {r["name"]: r for r in recs}
    assert by["flocking.y2_stationary"]["domain"].endswith("> 0")
    for name in ("cage.alpha2", "selfconsistent.stiff_order", "normal_modes.mode_variance"):
        assert by[name]["checks"], name


def test_findings_in_markdown_and_latex_with_both_temperature_readings():
    md = render.render("markdown")
    assert "## What the derivations conclude about the paper" in md
    assert "## Derivation status and checks" in md
    ratios = findings.temperature_ratio_readings()
    total, per = ratios.values()
    assert sp.simplify(total / per - 2) == 0  # the factor 2 between the two readings
    assert "per-component equipartition" in md and "total variance" in md
    assert "What the derivations conclude" in render.render("latex")
