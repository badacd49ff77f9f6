"""Stability suite, fast subset: every case's invariants are asserted (spvmpi.studies.stability).

Each case must either run with all its invariants holding or be refused by the engine with a
clear message, as the case expects. Also: explicit Euler on the alignment term misbehaves for
J·dt > 2 and exact_align does not.
"""
from pathlib import Path

import numpy as np
import pytest

from spvmpi import ModelParams, Tissue
from spvmpi.studies import stability
from spvmpi.studies.accuracy import relaxation_exact, relaxation_path

FAST = [c for c in stability.cases() if c.fast]


@pytest.mark.parametrize("case", FAST, ids=[c.name for c in FAST])
def test_case_outcome_and_invariants(case):
    r = stability.run_case(case)
    assert r.as_expected, f"{case.name}: {r.outcome} {r.message}"
    if r.outcome == "refused":
        assert r.message  # a clear message, never a silent NaN
        return
    if case.expect == "unstable":
        # a known limitation of explicit stepping: the suite must detect it, with the state
        # still finite and the geometry still valid (no silent NaN)
        assert not r.invariants["E non-increasing"][0]
        for key in ("finite", "ΣA=L²", "ΣF=0", "Delaunay"):
            assert r.invariants[key][0], key
        return
    # every invariant holds, and the ones that must be there are there
    for key in ("finite", "ΣA=L²", "ΣF=0", "Delaunay"):
        assert key in r.invariants and r.invariants[key][0], (key, r.invariants.get(key))
    p = case.build()[1]
    if p.v0 == 0.0:
        assert r.invariants["E non-increasing"][0]
    if case.at_rest:
        assert r.invariants["at rest"][1] <= stability.REST_TOL


def test_invariant_checks_can_fail():
    """The checker itself detects a broken state (a test that cannot fail is a defect)."""
    t = Tissue.random(64, seed=1)
    p = ModelParams(p0=3.8)
    inv = stability.check_invariants(t, p)
    assert all(v[0] for v in inv.values())
    t._x[3] += np.array([0.7, 0.4])  # move a cell without repairing the triangulation
    inv = stability.check_invariants(t, p)
    assert not inv["Delaunay"][0]
    t._x[5, 0] = np.nan
    assert not stability.check_invariants(t, p)["finite"][0]


def test_energy_check_detects_unstable_explicit_step():
    """K_A = 100 with dt = 0.01 (μ K_A A0 dt = 1) is beyond the explicit stability limit: the
    suite must report the energy rise rather than pass it."""
    case = [c for c in stability.cases() if c.name == "K_A = 100, v0 = 0, dt = 0.01, guard off"][0]
    r = stability.run_case(case)
    assert r.outcome == "FAILED" and r.as_expected
    assert not r.invariants["E non-increasing"][0]
    # and the same relaxation at a stable dt passes
    ok = [c for c in stability.cases() if c.name == "K_A = 100, v0 = 0, dt = 0.001"][0]
    assert stability.run_case(ok).outcome == "passed"


def test_hexagonal_lattice_forces_vanish():
    x, L = stability.hexagonal_lattice()
    t = Tissue(x, L, theta=np.zeros(len(x)))
    F = t.forces(ModelParams(p0=3.6))
    assert np.abs(F).max() < 1e-10
    assert np.allclose(t.neighbor_counts(), 6)


@pytest.mark.parametrize("jdt", [2.5, 10.0, 100.0])
def test_explicit_euler_alignment_misbehaves_beyond_two(jdt):
    """Reduced alignment model (φ frozen) with the engine's update formulas: for J·dt > 2 explicit
    Euler does not decay monotonically and stays far from the exact relaxation; exact_align
    decays monotonically and matches tan(ψ/2) = tan(ψ0/2) e^{−Jt}."""
    psi0, n = 1.0, 20
    eu = np.abs(np.angle(np.exp(1j * relaxation_path(psi0, 1.0, jdt, n, "euler"))))
    ea = relaxation_path(psi0, 1.0, jdt, n, "exact_align")
    exact = relaxation_exact(psi0, 1.0, jdt * np.arange(n + 1))
    assert np.any(np.diff(eu) > 0.0)
    assert eu[-1] > 0.1
    assert np.all(np.diff(np.abs(ea)) <= 0.0)
    assert np.allclose(ea, exact, rtol=1e-12, atol=1e-14)


