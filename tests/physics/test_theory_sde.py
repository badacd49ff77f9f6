"""Euler-Maruyama simulations of the reduced models against the derived results.

Tolerances: |sim - Euler-exact| < 4 se and |sim - continuous| < 4 se + |Euler bias|, with se the
standard error over independent particles (theory.validation.Check.passed). Two time steps,
0.01 and 0.1; at 0.1 the derived O(dt) bias must be resolved (|z_theory| large while the
Euler-exact comparison stays within 4 se). Fixed seeds; each test takes a few seconds.
"""
import pytest

from spvmpi.theory import validation as V

N = 10000


def _assert_all(checks):
    bad = [c.row() for c in checks if not c.passed]
    assert not bad, bad


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_free_abp(dt):
    _assert_all(V.check_free_abp(n=N, dt=dt, times=(1.0, 4.0, 10.0)))


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_tethered_transient(dt):
    _assert_all(V.check_tethered_transient(n=N, dt=dt, times=(1.0, 5.0, 20.0)))


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_tethered_stationary(dt):
    checks = V.check_tethered_stationary(n=N, dt=dt, t_burn=15.0, t_prod=20.0,
                                         lags=(1.0, 5.0, 20.0))
    _assert_all(checks)
    if dt == 0.1:
        var = checks[0]
        # the Euler bias (relative Dr mu k dt/(2(Dr + mu k)) ~ 1.7%) is resolved by the data
        assert var.bias > 10 * var.se and abs(var.z_theory) > 8 and abs(var.z_discrete) < 4


@pytest.mark.parametrize("dt,vbar", [(0.01, 1.0), (0.1, 1.0), (0.01, 0.9)])
def test_flocking_linear(dt, vbar):
    checks = V.check_flocking_linear(n=N, dt=dt, vbar=vbar, t_burn=10.0, t_prod=15.0,
                                     lags=(0.5, 2.0, 8.0))
    _assert_all(checks)
    if vbar == 1.0:
        msd = {c.label.split("(")[1].split(")")[0]: c for c in checks if "MSD" in c.label}
        # underdamped at J = 2, mu k = 1 (reduction parameter 8): the transverse MSD overshoots
        # its plateau 2<y^2>, which the SI's first-order reduced equation cannot produce
        assert msd["t=2"].sim > msd["t=8"].sim + 4 * msd["t=2"].se


def test_nonlinear_aligning_particle_approaches_linear_theory_at_small_noise():
    small = V.nonlinear_vs_linear(n=2000, Dr=0.02, t_burn=10.0, t_prod=15.0)
    assert abs(small["theta2"]["ratio"] - 1) < 0.04
    assert abs(small["y2"]["ratio"] - 1) < 0.05
    paper = V.nonlinear_vs_linear(n=2000, Dr=0.5, t_burn=10.0, t_prod=15.0)
    # at the paper's Dr the linearisation overestimates <y^2> by far more than the error bars
    assert paper["y2"]["ratio"] < 0.8
    # the nonlinear values themselves: Fokker-Planck solution of the same model (independent of
    # the SDE), within 4 se + the FP grid-error bound + an O(dt) allowance of 0.005
    from spvmpi.theory import selfconsistent as sc
    fp = sc.averages(1.0, paper["Dr"], paper["mu_k"], paper["J"], 1.0, sc.Grid(24, 32))
    for key, sim in (("cos_theta", paper["cos"]), ("y2", paper["y2"])):
        assert abs(sim["sim"] - fp[key]) < 4 * sim["se"] + fp[key + "_grid_error"] + 0.005, key
