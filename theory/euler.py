"""Exact moments of the Euler(-Maruyama) discretisations of the reduced models, with step h = dt.

The SPV simulations (and theory.sde) use the explicit Euler scheme; its stationary moments differ
from the continuous-time ones by O(h). Here they are derived exactly for the discrete schemes so
that a simulation can be compared both with the discrete-time value (no bias allowance) and with
the continuous-time theory (allowing the derived bias).

Schemes (xi standard normal, one per step and angle):
* OU process dx = -lam x dt + sqrt(2 D) dW:  x' = (1 - lam h) x + sqrt(2 D h) xi.
* tethered ABP (theory.tethered):  x' = (1 - g h) x + v0 h n,  theta' = theta + sqrt(2 Dr h) xi,
  g = mu k (g = 0: free ABP). With rho = 1 - g h and q = E[cos(sqrt(2 Dr h) xi)] = e^{-Dr h},
  the moments X = <|x|^2>, m = <x.n> obey the closed linear recursion
  X' = rho^2 X + 2 rho v0 h m + v0^2 h^2,   m' = q (rho m + v0 h)
  (n' = R(dtheta) n with E[R] = q I, dtheta independent of the past).
* linearised flocking solid (theory.flocking): X' = (I + h A) X + sqrt(h) B xi, whose stationary
  covariance solves the discrete Lyapunov equation S = (I + hA) S (I + hA)^T + h B B^T.
"""
from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from spvmpi.theory import flocking
from spvmpi.theory import symbols as S
from spvmpi.theory.calculus import lyapunov
from spvmpi.theory.tethered import GAMMA

_lam = S.lam_ou
_D = S.D_ou


def ou_variance() -> sp.Expr:
    """Stationary variance of the Euler OU scheme: fixed point of V = (1 - lam h)^2 V + 2 D h."""
    V = sp.Symbol("V")
    sol = sp.solve(sp.Eq(V, (1 - _lam * S.h)**2 * V + 2 * _D * S.h), V)[0]
    return sp.factor(sol)


def ou_relative_bias() -> sp.Expr:
    """(V_h - D/lam)/(D/lam) = lam h/(2 - lam h) = lam h/2 + O(h^2)."""
    return sp.factor(sp.simplify(ou_variance() / (_D / _lam) - 1))


@functools.lru_cache(maxsize=None)
def tethered_stationary() -> tuple[sp.Expr, sp.Expr]:
    """(X, m): stationary <|x|^2> and <x.n> of the Euler tethered-ABP scheme."""
    X, m = sp.symbols("X m")
    rho, q = 1 - GAMMA * S.h, sp.exp(-S.Dr * S.h)
    sol = sp.solve([sp.Eq(X, rho**2 * X + 2 * rho * S.v0 * S.h * m + S.v0**2 * S.h**2),
                    sp.Eq(m, q * (rho * m + S.v0 * S.h))], [X, m], dict=True)[0]
    return sp.factor(sol[X]), sp.factor(sol[m])


def tethered_variance() -> sp.Expr:
    return tethered_stationary()[0]


def tethered_mean_square_speed() -> sp.Expr:
    """Stationary <|v_n|^2> with v_n = v0 n_n - mu k x_n (the velocity used in the step)."""
    X, m = tethered_stationary()
    return sp.factor(S.v0**2 - 2 * GAMMA * S.v0 * m + GAMMA**2 * X)


@functools.lru_cache(maxsize=None)
def flocking_stationary() -> sp.Matrix:
    """Stationary covariance of (y, theta) under the Euler scheme of the linearised flock.
    Expanding S = (I + hA) S (I + hA)^T + h Q gives exactly A S + S A^T + (Q + h A S A^T) = 0,
    solved here as a linear system."""
    syy, syt, stt = sp.symbols("s_yy s_yt s_tt")
    Sig = sp.Matrix([[syy, syt], [syt, stt]])
    Mh = sp.eye(2) + S.h * flocking.drift()
    eqs = Mh * Sig * Mh.T + S.h * flocking.noise() - Sig
    sol = sp.solve([eqs[0, 0], eqs[0, 1], eqs[1, 1]], [syy, syt, stt], dict=True)[0]
    return Sig.subs(sol).applyfunc(sp.factor)


def flocking_relative_bias() -> sp.Matrix:
    """First-order relative bias of each stationary moment: S_h = S_0 + h S_1 + O(h^2) with
    A S_1 + S_1 A^T + A S_0 A^T = 0 (from the exact identity above); returns S_1/S_0 elementwise."""
    A = flocking.drift()
    S0 = flocking.stationary_covariance()
    S1 = lyapunov(A, A * S0 * A.T)
    return sp.Matrix(2, 2, lambda i, j: sp.factor(sp.cancel(S1[i, j] / S0[i, j])))


def first_order_bias(discrete: sp.Expr, continuous: sp.Expr) -> sp.Expr:
    """Coefficient b of the relative bias discrete/continuous - 1 = b h + O(h^2)."""
    # Replace exp(c h) by its cubic Taylor polynomial (enough for the first order of a ratio whose
    # numerator and denominator are O(h)); the series of the rational remainder is fast.
    poly = lambda e: sum((e.args[0])**j / sp.factorial(j) for j in range(4))  # noqa: E731
    ratio = (discrete / continuous).replace(lambda e: isinstance(e, sp.exp) and e.has(S.h), poly)
    ratio = sp.cancel(sp.together(ratio))
    if sp.cancel(ratio.subs(S.h, 0) - 1) != 0:
        raise ValueError("discrete result does not tend to the continuous one as h -> 0")
    return sp.factor(sp.cancel(sp.diff(ratio, S.h)).subs(S.h, 0))


# ----------------------------------------------------------------------------------------------
# Numeric recursions (exact for the discrete scheme) for time-dependent moments.

