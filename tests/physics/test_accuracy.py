"""Accuracy study in --quick mode (spvmpi.studies.accuracy): measured weak orders and exact solutions.

Tolerances: a measured order must be within ORDER_TOLERANCE (0.25) of the expected one; a Monte
Carlo estimate must match its exact value within 3 standard errors (plus the scheme's own,
computed bias where it has one).
"""
import math
from pathlib import Path

import numpy as np
import pytest

from spvmpi.studies import accuracy as A


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("acc")
    cfg = A.Config.make(quick=True, jobs=2)
    res = A.run(cfg, progress=lambda m: None)
    path = A.write_report(cfg, res, out, "spvmpi accuracy --quick", 0.0)
    return cfg, res, path


def test_exact_formulas():
    # the references come from the theory registry: the tethered moment tends to the SI's
    # stationary value v0²/(a(a + D_r)); small-t ballistic limit v0² t²
    assert A.tethered_moment(200.0, 1.0, 1.0, 0.5) == pytest.approx(A.tethered_stationary(1.0, 1.0, 0.5), rel=1e-12)
    assert A.tethered_stationary(1.0, 1.0, 0.5) == pytest.approx(1.0 / (1.0 * 1.5), rel=1e-12)
    assert A.tethered_moment(1e-4, 1.0, 1.0, 0.5) == pytest.approx(1e-8, rel=1e-3)
    assert A.free_abp_msd(1e-4) == pytest.approx(1e-8, rel=1e-3)
    # the SI's printed MSD(t) tends to v0² D_r/(2a(a + D_r)) instead, as the report states
    assert A.si_printed_tethered_limit(1.0, 1.0, 0.5) == pytest.approx(0.5 / (2 * 1.5), rel=1e-12)
    # the free-particle MSD of the discrete Euler scheme converges to the exact one
    assert A.scheme_free_msd(4000, 0.001) == pytest.approx(float(A.free_abp_msd(4.0)), rel=1e-6)
    assert A.scheme_free_msd(4000, 0.001, heun=True) == pytest.approx(float(A.free_abp_msd(4.0)), rel=1e-6)
    # relaxation solution solves dψ/dt = −J sin ψ
    t, h = 0.7, 1e-6
    d = (A.relaxation_exact(2.0, 3.0, t + h) - A.relaxation_exact(2.0, 3.0, t - h)) / (2 * h)
    assert d == pytest.approx(-3.0 * np.sin(A.relaxation_exact(2.0, 3.0, t)), rel=1e-6)


def test_alignment_orders(quick):
    _, res, _ = quick
    orders = A.exact_case_orders(res["alignment"])
    assert abs(orders["euler"][0] - 1.0) < A.ORDER_TOLERANCE
    assert abs(orders["heun"][0] - 2.0) < A.ORDER_TOLERANCE
    ea = [r for r in res["alignment"]["rows"] if r["scheme"] == "exact_align"]
    assert max(abs(r["error"]) for r in ea) < 1e-12


def test_tethered_orders_and_exact_value(quick):
    _, res, _ = quick
    te = res["tethered"]
    orders = A.exact_case_orders(te)
    assert orders["euler"][2] >= 3 and abs(orders["euler"][0] - 1.0) < A.ORDER_TOLERANCE
    assert orders["heun"][2] >= 2 and abs(orders["heun"][0] - 2.0) < A.ORDER_TOLERANCE
    for s, fr in te["fine"].items():
        assert abs(fr["value"] - te["exact"]) < 3.0 * fr["sigma"], s
    # Euler's bias is positive and resolved at every dt (a test that can fail)
    eu = [r for r in te["rows"] if r["scheme"] == "euler"]
    assert all(r["error"] > 3 * r["sigma"] for r in eu)


def test_free_particle_engine_matches_exact(quick):
    _, res, _ = quick
    fr = res["free"]
    for r in fr["rows"]:
        assert abs(r["value"] - fr["exact"]) < 3.0 * r["sigma"] + abs(r["scheme_bias"]), r
        assert abs(r["scheme_bias"]) < r["sigma"]  # O(dt²), below the statistical error


def test_spv_report(quick):
    cfg, res, path = quick
    text = path.read_text()
    for section in ("## Summary", "## A. Cases with exact answers", "## B. SPV observables",
                    "J = 8", "fastest"):
        assert section in text
    assert (path.parent / "figures" / "accuracy_quick.png").stat().st_size > 1000
    for case in res["spv"]:
        for o in case["observables"].values():
            assert math.isfinite(o["ref"]) and o["ref_sigma"] >= 0
            for s in cfg.schemes:
                assert np.all(np.isfinite(o["schemes"][s]["values"]))


def test_command_writes_to_the_current_directory(quick, tmp_path, monkeypatch):
    """``spvmpi accuracy --quick`` without --out writes into the current directory and nothing
    inside the installed package (the study itself is the fixture's, to keep this cheap)."""
    import spvmpi
    from spvmpi.studies.accuracy import command

    root = Path(spvmpi.__file__).resolve().parent
    files = lambda: {p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts}  # noqa: E731
    before = files()
    monkeypatch.setattr(command, "run", lambda cfg, progress: quick[1])
    monkeypatch.chdir(tmp_path)
    assert A.main(["--quick"]) == 0
    assert (tmp_path / "ACCURACY.md").is_file() and (tmp_path / "figures" / "accuracy_quick.png").is_file()
    assert files() == before


def test_spv_findings_follow_the_numbers():
    """The findings sort each observable by its own bias at dt = 0.01: a bias shared by Euler
    and Heun and above 1 %, and one that Heun removes and that is below 1 %."""
    from spvmpi.studies.accuracy.findings import _classify

    groups = {g: [] for g in ("common", "helps", "above", "below", "open")}
    _classify("liquid", "MSD", {"euler": (0.05, 0.001), "heun": (0.04, 0.001)}, groups)
    _classify("liquid", "q", {"euler": (0.005, 0.0005), "heun": (0.0001, 0.0005)}, groups)
    assert groups["common"] == ["liquid MSD"] and groups["above"] == ["liquid MSD"]
    assert groups["helps"] == ["liquid q"] and groups["below"] == ["liquid q"]
    assert groups["open"] == []
