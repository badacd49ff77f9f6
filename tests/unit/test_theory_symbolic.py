"""Symbolic checks of theory/: every named result is re-derived (the registry calls the
derivation functions) and substituted back into its moment equations / ODE, its limits are
checked, and the verdicts against the paper's printed forms are asserted."""
import numpy as np
import pytest
import sympy as sp

from spvmpi.theory import abp, euler, flocking, polygon, results, temperature, tethered, transitions
from spvmpi.theory import symbols as S
from spvmpi.theory.result import compare

t, v0, Dr, mu, k, J, vbar = S.t, S.v0, S.Dr, S.mu, S.k, S.J, S.vbar


@pytest.fixture(scope="module")
def registry():
    return {r.name: r for r in results.all_results()}


def _all_zero(d):
    bad = {k_: v for k_, v in d.items() if sp.simplify(v) != 0}
    assert not bad, bad


def test_abp_moment_equations_and_limits():
    _all_zero(abp.moment_residuals())
    _all_zero(abp.limit_checks())
    assert sp.simplify(abp.diffusivity() - v0**2 / (2 * Dr)) == 0
    assert sp.simplify(sp.diff(abp.angular_msd(), t) - 2 * Dr) == 0


def test_tethered_moment_equations_and_limits():
    _all_zero(tethered.moment_residuals())
    _all_zero(tethered.limit_checks())


def test_tethered_stationary_variance_independent_derivation():
    # Stationary variance straight from the Green's function on (-oo, t]:
    # <dr^2> = 2 v0^2 int_0^oo du1 int_0^oo dw e^{-g(2 u1 + w)} e^{-Dr w}  (u2 = u1 + w)
    from spvmpi.theory.calculus import integrate_exp
    g = mu * k
    inner = integrate_exp(sp.exp(-g * (2 * S.s1 + S.s2) - Dr * S.s2), S.s2, 0, sp.oo)
    var = 2 * v0**2 * integrate_exp(inner, S.s1, 0, sp.oo)
    assert sp.simplify(var - tethered.variance()) == 0


def test_flocking_lyapunov_ode_and_limits():
    _all_zero(flocking.residuals())
    _all_zero(flocking.limit_checks())
    eq = flocking.second_order_equation()
    damping, stiffness = flocking.ode_coefficients()
    assert sp.simplify(stiffness - J * mu * k) == 0
    assert sp.simplify(damping - (mu * k + J * (1 - v0 / vbar))) == 0
    assert eq.rhs == v0 * sp.Function("eta")(t)


def test_flocking_stability_condition_matches_eigenvalues():
    A = flocking.drift()
    margin = flocking.stability_margin()
    assert sp.simplify(flocking.determinant() - J * mu * k) == 0
    rng = np.random.default_rng(3)
    args = (mu, k, J, v0, vbar)
    A_f, m_f = sp.lambdify(args, A, "numpy"), sp.lambdify(args, margin, "numpy")
    n_stable = n_unstable = 0
    for _ in range(200):
        vals = (1.0, rng.uniform(0.1, 3), rng.uniform(0.1, 8), 1.0, rng.uniform(0.3, 1.2))
        eig = np.linalg.eigvals(np.array(A_f(*vals), dtype=float))
        stable = bool(np.max(eig.real) < 0)
        assert stable == bool(m_f(*vals) > 0)
        n_stable += stable
        n_unstable += not stable
    assert n_stable > 10 and n_unstable > 10  # both regimes were sampled
    assert sp.simplify(margin.subs(vbar, flocking.critical_vbar())) == 0


def test_linearisation_validity_theta2():
    th2 = flocking.theta2_stationary().subs(vbar, v0)
    assert sp.simplify(th2 - (Dr / J + Dr / (mu * k))) == 0
    # variance positive only in the stable region
    assert sp.simplify(flocking.theta2_stationary() * flocking.stability_margin() * J / Dr
                       - (J + mu * k)) == 0


def test_effective_temperature_conventions(registry):
    assert sp.simplify(temperature.gas().subs(S.d, 1) - v0**2 / (mu * Dr)) == 0
    assert sp.simplify(temperature.gas().subs(S.d, 2) - abp.diffusivity() / mu) == 0
    for name in ("temperature.gas", "temperature.solid", "temperature.flock_deep", "transitions.Jc",
                 "transitions.pc_isotropic", "transitions.pc_flocking"):
        v = registry[name].verdict
        assert v.status == "differs by factor", name
        assert v.agrees_under("d = 1, kappa = 1"), name
        assert not v.agrees_under("d = 2, kappa = 1"), name
    assert registry["temperature.flock"].verdict.agrees_under("d = 1, vbar = v0")


