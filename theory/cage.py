"""The cage beyond the variance: fourth moment and non-Gaussian parameter of the tethered cell.

Model (SI "Mean square displacement in the solid phases", eq. (j0); theory.tethered), units
length sqrt(A0), time 1/(mu K_A A0), gamma = mu k:
    d(dr) = (v0 n - gamma dr) dt,   dtheta = sqrt(2 Dr) dW.
In the polarity frame, u = dr.n and w = dr.n_perp (n_perp = (-sin theta, cos theta)), Ito's
formula gives a linear-drift system with linear multiplicative noise,
    du = [v0 - (gamma + Dr) u] dt + sqrt(2 Dr) w dW,   dw = -(gamma + Dr) w dt - sqrt(2 Dr) u dW,
with generator L = [v0 - (gamma + Dr) u] d_u - (gamma + Dr) w d_w
                  + Dr (w^2 d_uu - 2 u w d_uw + u^2 d_ww)
                = (v0 - gamma u) d_u - gamma w d_w + Dr (w d_u - u d_w)^2
(the rotation generator squared carries the Ito drift -Dr (u d_u + w d_w)).
L maps polynomials of degree n in (u, w) to degree <= n, so the stationary moments
E[u^p w^q] (0 = <L u^p w^q>) close order by order: the "closed moment hierarchy". Solving it to
order 4 gives <|dr|^2> = <u^2 + w^2> and <|dr|^4> = <(u^2 + w^2)^2>.

Independent check (moment_residuals): the complex moments M(a, b) = <z^a zbar^b e^{i(b-a) theta}>,
z = dx + i dy, obey the recursion (gamma (a + b) + Dr (b - a)^2) M(a, b) = v0 [a M(a-1, b) +
b M(a, b-1)], M(0, 0) = 1 (generator in lab coordinates); |dr|^4 = M(2, 2).

Non-Gaussian parameter (2D convention, as spvmpi.analysis.motion.alpha2 with dim = 2):
alpha2 = <r^4>/(2 <r^2>^2) - 1; 0 for a Gaussian (thermal) cage. Displacements at long lags in
a solid are differences of two independent, isotropic cage samples, dr1 - dr2, whose alpha2 is
exactly half the cage's (displacement_alpha2_plateau). alpha2 < 0 (platykurtic): the cell is
pushed out to a ring |dr| ~ v0/gamma by its persistent self-propulsion (Dr -> 0: alpha2 -> -1/2,
a sharp ring); alpha2 -> 0 only in the passive limit Dr -> oo at fixed D0 = v0^2/(2 Dr).
A measured alpha2 > 0 in the solid therefore cannot come from one harmonic cage: it signals
heterogeneous cages or rare escapes (hops).
"""
from __future__ import annotations

import functools
import itertools

import sympy as sp

from spvmpi.theory import symbols as S

GAMMA = S.mu * S.k
_u, _w = sp.symbols("u w", real=True)


def generator(f: sp.Expr) -> sp.Expr:
    """L f for the polarity-frame coordinates (u, w): Ito drift and the diffusion
    Dr (w^2 d_uu - 2 u w d_uw + u^2 d_ww) of the noise vector sqrt(2 Dr) (w, -u)."""
    g = GAMMA + S.Dr
    diff2 = (_w**2 * sp.diff(f, _u, 2) - 2 * _u * _w * sp.diff(f, _u, _w)
             + _u**2 * sp.diff(f, _w, 2))
    return sp.expand((S.v0 - g * _u) * sp.diff(f, _u) - g * _w * sp.diff(f, _w) + S.Dr * diff2)


@functools.lru_cache(maxsize=None)
def stationary_moments(order: int = 4) -> dict[tuple[int, int], sp.Expr]:
    """{(p, q): E[u^p w^q]} for 1 <= p + q <= order, from 0 = <L u^p w^q>."""
    keys = [(p, n - p) for n in range(1, order + 1) for p in range(n + 1)]
    unknown = {key: sp.Symbol(f"m_{key[0]}_{key[1]}") for key in keys}

    def expect(poly):
        out = sp.Integer(0)
        for (p, q), c in sp.Poly(poly, _u, _w).terms():
            out += c * (1 if p + q == 0 else unknown[(p, q)])
        return out

    eqs = [expect(generator(_u**p * _w**q)) for p, q in keys]
    sol = sp.solve(eqs, list(unknown.values()), dict=True)[0]
    return {key: sp.factor(sol[sym]) for key, sym in unknown.items()}