def tethered_msd_from_tether(mu_k: float, v0: float, Dr: float, dt: float, steps) -> np.ndarray:
    """<|x_s|^2> after s Euler steps from x_0 = 0, random theta_0 (mu_k = 0: free ABP)."""
    steps = np.asarray(steps, dtype=np.int64)
    rho, q = 1.0 - mu_k * dt, np.exp(-Dr * dt)
    X, m = 0.0, 0.0
    out = np.empty(steps.size)
    want = {int(s): i for i, s in enumerate(steps)}
    for s in range(int(steps.max()) + 1):
        if s in want:
            out[want[s]] = X
        X, m = rho**2 * X + 2 * rho * v0 * dt * m + (v0 * dt)**2, q * (rho * m + v0 * dt)
    return out


def tethered_msd_stationary(mu_k: float, v0: float, Dr: float, dt: float, steps) -> np.ndarray:
    """<|x_s - x_0|^2> at lag s in the stationary state of the Euler scheme:
    2(X - C_s), C_{s+1} = rho C_s + v0 h q^s m, C_0 = X."""
    X_expr, m_expr = tethered_stationary()
    vals = {S.mu: 1.0, S.k: mu_k, S.v0: v0, S.Dr: Dr, S.h: dt}
    X, m = float(X_expr.subs(vals)), float(m_expr.subs(vals))
    steps = np.asarray(steps, dtype=np.int64)
    rho, q = 1.0 - mu_k * dt, np.exp(-Dr * dt)
    C = X
    out = np.empty(steps.size)
    want = {int(s): i for i, s in enumerate(steps)}
    for s in range(int(steps.max()) + 1):
        if s in want:
            out[want[s]] = 2 * (X - C)
        C = rho * C + v0 * dt * q**s * m
    return out


def flocking_drift_numeric(mu_k: float, J: float, v0: float, vbar: float) -> np.ndarray:
    """spvmpi.theory.flocking.drift() evaluated (mu = 1, k = mu_k)."""
    vals = {S.mu: 1.0, S.k: mu_k, S.J: J, S.v0: v0, S.vbar: vbar}
    return np.array(flocking.drift().subs(vals).evalf(), dtype=float)


def flocking_stationary_numeric(mu_k: float, J: float, v0: float, vbar: float, Dr: float,
                                dt: float) -> np.ndarray:
    """Exact stationary covariance of the Euler scheme, S = M S M^T + dt Q with M = I + dt A,
    solved numerically (scipy discrete Lyapunov); equals flocking_stationary() evaluated."""
    from scipy.linalg import solve_discrete_lyapunov
    Mh = np.eye(2) + dt * flocking_drift_numeric(mu_k, J, v0, vbar)
    Q = np.array([[0.0, 0.0], [0.0, 2.0 * Dr * dt]])
    return solve_discrete_lyapunov(Mh, Q)


def flocking_msd_stationary(mu_k: float, J: float, v0: float, vbar: float, Dr: float, dt: float,
                            steps) -> np.ndarray:
    """Transverse <[y_s - y_0]^2> at lag s for the stationary Euler scheme: 2(S_yy - [M^s S]_yy)."""
    Sig = flocking_stationary_numeric(mu_k, J, v0, vbar, Dr, dt)
    A = flocking_drift_numeric(mu_k, J, v0, vbar)
    Mh = np.eye(2) + dt * A
    steps = np.asarray(steps, dtype=np.int64)
    out = np.empty(steps.size)
    want = {int(s): i for i, s in enumerate(steps)}
    P = Sig.copy()
    for s in range(int(steps.max()) + 1):
        if s in want:
            out[want[s]] = 2 * (Sig[0, 0] - P[0, 0])
        P = Mh @ P
    return out


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory import tethered
    from spvmpi.theory.result import Result
    D = P.DEFAULTS
    tm, fm = "Euler scheme of " + P.TETHER_MODEL, "Euler scheme of " + P.FLOCK_MODEL
    fb = flocking_relative_bias()
    first = ("O(dt) term, from A S1 + S1 A^T + A S0 A^T = 0",)
    return (
        Result(name="euler.tethered_variance", title="stationary <|dr|^2> of the Euler scheme (step dt)",
               expr=tethered_variance(), model=tm,
               assumptions=("stationary state of the discrete scheme", "exact in dt"), defaults=D),
        Result(name="euler.tethered_variance_bias",
               title="first-order relative bias of the Euler variance",
               expr=first_order_bias(tethered_variance(), tethered.variance()) * S.h, model=tm,
               assumptions=("O(dt) term of (discrete/continuous - 1)",), defaults=D),
        Result(name="euler.tethered_mean_square_speed_bias",
               title="first-order relative bias of Euler <|v|^2>",
               expr=first_order_bias(tethered_mean_square_speed(),
                                     tethered.mean_square_speed()) * S.h,
               model=tm, assumptions=("O(dt) term",), defaults=D),
        Result(name="euler.flocking_y2_bias", title="first-order relative bias of the Euler <y^2>",
               expr=fb[0, 0] * S.h, model=fm, assumptions=first, defaults=D),
        Result(name="euler.flocking_theta2_bias",
               title="first-order relative bias of the Euler <theta^2>",
               expr=fb[1, 1] * S.h, model=fm, assumptions=first, defaults=D),
        Result(name="euler.ou_variance",
               title="stationary variance of the Euler scheme of an OU process",
               expr=ou_variance(), model="dx = -lambda x dt + sqrt(2 D) dW, Euler step h",
               assumptions=("stationary state of the discrete scheme", "exact in h"), defaults=D,
               note="Relative bias lambda h/(2 - lambda h) = lambda h/2 + O(h^2)."),
    )