def test_transition_lines_consistent():
    pc = transitions.pc_flocking()
    assert sp.simplify(pc.subs(J, transitions.Jc()) - S.p0) == 0
    assert transitions.J_flock_solid() == Dr
    tau = transitions.tau_cage_from_J_flock()
    assert sp.simplify(transitions.J_flock().subs(S.tau_cage, tau) - J) == 0
    # J -> oo: p_c(J) -> p0*; J = 0 line below p0*
    assert sp.limit(pc, J, sp.oo) == S.p0s


def test_printed_tethered_formulas(registry):
    assert registry["tethered.variance"].verdict.agrees
    v = registry["tethered.msd_stationary"].verdict
    assert v.status == "differs by factor" and sp.simplify(v.factor - Dr / 4) == 0
    v = registry["tethered.msd_stationary_plateau"].verdict
    assert v.status == "differs by factor" and v.factor == sp.Rational(1, 2)
    assert registry["tethered.msd_from_tether"].verdict.status == "differs in form"


def test_printed_flocking_formulas(registry):
    main, si = registry["flocking.y2_stationary"].verdicts
    assert main.agrees
    assert si.status == "differs by factor" and si.agrees_under("vbar = v0")
    for name in ("flocking.reduced_rate", "flocking.reduced_noise"):
        v = registry[name].verdict
        assert v.status == "differs by factor" and v.agrees_under("vbar = v0"), name
    v = registry["flocking.reduced_msd_stationary"].verdict
    assert v.status == "differs in form"
    assert ("vbar = v0", "differs by factor", sp.Rational(1, 2)) in v.under
    v = registry["flocking.reduced_msd_from_zero"].verdict
    assert v.status == "differs in form" and v.under[0][1] == "differs in form"


def test_printed_abp_polygon_and_flock_threshold(registry):
    for name in ("abp.msd", "abp.polarity_correlation", "abp.angular_msd", "polygon.shape_index"):
        assert registry[name].verdict.agrees, name
    # J_flock "agrees" with the printed form only because it restates it: the registry must say
    # so instead of presenting it as a derivation
    for name in ("transitions.J_flock", "transitions.J_flock_solid"):
        assert registry[name].status.startswith("postulate"), name
    assert registry["abp.D0"].verdict.status == "not comparable"


def test_polygon_values():
    q = polygon.shape_index()
    vals = {m: float(q.subs(S.n, m)) for m in (4, 5, 6)}
    assert vals[4] == pytest.approx(4.0, abs=1e-12)
    assert vals[5] == pytest.approx(3.8119, abs=1e-4)
    assert vals[6] == pytest.approx(3.7224, abs=1e-4)
    assert polygon.circle_limit() == 2 * sp.sqrt(sp.pi)


def test_euler_discrete_moments():
    h = S.h
    assert sp.simplify(euler.ou_relative_bias().series(h, 0, 2).removeO()
                       - S.lam_ou * h / 2) == 0
    X, m = euler.tethered_stationary()
    assert sp.simplify(sp.limit(X, h, 0) - tethered.variance()) == 0
    assert sp.simplify(sp.limit(euler.tethered_mean_square_speed(), h, 0)
                       - tethered.mean_square_speed()) == 0
    b = euler.first_order_bias(X, tethered.variance())
    assert sp.simplify(b - Dr * mu * k / (2 * (Dr + mu * k))) == 0
    # perturbative flocking bias against the exact (numeric) discrete Lyapunov solution
    bias = euler.flocking_relative_bias()
    pars = dict(mu_k=1.0, J=2.0, v0=1.0, vbar=0.95, Dr=0.5)
    vals = {mu: 1.0, k: 1.0, J: 2.0, v0: 1.0, vbar: 0.95, Dr: 0.5}
    S0 = np.array(flocking.stationary_covariance().subs(vals).evalf(), dtype=float)
    for dt in (1e-3, 2e-3):
        Sh = euler.flocking_stationary_numeric(dt=dt, **pars)
        rel = (Sh[0, 0] / S0[0, 0] - 1) / dt
        assert rel == pytest.approx(float(bias[0, 0].subs(vals)), rel=5e-3)
    # numeric recursions reproduce the symbolic stationary values
    st = euler.tethered_msd_stationary(1.0, 1.0, 0.5, 0.05, [4000])[0]
    assert st == pytest.approx(2 * float(X.subs({mu: 1, k: 1, v0: 1, Dr: 0.5, h: 0.05})), rel=1e-10)


def test_compare_machinery():
    x = sp.Symbol("x", positive=True)
    assert compare(x**2, x**2).agrees
    v = compare(x, 3 * x)
    assert v.status == "differs by factor" and v.factor == 3
    v = compare(sp.exp(-x * t), sp.exp(-2 * x * t), variable=t)
    assert v.status == "differs in form"
    assert compare(x, None).status == "not comparable"


