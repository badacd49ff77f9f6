"""The self-consistent flock (theory.selfconsistent): Fokker-Planck solution of the nonlinear
caged aligning cell, its stiff-cage (von Mises) limit, flux balance, the root of vbar = v0<cos>,
and the refusal to return a number where no flocking state exists."""
import pytest
from scipy.special import i0e, i1e

from spvmpi.theory import results
from spvmpi.theory import selfconsistent as sc

G = sc.Grid(16, 24)


def test_von_mises_series():
    assert all(v == 0 for v in sc.stiff_limit_checks().values())
    f = lambda k: i1e(k) / i0e(k)  # noqa: E731
    for kappa in (50.0, 200.0):  # 1 - 1/(2 kappa) - 1/(8 kappa^2) + O(kappa^-3)
        assert f(kappa) == pytest.approx(1 - 1 / (2 * kappa) - 1 / (8 * kappa**2), abs=2 / kappa**3)


def test_stiff_cage_reaches_von_mises():
    # mu k = 40 >> J, Dr: the velocity is pinned to vbar e_x, P(theta) ~ exp((J/Dr) cos theta)
    a = sc.averages(1.0, 0.5, 40.0, 2.0, 0.8, G)
    assert a["cos_theta"] == pytest.approx(i1e(4.0) / i0e(4.0), abs=0.01 + a["cos_theta_grid_error"])
    # and not the mu k = 1 value (the cage compliance matters)
    b = sc.averages(1.0, 0.5, 1.0, 2.0, 0.8, G)
    assert a["cos_theta"] - b["cos_theta"] > 0.1


def test_flux_balance_mean_cage_force():
    # stationary <v> = vbar  =>  mu k <dx> = v0 <cos theta> - vbar (not used by the solver)
    for mk, J, vb in ((1.0, 2.0, 0.8), (2.0, 1.0, 0.4)):
        a = sc.stationary(1.0, 0.5, mk, J, vb, sc.Grid(24, 32))
        assert mk * a["mean_x"] == pytest.approx(a["cos_theta"] - vb, abs=0.01)


def test_no_flock_at_unit_cage_stiffness_and_a_root_at_stiffer_cage():
    with pytest.raises(sc.NoFlockingSolution, match="no self-consistent flock"):
        sc.solve(1.0, 0.5, 1.0, 2.0, grid=G)
    fl = sc.solve(1.0, 0.5, 2.0, 2.0, grid=G)
    assert 0.5 < fl.order < 0.95
    # residual of the equation just solved, re-evaluated independently at the root
    again = sc.averages(1.0, 0.5, 2.0, 2.0, fl.vbar, G)["cos_theta"]
    assert again == pytest.approx(fl.vbar, abs=2e-3)
    assert fl.phi > fl.order  # velocities are better aligned than polarities


def test_linear_variance_refused_outside_stability_margin():
    y2 = results.get("flocking.y2_stationary")
    assert y2.numeric(k=1.0, J=2.0, vbar=0.9) > 0
    with pytest.raises(ValueError, match="outside its domain"):
        y2.numeric(k=0.2, J=2.0, vbar=0.8)
    with pytest.raises(ValueError, match="outside its domain"):
        results.get("temperature.flock").numeric(k=0.2, J=2.0, vbar=0.8)
    # just inside the margin the value is the main text's printed form (an independent expression)
    from spvmpi.theory import printed as P
    from spvmpi.theory import symbols as S
    mt = float(P.MT_Y2.subs({S.v0: 1, S.Dr: 0.5, S.mu: 1, S.k: 0.2, S.J: 2.0, S.vbar: 0.99}))
    assert y2.numeric(k=0.2, J=2.0, vbar=0.99) == pytest.approx(mt, rel=1e-12)


def test_deep_flock_margin_and_order_registered():
    import sympy as sp
    from spvmpi.theory import symbols as S
    assert sp.simplify(sc.deep_flock_margin() - (S.mu * S.k - S.Dr / 2)) == 0
    r = results.get("selfconsistent.stiff_order")
    assert float(r.numeric(J=2.0, Dr=0.5)) == pytest.approx(i1e(4.0) / i0e(4.0), rel=1e-12)
    v = results.get("selfconsistent.deep_flock_margin").verdict
    assert v.status == "differs by factor"
    assert sp.simplify(v.factor - 2 * S.mu * S.k / (2 * S.mu * S.k - S.Dr)) == 0