def test_engine_j1000_euler_polarity_jumps_exact_align_does_not():
    """The real engine at J = 1000, dt = 0.01 (J·dt = 10): Euler's overshoots make the polarity
    jump by radians per step, so its angular diffusion D_θ is many times that of exact_align
    (whose value converges as dt → 0, checked here against dt = 0.001)."""
    def d_theta(scheme, dt, steps):
        t = Tissue.random(64, seed=2)
        p = ModelParams(p0=3.8, J=1000.0)
        t.advance(p, steps, dt=dt, seed=3, scheme=scheme)
        th0 = t.theta
        t.advance(p, steps, dt=dt, seed=4, scheme=scheme)
        return stability.angular_diffusion(th0, t.theta, steps * dt)

    eu = d_theta("euler", 0.01, 100)
    ea = d_theta("exact_align", 0.01, 100)
    ref = d_theta("exact_align", 0.001, 1000)
    assert eu > 4.0 * ea
    assert eu > 4.0 * ref


def test_command_writes_table(tmp_path):
    out = tmp_path / "STABILITY.md"
    rc = stability.main(["--quick", "--case", "N = 16", "--case", "coincident pair", "--out", str(out)])
    assert rc == 0
    text = out.read_text()
    assert "| N = 16 |" in text and "refused: constructor: coincident" in text
    assert "Produced by `spvmpi stability --quick`" in text


def _package_files():
    """Every file under the installed spvmpi package, except bytecode and Numba caches."""
    import spvmpi

    root = Path(spvmpi.__file__).resolve().parent
    return {p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts}


def test_command_writes_to_the_current_directory_not_the_package(tmp_path, monkeypatch):
    """Without --out the report goes to the current directory, never inside the package."""
    before = _package_files()
    monkeypatch.chdir(tmp_path)
    assert stability.main(["--quick", "--case", "coincident pair"]) == 0
    assert (tmp_path / "STABILITY.md").is_file()
    assert _package_files() == before


def test_findings_are_computed_from_the_run():
    """'Reading the table' states what happened to the cases of this run, and says so when a
    group of cases was not run."""
    case = [c for c in stability.cases() if c.name == "coincident pair"][0]
    text = "\n".join(stability.findings([stability.run_case(case)]))
    assert "coincident pair: refused by the constructor" in text
    assert "(No such case in this run.)" in text
    assert "monotone at 0.3" not in text


def test_a_registered_scheme_is_picked_up_by_both_studies(monkeypatch):
    """Adding a scheme is one registry entry: an alias with Euler's kernel code appears in the
    stability cases and in the accuracy study's configuration and loops, and (same code) gives
    exactly Euler's numbers."""
    from spvmpi.engine import schemes
    from spvmpi.studies import accuracy

    toy = schemes.Scheme("toy_euler", schemes.SCHEMES["euler"].code, "alias of euler for a test")
    monkeypatch.setitem(schemes.SCHEMES, toy.name, toy)
    assert "J·dt = 10 (toy_euler)" in [c.name for c in stability.cases()]
    cfg = accuracy.Config.make(quick=True)
    assert cfg.schemes[-1] == "toy_euler"
    cfg.relax_dts = (0.2, 0.1)
    rows = accuracy.study_alignment(cfg)["rows"]
    value = {(r["scheme"], r["dt"]): r["value"] for r in rows}
    assert all(value[("toy_euler", dt)] == value[("euler", dt)] for dt in cfg.relax_dts)
    assert accuracy.expected_order("alignment", "toy_euler") == 1.0


def test_each_cases_reading_travels_with_the_case():
    """The prose of 'Reading the table' is attached to the cases (Case.reading), not matched to
    them by a name prefix: renamed cases keep it, and every group's text appears once."""
    import dataclasses

    cs = stability.cases()
    renamed = [dataclasses.replace(c, name=f"renamed {i}") for i, c in enumerate(cs)]
    text = "\n".join(stability.findings([stability.Result(c, "refused", "constructor: x") for c in renamed]))
    assert "No such case in this run" not in text
    assert text.count("renamed ") == sum(c.reading is not None for c in cs)
    readings = list(dict.fromkeys(c.reading for c in cs if c.reading is not None))
    assert len(readings) == 7 and all(text.count(r.text) == 1 for r in readings)