def test_numeric_functions(registry):
    r = registry["tethered.variance"]
    assert r.numeric(k=1.0) == pytest.approx(1.0 / 1.5)
    assert r.numeric(k=np.array([1.0, 2.0]), v0=2.0).shape == (2,)
    assert registry["transitions.Jc"].numeric(k=0.85, p0=3.5) == pytest.approx(
        0.5 / (0.85 * (3.81 - 3.5)))
    with pytest.raises(TypeError):
        r.numeric(k=1.0, bogus=2.0)
    names = [r.name for r in results.all_results()]
    assert len(names) == len(set(names))


def test_SI_and_main_text_denominators_differ_in_sign_at_first_order():
    # vbar = v0 (1 - eps): J(1 - v0/vbar) ~ -J eps while J(1 - vbar/v0) = +J eps
    eps = sp.Symbol("epsilon", positive=True)
    sub = {vbar: v0 * (1 - eps)}
    mt = sp.series((results.MT_DENOM - mu * k).subs(sub), eps, 0, 2).removeO()
    si = sp.series((results.SI_DENOM - mu * k).subs(sub), eps, 0, 2).removeO()
    assert sp.simplify(mt + J * eps) == 0 and sp.simplify(si - J * eps) == 0


def test_exact_transverse_msd_is_not_the_printed_one(registry):
    v = registry["flocking.msd_exact_stationary"].verdict
    assert v.status == "differs in form"


def test_passive_cage_reference(registry):
    assert sp.simplify(temperature.passive_cage_variance(1) - S.kT / k) == 0
    v = registry["temperature.passive_cage_variance"].verdict
    assert v.status == "differs by factor" and v.factor == sp.Rational(1, 2)


def test_reduction_parameter_and_exact_msd_limits(registry):
    red = registry["flocking.reduction_parameter"]
    A = flocking.drift()
    rng = np.random.default_rng(5)
    msd = registry["flocking.msd_exact_stationary"]
    y2 = registry["flocking.y2_stationary"]
    args = (mu, k, J, v0, vbar)
    A_f = sp.lambdify(args, A, "numpy")
    m_f = sp.lambdify(args, flocking.stability_margin(), "numpy")
    for _ in range(50):
        kk, JJ, vb = rng.uniform(0.2, 3), rng.uniform(0.1, 8), rng.uniform(0.8, 1.0)
        if m_f(1.0, kk, JJ, 1.0, vb) <= 0:
            continue
        eig = np.linalg.eigvals(np.array(A_f(1.0, kk, JJ, 1.0, vb), dtype=float))
        real_roots = bool(np.all(np.abs(eig.imag) < 1e-12))
        assert real_roots == bool(red.numeric(k=kk, J=JJ, vbar=vb) < 1)
        long = msd.numeric(complex_values=True, t=400.0, k=kk, J=JJ, vbar=vb)
        assert long == pytest.approx(2 * y2.numeric(k=kk, J=JJ, vbar=vb), rel=1e-6)


def test_flock_variance_from_the_spectral_density_and_the_kernel():
    # Second derivation of <y^2>: y'' + a y' + b y = v0 eta has |H(w)|^2 = v0^2/((b - w^2)^2 + a^2 w^2)
    # and <y^2> = (1/2 pi) int 2 Dr |H|^2 dw (white noise of intensity 2 Dr), by quadrature.
    from scipy.integrate import quad
    from spvmpi.theory import sde
    y2 = {r.name: r for r in results.all_results()}["flocking.y2_stationary"]
    rng = np.random.default_rng(9)
    for _ in range(5):
        kk, JJ, vb = rng.uniform(0.5, 3), rng.uniform(0.2, 6), rng.uniform(0.9, 1.0)
        a, b = kk + JJ * (1 - 1 / vb), JJ * kk
        if a <= 0:
            continue
        spec = quad(lambda w: 2 * 0.5 / ((b - w * w)**2 + a * a * w * w), -np.inf, np.inf,
                    epsabs=1e-13, epsrel=1e-11)[0] / (2 * np.pi)
        assert spec == pytest.approx(float(y2.numeric(k=kk, J=JJ, vbar=vb)), rel=1e-8)
    # and the linear SDE kernel produces that value (Euler-exact at dt = 0.01, theory.euler)
    run = sde.flocking_linear(4000, 1.0, 0.5, 1.0, 2.0, 1.0, 0.01, 1000, 3000, [0], seed=21)
    m, se = sde.Run.mean_se(run.mean_sq["y2"])
    exact = euler.flocking_stationary_numeric(1.0, 2.0, 1.0, 1.0, 0.5, 0.01)[0, 0]
    assert abs(m - exact) < 4 * se
    assert abs(exact / float(y2.numeric(k=1.0, J=2.0, vbar=1.0)) - 1) < 0.05
