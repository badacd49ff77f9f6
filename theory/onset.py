"""The flocking onset of a solid tissue from its own elasticity: the rigid-tissue limit, its first
correction in the caged velocity noise, and the Kuramoto limit (sympy).

Setting (paper eqs. 2-3): cell i moves at v_i = v_cm + w_i, with v_cm = (v0/N) sum_j n_j the
centre-of-mass velocity (the internal forces sum to zero) and w_i the caged velocity, the part
of v_i relative to the tissue; its polarity obeys dtheta_i = -J sin(theta_i - phi_i) dt +
sqrt(2 Dr) dW_i with phi_i = arg v_i.

Rigid limit (all non-translation modes infinitely stiff): w_i = 0, every cell aligns on the one
direction psi of v_cm, and the mean field (N -> oo) is the von Mises law
P(theta) ~ exp((J/Dr) cos(theta - psi)) with r = |<n>| = I1(J/Dr)/I0(J/Dr) > 0 for every J > 0
(theory.selfconsistent.stiff_order): a rigid tissue flocks at any J, J_c = 0.

First correction (small caged velocity noise, sigma^2 = <|w_i|^2> << v0^2): near the onset
|v_cm| = V = v0 r is small compared with |w_i|, so phi_i is mostly the direction of w_i. If w_i
is isotropic, independent of theta_i and fast compared with 1/Dr and 1/J, the torque averages
over w to -J <sin(theta - phi)>_w = -J V (<1/|w|>/2) sin(theta - psi) (`direction_response`):
a von Mises field h = J V <1/|w|>/2, whose linear response is <cos(theta - psi)> = h/(2 Dr)
(`von_mises_response`). Self-consistency r = h/(2 Dr) with V = v0 r gives the threshold
    J_c = 4 Dr/(v0 <1/|w|>) = 4 Dr sigma/(sqrt(pi) v0)   (Gaussian w: <1/|w|> = sqrt(pi)/sigma)
(`first_correction`). Neglected: the correlation of w_i with the cell's own polarity (the
regression of w_i on n_i is 2 sigma^2/v0^2, theory.normal_modes, so it shifts phi_i - theta_i by
O(sigma/v0)) and the extra angular noise J^2 tau_w of a finite correlation time tau_w of w: both
enter at relative order sigma/v0. sigma comes from the mode sums of the relaxed tissue
(theory.normal_modes.mode_sums, "v2_cm"): sigma^2 = (1/N) sum_n v0^2 Dr/(2 (Dr + mu lambda_n)),
intensive (it converges as N -> oo, unlike the MSD plateau), and sigma^2 -> 0 as H -> oo.
With stiff modes sigma^2 ~ Dr, so J_c/Dr ~ sqrt(Dr): the onset rises faster than Dr.

Kuramoto limit: with the linear alignment torque -(J/v0)|v_i| sin(theta_i - phi_i) (the variant
`alignment="linear"` of theory.harmonic_network) in the rigid limit, the torque is
-(J/N) sum_j sin(theta_i - theta_j): the Kuramoto model with K = J, threshold K_c = 2 Dr; a zero-mean
w_i independent of theta_i leaves it unchanged at first order (`kuramoto_threshold`).
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import functools

import sympy as sp

from spvmpi.theory import symbols as S

sigma = sp.Symbol("sigma_w", positive=True)  # rms caged velocity sqrt(<|w_i|^2>)
inv_w = sp.Symbol("m_inv", positive=True)  # <1/|w_i|>
_h = sp.Symbol("h", positive=True)  # von Mises field
_th = sp.Symbol("theta", real=True)
_al = sp.Symbol("alpha", real=True)
_rho = sp.Symbol("rho", positive=True)
_V = sp.Symbol("V", nonnegative=True)
_r = sp.Symbol("r", positive=True)


def von_mises_density() -> sp.Expr:
    """Unnormalised stationary density of dtheta = -h sin(theta) dt + sqrt(2 Dr) dW."""
    return sp.exp(_h * sp.cos(_th) / S.Dr)


def von_mises_checks() -> dict[str, sp.Expr]:
    """Residuals (0): the density solves the stationary Fokker-Planck equation
    0 = d_theta(h sin(theta) P) + Dr d_theta^2 P."""
    P = von_mises_density()
    fp = sp.diff(_h * sp.sin(_th) * P, _th) + S.Dr * sp.diff(P, _th, 2)
    return {"stationary FP residual": sp.simplify(fp)}


@functools.lru_cache(maxsize=None)
def von_mises_response() -> sp.Expr:
    """d<cos theta>/dh at h = 0: <cos^2 theta>_0/Dr = 1/(2 Dr) (derived from the density)."""
    P = von_mises_density()
    mean = sp.integrate(sp.cos(_th) * sp.diff(P, _h).subs(_h, 0), (_th, -sp.pi, sp.pi)) / \
        sp.integrate(P.subs(_h, 0), (_th, -sp.pi, sp.pi))
    return sp.simplify(mean)


@functools.lru_cache(maxsize=None)
def direction_response() -> sp.Expr:
    """d<cos phi>/dV at V = 0 for phi = arg(V e_x + w), w = rho (cos alpha, sin alpha) averaged
    over a uniform alpha at fixed rho: 1/(2 rho); averaged over |w| it is <1/|w|>/2."""
    cos_phi = (_V + _rho * sp.cos(_al)) / sp.sqrt(_V**2 + 2 * _V * _rho * sp.cos(_al) + _rho**2)
    d = sp.simplify(sp.diff(cos_phi, _V).subs(_V, 0))
    return sp.simplify(sp.integrate(d, (_al, 0, 2 * sp.pi)) / (2 * sp.pi))


@functools.lru_cache(maxsize=None)
def gaussian_inverse_speed() -> sp.Expr:
    """<1/|w|> of an isotropic 2D Gaussian w with <|w|^2> = sigma^2: sqrt(pi)/sigma."""
    s2 = sigma**2 / 2  # per component
    density = _rho / s2 * sp.exp(-_rho**2 / (2 * s2))  # of |w|
    return sp.simplify(sp.integrate(density / _rho, (_rho, 0, sp.oo)))


def _threshold(field_per_r: sp.Expr) -> sp.Expr:
    """J at which r = chi h(r) has a nontrivial root for h = field_per_r * r (linear in J)."""
    sol = sp.solve(sp.Eq(_r, von_mises_response() * field_per_r * _r), S.J)
    return sp.simplify(sol[0])


@functools.lru_cache(maxsize=None)
def first_correction_general() -> sp.Expr:
    """J_c = 4 Dr/(v0 <1/|w|>): h = J V <1/|w|>/2 with V = v0 r."""
    per_inverse_speed = sp.simplify(direction_response() * _rho)  # 1/(2 rho) = (1/2) (1/rho)
    return _threshold(S.J * S.v0 * per_inverse_speed * inv_w)


@functools.lru_cache(maxsize=None)
def first_correction() -> sp.Expr:
    """J_c for Gaussian caged velocities: 4 Dr sigma/(sqrt(pi) v0)."""
    return sp.simplify(first_correction_general().subs(inv_w, gaussian_inverse_speed()))


@functools.lru_cache(maxsize=None)
def kuramoto_threshold() -> sp.Expr:
    """Linear alignment, rigid limit: h = (J/v0) V = J r, so K_c = J_c = 2 Dr."""
    return _threshold(S.J * S.v0 / S.v0)


def limit_checks() -> dict[str, sp.Expr]:
    """Residuals (0): the rigid limit sigma -> 0 has J_c -> 0; the Kuramoto threshold is 2 Dr;
    the first-order expansion of the stiff-cage order I1/I0(J/Dr) is J/(2 Dr) (the rigid
    limit's linear response, theory.selfconsistent); the general and Gaussian forms agree."""
    from spvmpi.theory import selfconsistent
    stiff = selfconsistent.stiff_order_in_J()
    slope = sp.limit(stiff / S.J, S.J, 0)
    return {"J_c(sigma -> 0)": sp.limit(first_correction(), sigma, 0),
            "Kuramoto K_c - 2 Dr": sp.simplify(kuramoto_threshold() - 2 * S.Dr),
            "stiff-order slope - von Mises response": sp.simplify(slope - von_mises_response()),
            "general at Gaussian <1/|w|> - Gaussian form": sp.simplify(
                first_correction_general().subs(inv_w, sp.sqrt(sp.pi) / sigma) - first_correction()),
            **von_mises_checks()}


def jc_first_correction(sigma_w: float, v0: float = 1.0, Dr: float = 0.5) -> float:
    """Numeric J_c = 4 Dr sigma_w/(sqrt(pi) v0) (first_correction)."""
    import math
    return 4.0 * Dr * sigma_w / (math.sqrt(math.pi) * v0)


def jc_from_inverse_speed(m_inv: float, v0: float = 1.0, Dr: float = 0.5) -> float:
    """Numeric J_c = 4 Dr/(v0 <1/|w|>) from a measured <1/|w|> (first_correction_general)."""
    return 4.0 * Dr / (v0 * m_inv)


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Printed, Result
    model = ("polarity alignment on v_i = v_cm + w_i (paper eq. 3), mean field N -> oo; w_i the "
             "caged velocity, isotropic, fast, independent of theta_i")
    checks = ("onset.limit_checks (sigma -> 0, Kuramoto, stiff-cage slope, FP residual)",
              "tests/unit/test_theory_onset.py (symbolic limits, Monte Carlo of the averages)",
              "tests/unit/test_harmonic_network.py (network at J = 0 vs mode sums; Kuramoto "
              "limit N<r^2> = 1/(1 - K/K_c))",
              "docs/theory_data/onset_predictions.json: against the harmonic network's J_c(oo) "
              "and chi_phi peaks over N = 100 ... 900 (docs/theory_data/network_onset.json), "
              "beside the mode-sum mean field (docs/theory_data/caged_modes.json) and the SPV's "
              "J_c(oo) of docs/reproduction/paper/onsets.json when it exists")
    common = dict(defaults=P.DEFAULTS, checks=checks)
    return (
        Result(name="onset.first_correction", title="flocking threshold of a solid to first order "
               "in the caged velocity noise sigma_w (rigid limit: J_c = 0)",
               expr=first_correction(), model=model,
               assumptions=("N -> oo", "sigma_w << v0", "w Gaussian, independent of theta_i",
                            "w faster than 1/Dr and 1/J"),
               printed=(Printed("MT-flock and SI: J_flock(p0 << p0*) = Dr", S.Dr),), **common,
               note="sigma_w^2 = (1/N) sum_n v0^2 Dr/(2 (Dr + mu lambda_n)) from the relaxed "
                    "tissue's Hessian (no fit); J_c/Dr grows like sqrt(Dr) for stiff modes."),
        Result(name="onset.first_correction_general", title="the same threshold in terms of the "
               "mean inverse caged speed <1/|w|> = m_inv", expr=first_correction_general(),
               model=model, assumptions=("N -> oo", "w isotropic, independent of theta_i, fast"),
               **common),
        Result(name="onset.kuramoto", title="rigid tissue with the linear alignment torque "
               "-(J/v0)|v| sin(theta - phi): the Kuramoto threshold", expr=kuramoto_threshold(),
               model="Kuramoto model, K = J (rigid limit of the linear-alignment harmonic network)",
               assumptions=("N -> oo", "rigid limit or w independent of theta_i"),
               printed=(Printed("Kuramoto (standard result): K_c = 2 D", 2 * S.Dr),), **common),
    )
