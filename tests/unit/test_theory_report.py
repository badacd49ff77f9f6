"""spvmpi.analysis.comparison (theory against simulation) and theory.render on synthetic rows generated from the theory."""
import json
import os

import numpy as np
import pytest

from spvmpi.analysis import comparison
from spvmpi.theory import render, results

K_TRUE = 0.85


def _rows(rng, k=K_TRUE, bad_flock=False):
    rows = []
    pc = results.get("transitions.pc_flocking")
    Jc = results.get("transitions.Jc")
    for J in (2.0, 3.0, 4.0, 6.0, 8.0):
        rows.append({"kind": "p_c", "J": J, "p0": float(pc.numeric(J=J, k=k)) + 0.01 * rng.standard_normal(),
                     "p0_err": 0.01})
    for p0 in (3.4, 3.5, 3.6):
        J = float(Jc.numeric(p0=p0, k=k))
        rows.append({"kind": "J_c", "p0": p0, "J": J * (1 + 0.05 * rng.standard_normal()),
                     "J_err": 0.05 * J})
    rows.append({"kind": "J_flock", "p0": 3.1, "J": 0.5 + 0.03 * rng.standard_normal(), "J_err": 0.03})
    tau = 4.0
    pred = 1 / (tau - 1.0) + 0.5
    rows.append({"kind": "J_flock", "p0": 3.9, "J": pred + (1.0 if bad_flock else 0.0),
                 "J_err": 0.05, "tau_cage": tau, "tau_cage_err": 0.1})
    plateau = float(results.get("tethered.msd_stationary_plateau").numeric(k=k))
    for p0 in np.linspace(3.0, 4.0, 6):
        for J in (0.0, 1.0, 4.0):
            row = {"p0": p0, "J": J, "N": 400, "phi": 0.9 if J > 0.5 else 0.05, "phi_err": 0.01,
                   "chi": 0.1, "d_self": 1e-4 if p0 < 3.7 else 0.05, "q": 3.75}
            if J == 0 and p0 < 3.7:
                row.update(msd_plateau=plateau, msd_plateau_err=0.02 * plateau)
            rows.append(row)
    return rows


def test_report_on_consistent_synthetic_data(tmp_path):
    out = comparison.write_report(_rows(np.random.default_rng(0)), tmp_path)
    md = open(out["paths"]["markdown"]).read()
    assert os.path.getsize(out["paths"]["phase_diagram"]) > 1000
    assert os.path.exists(out["paths"]["Jc_collapse"])
    k, k_err = out["fits"]["k"]
    assert abs(k - K_TRUE) < 4 * k_err
    assert "Where simulation and theory disagree" in md and "Fitted parameters" in md
    # consistent data: no sigma-level disagreement, but the linearisation warning must appear
    sigma_level = [d for d in out["disagreements"] if "sigma" in d]
    assert not sigma_level, sigma_level
    assert any("linearisation" in d for d in out["disagreements"])


def test_report_flags_disagreements(tmp_path):
    rows = _rows(np.random.default_rng(1), bad_flock=True)
    # cage stiffness from the J = 0 MSD plateau inconsistent with the phase diagram
    for r in rows:
        if "msd_plateau" in r:
            r["msd_plateau"] = float(results.get("tethered.msd_stationary_plateau").numeric(k=3.0))
    out = comparison.write_report(rows, tmp_path)
    text = " ".join(out["disagreements"])
    assert "J_flock (1/tau*_cage + Dr)" in text
    assert "cage" in text and "one cage stiffness" in text
    md = open(out["paths"]["markdown"]).read()
    assert "one cage stiffness" in md


def test_report_compares_J0_melting_point_with_isotropic_line(tmp_path):
    rows = _rows(np.random.default_rng(2))
    pc0 = float(results.get("transitions.pc_isotropic").numeric(k=K_TRUE))
    rows.append({"kind": "p_c", "J": 0.0, "p0": pc0 + 0.7, "p0_err": 0.02})
    out = comparison.write_report(rows, tmp_path)
    assert any("p_c at J=0" in d for d in out["disagreements"])
    md = open(out["paths"]["markdown"]).read()
    assert "J = 0: p0* - T_eff^s" in md


def test_report_rejects_unknown_kind(tmp_path):
    with pytest.raises(ValueError):
        comparison.write_report([{"kind": "nonsense"}], tmp_path)


def test_render_formats_and_cli(capsys):
    md = render.render("markdown")
    names = results.names()
    for n in names:
        assert f"`{n}`" in md
    recs = json.loads(render.render("json"))
    assert [r["name"] for r in recs] == list(names)
    assert all("verdict" in p for r in recs for p in r["printed"])
    tex = render.render("latex")
    assert tex.count(r"\subsection*") == len(names)
    with pytest.raises(ValueError):
        render.render("html")
    from spvmpi import theory
    assert theory.cli_main(["--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["name"] == names[0]


def test_docs_tables_from_checks():
    from spvmpi.theory import docs, validation
    good = validation.Check("tethered.variance", "<|dr|^2>", 0.1, 0.679, 0.0003, 0.6667, 0.6789)
    bad = validation.Check("tethered.variance", "<|dr|^2>", 0.01, 0.70, 0.0003, 0.6667, 0.6678)
    assert good.passed and not bad.passed
    assert good.bias == pytest.approx(0.6789 - 0.6667)
    text = docs._checks_table([good, bad])
    assert "1/2 checks pass" in text and "**no**" in text
    assert r"<\|dr\|^2>" in text  # pipes escaped inside Markdown cells