def _moment(poly: sp.Expr) -> sp.Expr:
    m = stationary_moments()
    out = sum(c * m[(p, q)] for (p, q), c in sp.Poly(sp.expand(poly), _u, _w).terms())
    return sp.factor(sp.simplify(out))


@functools.lru_cache(maxsize=None)
def second_moment() -> sp.Expr:
    """Stationary <|dr|^2> (equals theory.tethered.variance)."""
    return _moment(_u**2 + _w**2)


@functools.lru_cache(maxsize=None)
def fourth_moment() -> sp.Expr:
    """Stationary <|dr|^4>."""
    return _moment((_u**2 + _w**2)**2)


def alpha2_of(m2: sp.Expr, m4: sp.Expr) -> sp.Expr:
    """2D non-Gaussian parameter <r^4>/(2 <r^2>^2) - 1."""
    return sp.factor(sp.simplify(m4 / (2 * m2**2) - 1))


@functools.lru_cache(maxsize=None)
def alpha2() -> sp.Expr:
    """Non-Gaussian parameter of the caged position."""
    return alpha2_of(second_moment(), fourth_moment())


@functools.lru_cache(maxsize=None)
def displacement_moments() -> tuple[sp.Expr, sp.Expr]:
    """(<|D|^2>, <|D|^4>) of D = dr1 - dr2, two independent isotropic cage samples: expand
    |D|^4 = (r1^2 + r2^2 - 2 r1 r2 cos phi)^2 and average phi uniformly (isotropy)."""
    r1, r2, phi = sp.symbols("r_1 r_2 phi", positive=True)
    avg = lambda e: sp.integrate(sp.expand(e), (phi, 0, 2 * sp.pi)) / (2 * sp.pi)  # noqa: E731
    d2 = avg(r1**2 + r2**2 - 2 * r1 * r2 * sp.cos(phi))
    d4 = avg((r1**2 + r2**2 - 2 * r1 * r2 * sp.cos(phi))**2)
    m2, m4 = second_moment(), fourth_moment()

    def over_samples(e):  # E over independent r1, r2 with the cage moments
        e = sp.expand(e)
        out = sp.Integer(0)
        for (a, b), c in sp.Poly(e, r1, r2).terms():
            mom = {0: 1, 2: m2, 4: m4}
            out += c * mom[a] * mom[b]
        return sp.factor(out)
    return over_samples(d2), over_samples(d4)


@functools.lru_cache(maxsize=None)
def displacement_alpha2_plateau() -> sp.Expr:
    """alpha2 of long-lag displacements in the J = 0 solid (exactly alpha2()/2)."""
    d2, d4 = displacement_moments()
    return alpha2_of(d2, d4)


def _complex_moments(order: int = 2) -> dict[tuple[int, int], sp.Expr]:
    """M(a, b) from the lab-frame recursion (independent of the (u, w) derivation)."""
    M = {(0, 0): sp.Integer(1)}
    for a, b in sorted(itertools.product(range(order + 1), repeat=2), key=sum):
        if (a, b) == (0, 0):
            continue
        rhs = (a * M[(a - 1, b)] if a else 0) + (b * M[(a, b - 1)] if b else 0)
        M[(a, b)] = sp.factor(S.v0 * rhs / (GAMMA * (a + b) + S.Dr * (b - a)**2))
    return M


def moment_residuals() -> dict[str, sp.Expr]:
    """Residuals (all 0): every moment equation 0 = <L u^p w^q> with the solution substituted;
    the lab-frame complex recursion gives the same <|dr|^2>, <|dr|^4>; <|dr|^2> is
    theory.tethered.variance."""
    from spvmpi.theory import tethered
    m = stationary_moments()
    out = {}
    for (p, q) in m:
        lf = generator(_u**p * _w**q)
        val = sum(c * (1 if a + b == 0 else m[(a, b)])
                  for (a, b), c in sp.Poly(lf, _u, _w).terms())
        out[f"<L u^{p} w^{q}>"] = sp.simplify(val)
    M = _complex_moments()
    out["|dr|^2: complex recursion"] = sp.simplify(M[(1, 1)] - second_moment())
    out["|dr|^4: complex recursion"] = sp.simplify(M[(2, 2)] - fourth_moment())
    out["|dr|^2 - tethered.variance"] = sp.simplify(second_moment() - tethered.variance())
    return out


