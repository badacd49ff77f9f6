"""Linearised transverse dynamics of a cell in a flocking solid (SI "Mean square displacement in the
solid phases", eqs. (eq:y), (eq:theta)); x along the mean migration direction:
    dy/dt = v0 theta - mu k y,
    dtheta/dt = -J (theta - (dy/dt)/vbar) + eta,   <eta(t) eta(s)> = 2 Dr delta(t - s).
Substituting dy/dt gives a 2-variable linear SDE dX = A X dt + B dW for X = (y, theta):
    A = [[-mu k, v0], [-J mu k/vbar, -g]],  g = J (1 - v0/vbar),  B = (0, sqrt(2 Dr)).
Derivations:
* stationary covariance from the Lyapunov equation A S + S A^T + B B^T = 0;
* stability: both eigenvalues of A have negative real part iff tr A < 0 and det A > 0
  (2x2 Routh-Hurwitz), which gives mu k + J (1 - v0/vbar) > 0 (det A = J mu k > 0 always);
* eliminating theta = (dy/dt + mu k y)/v0 gives the exact second-order equation
  y'' + (mu k + g) y' + J mu k y = v0 eta, whose overdamped (long-time) reduction is
  y' = -lambda y + v0 eta/(mu k + g), lambda = J mu k/(mu k + g);
* stationary correlation C(t) = <y(t) y(0)> solves the same homogeneous second-order equation
  with C(0) = <y^2>, C'(0+) = v0 <y theta> - mu k <y^2> (= 0);
* transverse MSDs: exact stationary 2(<y^2> - C(t)); reduced-equation stationary
  2 V (1 - e^{-lambda t}); reduced-equation from y(0) = 0: V (1 - e^{-2 lambda t}).
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import functools

import sympy as sp

from spvmpi.theory import symbols as S
from spvmpi.theory.calculus import integrate_exp, long_time_limit, lyapunov, tidy


GAMMA = S.mu * S.k
G = S.J * (1 - S.v0 / S.vbar)  # the effective self-damping of theta
_y = sp.Function("y")
_eta = sp.Function("eta")
# Abstract OU rate and noise amplitude of the reduced equation; the reduced results are derived
# with these and then substituted, which keeps the symbolic checks fast.
_lam = sp.Symbol("lambda", positive=True)
_amp = sp.Symbol("b", positive=True)
#: Stability margin M = mu k + J (1 - v0/vbar) > 0 as a positive symbol; STABLE expresses v0
#: through it so that sympy can decide the sign of decay rates.
M = sp.Symbol("M", positive=True)
STABLE = {S.v0: S.vbar * (S.J + S.mu * S.k - M) / S.J}


def drift() -> sp.Matrix:
    """Drift matrix A of X = (y, theta), after substituting dy/dt into the theta equation."""
    ydot = S.v0 * sp.Symbol("theta") - GAMMA * sp.Symbol("y")
    thdot = -S.J * (sp.Symbol("theta") - ydot / S.vbar)
    rows = [[sp.diff(e, v) for v in (sp.Symbol("y"), sp.Symbol("theta"))] for e in (ydot, thdot)]
    return sp.Matrix(rows).applyfunc(sp.simplify)


def noise() -> sp.Matrix:
    """B B^T for X = (y, theta): only theta is driven, with intensity 2 Dr."""
    return sp.Matrix([[0, 0], [0, 2 * S.Dr]])


@functools.lru_cache(maxsize=None)
def stationary_covariance() -> sp.Matrix:
    """Solve A S + S A^T + B B^T = 0 for S = [[<y^2>, <y theta>], [., <theta^2>]]."""
    return lyapunov(drift(), noise())


def y2_stationary() -> sp.Expr:
    return sp.factor(stationary_covariance()[0, 0])


def theta2_stationary() -> sp.Expr:
    return sp.factor(stationary_covariance()[1, 1])


def y_theta_stationary() -> sp.Expr:
    return sp.factor(stationary_covariance()[0, 1])


@functools.lru_cache(maxsize=None)
def second_order_equation() -> sp.Eq:
    """Exact equation of motion for y(t) after eliminating theta = (y' + mu k y)/v0."""
    y = _y(S.t)
    theta = (sp.diff(y, S.t) + GAMMA * y) / S.v0
    ydot = S.v0 * theta - GAMMA * y
    rhs = -S.J * (theta - ydot / S.vbar) + _eta(S.t)
    eq = sp.expand((sp.diff(theta, S.t) - rhs) * S.v0)
    return sp.Eq(sp.collect(eq + S.v0 * _eta(S.t), [sp.diff(y, S.t, 2), sp.diff(y, S.t), y],
                            sp.factor), S.v0 * _eta(S.t))


def ode_coefficients() -> tuple[sp.Expr, sp.Expr]:
    """(damping, stiffness) of y'' + damping y' + stiffness y = v0 eta."""
    lhs = sp.expand(second_order_equation().lhs)
    y = _y(S.t)
    damping = sp.factor(lhs.coeff(sp.diff(y, S.t)))
    stiffness = sp.factor(lhs.coeff(y).subs(sp.diff(y, S.t), 0))
    return damping, stiffness


def reduced_rate() -> sp.Expr:
    """lambda of the overdamped reduction y' = -lambda y + (v0/damping) eta (drop y'')."""
    damping, stiffness = ode_coefficients()
    return sp.factor(stiffness / damping)


def reduced_noise_amplitude() -> sp.Expr:
    """Coefficient of eta in the reduced first-order equation."""
    damping, _ = ode_coefficients()
    return sp.factor(S.v0 / damping)


def _ou_from_zero() -> sp.Expr:
    """<y^2>(t) of y' = -lam y + amp eta, y(0) = 0: 2 Dr amp^2 int_0^t e^{-2 lam (t - s)} ds."""
    return 2 * S.Dr * _amp**2 * integrate_exp(sp.exp(-2 * _lam * (S.t - S.s1)), S.s1, 0, S.t)


def _ou_variance() -> sp.Expr:
    return long_time_limit(_ou_from_zero(), S.t)


def _ou_msd_stationary() -> sp.Expr:
    """Stationary <[y(t) - y(0)]^2> = 2 (V - C(t)), C(t) = V e^{-lam t} for the OU process."""
    return 2 * (_ou_variance() - _ou_variance() * sp.exp(-_lam * S.t))


def _reduced(expr: sp.Expr) -> sp.Expr:
    return tidy(expr.subs({_lam: reduced_rate(), _amp: reduced_noise_amplitude()}))


def reduced_variance() -> sp.Expr:
    """Stationary variance of the reduced OU equation: amplitude^2 Dr / lambda."""
    return _reduced(_ou_variance())


def reduced_msd_from_zero() -> sp.Expr:
    """<y(t)^2> of the reduced OU equation started at y(0) = 0: V (1 - e^{-2 lambda t})."""
    return _reduced(_ou_from_zero())


def reduced_msd_stationary() -> sp.Expr:
    """<[y(t) - y(0)]^2> of the reduced OU equation in its stationary state: 2V(1 - e^{-lambda t})."""
    return _reduced(_ou_msd_stationary())


@functools.lru_cache(maxsize=None)
def eigenvalues() -> tuple[sp.Expr, sp.Expr]:
    """Roots of the characteristic polynomial s^2 + damping s + stiffness (= eigenvalues of A)."""
    damping, stiffness = ode_coefficients()
    disc = sp.sqrt(damping**2 - 4 * stiffness)
    return (-damping + disc) / 2, (-damping - disc) / 2


@functools.lru_cache(maxsize=None)
def correlation_exact() -> sp.Expr:
    """Stationary C(t) = <y(t) y(0)>, t >= 0, of the exact second-order model:
    C = c1 e^{l1 t} + c2 e^{l2 t} with C(0) = <y^2>, C'(0+) = v0 <y theta> - mu k <y^2>."""
    l1, l2 = eigenvalues()
    c0 = y2_stationary()
    cdot0 = sp.simplify(S.v0 * y_theta_stationary() - GAMMA * y2_stationary())
    c1 = (cdot0 - l2 * c0) / (l1 - l2)
    c2 = (l1 * c0 - cdot0) / (l1 - l2)
    return c1 * sp.exp(l1 * S.t) + c2 * sp.exp(l2 * S.t)


def msd_exact_stationary() -> sp.Expr:
    """Exact transverse <[y(t) - y(0)]^2> in the stationary state: 2(<y^2> - C(t))."""
    return 2 * (y2_stationary() - correlation_exact())


def stability_margin() -> sp.Expr:
    """-tr A = mu k + J (1 - v0/vbar); the flock is linearly stable iff this is > 0 (det A = J mu k)."""
    return sp.factor(-drift().trace())


def determinant() -> sp.Expr:
    return sp.factor(drift().det())


def critical_vbar() -> sp.Expr:
    """vbar at which the stability margin vanishes: the flock is stable iff vbar > this value."""
    return sp.factor(sp.solve(sp.Eq(stability_margin(), 0), S.vbar)[0])


def reduction_parameter() -> sp.Expr:
    """4 stiffness / damping^2: the overdamped reduction needs this << 1 (well-separated real roots;
    slow root = lambda (1 + O(this)))."""
    damping, stiffness = ode_coefficients()
    return sp.factor(4 * stiffness / damping**2)


def residuals() -> dict[str, sp.Expr]:
    """Residuals (all 0): the Lyapunov equation; the roots solve the characteristic polynomial
    (so C(t), a combination of e^{l t}, solves the second-order ODE) and obey Vieta's relations
    with tr A and det A; C matches its initial data; the reduced-equation variance equals the exact
    Lyapunov variance; the reduced MSD solves its moment equation."""
    A, Sig = drift(), stationary_covariance()
    lyap = (A * Sig + Sig * A.T + noise()).applyfunc(sp.simplify)
    damping, stiffness = ode_coefficients()
    C = correlation_exact()
    l1, l2 = eigenvalues()
    out = {f"Lyapunov[{i},{j}]": lyap[i, j] for i in range(2) for j in range(2)}
    for name, root in (("l1", l1), ("l2", l2)):
        out[f"characteristic polynomial at {name}"] = sp.simplify(
            sp.expand(root**2 + damping * root + stiffness))
    out["C(0) - <y^2>"] = sp.simplify(C.subs(S.t, 0) - y2_stationary())
    out["C'(0)"] = sp.simplify(sp.diff(C, S.t).subs(S.t, 0))
    out["reduced variance - exact"] = sp.simplify(reduced_variance() - y2_stationary())
    out["sum of roots - tr A"] = sp.simplify(l1 + l2 - A.trace())
    out["product of roots - det A"] = sp.simplify(sp.expand(l1 * l2) - A.det())
    m = _ou_from_zero()
    out["reduced MSD moment equation"] = sp.simplify(
        sp.diff(m, S.t) + 2 * _lam * m - 2 * S.Dr * _amp**2)
    out["reduced MSD(0)"] = sp.simplify(m.subs(S.t, 0))
    return out


def limit_checks() -> dict[str, sp.Expr]:
    """Residuals (all 0) of limits, for a stable flock: the exact stationary MSD starts at 0; the
    reduced stationary MSD tends to 2 <y^2> and the reduced MSD from 0 to <y^2>; the reduced rate
    tends to J for k -> oo (theta relaxes onto the velocity direction) and equals J at vbar = v0;
    J -> 0 at fixed vbar = v0 the transverse variance diverges like 1/J (free
    rotational diffusion: no restoring torque)."""
    at_v0 = {S.vbar: S.v0}
    return {
        "exact MSD(0)": sp.simplify(msd_exact_stationary().subs(S.t, 0)),
        "reduced MSD(oo) - 2 V": sp.simplify(
            long_time_limit(reduced_msd_stationary().subs(STABLE), S.t)
            - 2 * reduced_variance().subs(STABLE)),
        "reduced from-zero (oo) - V": sp.simplify(
            long_time_limit(reduced_msd_from_zero().subs(STABLE), S.t)
            - reduced_variance().subs(STABLE)),
        "lambda, k -> oo": sp.simplify(sp.limit(reduced_rate(), S.k, sp.oo) - S.J),
        "lambda at vbar = v0 equals J": sp.simplify(reduced_rate().subs(at_v0) - S.J),
        "J <y^2> at J -> 0, vbar = v0": sp.simplify(
            sp.limit(S.J * y2_stationary().subs(at_v0), S.J, 0) - S.v0**2 * S.Dr / GAMMA**2),
    }


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Printed, Result
    common = dict(model=P.FLOCK_MODEL, defaults=P.DEFAULTS)
    stable = dict(domain=stability_margin())
    lin = ("linearised about theta = 0 (valid if <theta^2> << 1)", "stationary state")
    checks = ("flocking.residuals", "flocking.limit_checks")
    y2_t = (Printed("SI-MSD printed <[y(t)]^2>", P.SI_Y2_T, P.DEEP_FLOCK),)
    return (
        Result(name="flocking.y2_stationary",
               title="stationary transverse <y^2> (exact Lyapunov solution)",
               expr=y2_stationary(), assumptions=lin + ("requires stability margin > 0",),
               printed=(Printed("MT-solid: lim MSD = v0^2 Dr/[mu k J (mu k + J(1 - v0/vbar))]",
                                P.MT_Y2),
                        Printed("SI-MSD: lim <y^2> with (1 - v/v0)", P.SI_Y2, P.DEEP_FLOCK)),
               checks=checks, **common, **stable),
        Result(name="flocking.theta2_stationary", title="stationary <theta^2> (linearisation check)",
               expr=theta2_stationary(), assumptions=lin, checks=checks,
               note="Validity of the linearisation: <theta^2> << 1; at vbar = v0 this is "
                    "Dr/J + Dr/(mu k) << 1.", **common, **stable),
        Result(name="flocking.theta2_deep", title="<theta^2> at vbar = v0",
               expr=sp.expand(theta2_stationary().subs(S.vbar, S.v0)), assumptions=lin,
               checks=checks, **common),
        Result(name="flocking.reduced_rate",
               title="relaxation rate lambda of the reduced first-order equation",
               expr=reduced_rate(),
               assumptions=lin[:1] + ("overdamped reduction: drop y'' (needs reduction parameter << 1)",),
               printed=(Printed("SI-MSD reduced equation, rate J mu k/(mu k + J(1 - v/v0))",
                                P.SI_RATE, P.DEEP_FLOCK),),
               note="Exact second-order equation: " + sp.sstr(second_order_equation()), **common),
        Result(name="flocking.reduced_noise", title="noise amplitude of the reduced equation",
               expr=reduced_noise_amplitude(), assumptions=lin[:1],
               printed=(Printed("SI-MSD reduced equation, v0/(mu k + J(1 - v/v0))",
                                S.v0 / P.SI_DENOM, P.DEEP_FLOCK),), **common),
        Result(name="flocking.reduced_msd_from_zero",
               title="<y(t)^2> of the reduced equation, y(0) = 0", expr=reduced_msd_from_zero(),
               assumptions=lin[:1] + ("transient from y(0) = 0", "overdamped reduction"),
               printed=y2_t, variable=S.t, checks=checks, **common, **stable),
        Result(name="flocking.reduced_msd_stationary",
               title="<[y(t) - y(0)]^2> of the reduced equation", expr=reduced_msd_stationary(),
               assumptions=lin + ("overdamped reduction",), printed=y2_t, variable=S.t,
               checks=checks, **common, **stable),
        Result(name="flocking.msd_exact_stationary",
               title="exact transverse stationary MSD (second order)", expr=msd_exact_stationary(),
               assumptions=lin, printed=y2_t, variable=S.t, checks=checks,
               note="Two-exponential (or damped oscillating) relaxation with the roots of "
                    "s^2 + (mu k + J(1 - v0/vbar)) s + J mu k; reduces to the reduced-equation MSD "
                    "only when the reduction parameter is small.", **common, **stable),
        Result(name="flocking.stability_margin",
               title="-tr A: flock linearly stable iff > 0 (det A = J mu k)",
               expr=stability_margin(), assumptions=("linear stability, Routh-Hurwitz 2x2",),
               note="In a rigidly translating tissue the internal forces cancel, so vbar = "
                    "v0 <cos theta> <= v0 and J(1 - v0/vbar) <= 0 lowers the margin below mu k.",
               **common),
        Result(name="flocking.critical_vbar", title="vbar below which the linearised flock is unstable",
               expr=critical_vbar(), assumptions=("linear stability",), **common),
        Result(name="flocking.reduction_parameter",
               title="4 J mu k/damping^2 (reduced equation needs << 1)",
               expr=reduction_parameter(), assumptions=("overdamped reduction validity",),
               note="At vbar = v0 it is 4J/(mu k): the SI's long-time reduction "
                    "needs J << mu k/4, while the stationary <y^2> is exact anyway.", **common),
    )