def limit_checks() -> dict[str, sp.Expr]:
    """Residuals (all 0): Dr -> 0 ring (alpha2 -> -1/2); passive limit Dr -> oo at fixed
    D0 = v0^2/(2 Dr) (alpha2 -> 0, Gaussian); displacement plateau = alpha2/2."""
    D0 = sp.Symbol("D_0", positive=True)
    passive = alpha2().subs(S.v0, sp.sqrt(2 * D0 * S.Dr))
    return {
        "Dr -> 0: alpha2 + 1/2": sp.simplify(sp.limit(alpha2(), S.Dr, 0) + sp.Rational(1, 2)),
        "Dr -> oo at fixed D0: alpha2": sp.simplify(sp.limit(passive, S.Dr, sp.oo)),
        "displacement plateau - alpha2/2": sp.simplify(displacement_alpha2_plateau() - alpha2() / 2),
    }


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Result
    common = dict(model=P.TETHER_MODEL, defaults=P.DEFAULTS,
                  checks=("cage.moment_residuals", "cage.limit_checks",
                          "tests/physics/test_theory_cage.py (SDE, dt = 0.01 and 0.05)"))
    st = ("stationary state", "exact (closed moment hierarchy to order 4)")
    return (
        Result(name="cage.fourth_moment", title="stationary <|dr|^4> of the caged cell",
               expr=fourth_moment(), assumptions=st, **common),
        Result(name="cage.alpha2", title="non-Gaussian parameter of the caged position "
               "(2D: <r^4>/(2<r^2>^2) - 1)", expr=alpha2(), assumptions=st,
               note="Negative for every Dr, mu k: the persistent drive pushes the cell onto a "
                    "ring |dr| ~ v0/(mu k) (Dr -> 0: -1/2); 0 only in the passive limit.",
               **common),
        Result(name="cage.displacement_alpha2_plateau",
               title="alpha2 of long-lag displacements in the J = 0 solid",
               expr=displacement_alpha2_plateau(),
               assumptions=st + ("lag >> 1/(mu k), 1/Dr: two independent isotropic cage samples",),
               note="Exactly half the cage alpha2. A measured plateau > 0 is outside the "
                    "single-harmonic-cage picture (cage heterogeneity or hops).", **common),
    )


def simulate(mu_k: float = 1.0, v0: float = 1.0, Dr: float = 0.5, dt: float = 0.01,
             n: int = 20000, seed: int = 1, n_samples: int = 10) -> dict:
    """Euler-Maruyama estimate (theory.sde.tethered) of <|dr|^2>, <|dr|^4>, alpha2 and the
    long-lag displacement alpha2: n independent particles, burn-in 20/min(mu_k, Dr), then
    n_samples cage samples 10/min(mu_k, Dr) apart (independent up to e^-10). Standard errors
    over particles; alpha2's by the delta method on the per-particle means (r2, r4)."""
    import numpy as np

    from spvmpi.theory import sde
    slow = min(mu_k, Dr)
    gap = int(round(10.0 / (slow * dt)))
    run = sde.tethered(n, v0, Dr, mu_k, dt, n_burn=2 * gap, n_prod=gap * (n_samples - 1),
                       lag_steps=np.arange(n_samples) * gap, seed=seed)
    r2 = run.sq_pos.mean(axis=0)
    r4 = (run.sq_pos**2).mean(axis=0)
    m2, m4 = r2.mean(), r4.mean()
    a2 = m4 / (2 * m2**2) - 1
    grad = np.array([-m4 / m2**3, 1 / (2 * m2**2)])
    cov = np.cov(np.stack([r2, r4])) / n
    a2_se = float(np.sqrt(grad @ cov @ grad))
    # displacements between the first and the last sample (independent cage samples)
    dsq = run.sq_disp[-1]
    d2, d4 = dsq.mean(), (dsq**2).mean()
    cd = np.cov(np.stack([dsq, dsq**2])) / n
    gd = np.array([-d4 / d2**3, 1 / (2 * d2**2)])
    return {"r2": (float(m2), float(r2.std(ddof=1) / np.sqrt(n))),
            "r4": (float(m4), float(r4.std(ddof=1) / np.sqrt(n))),
            "alpha2": (float(a2), a2_se),
            "disp_alpha2": (float(d4 / (2 * d2**2) - 1), float(np.sqrt(gd @ cd @ gd))),
            "n": n, "dt": dt, "mu_k": mu_k, "v0": v0, "Dr": Dr}
