"""Theory against SPV simulation measurements: fits and deviations on plain arrays.

All functions take numpy arrays (or floats) of measured values with their standard errors and
return plain dicts/dataclasses, so they work before the simulation engine exists and can be fed
by the analysis module. Units: length sqrt(A0), time 1/(mu K_A A0). Defaults are the paper's
parameters (v0 = 1, Dr = 0.5, mu = 1) and conventions (d = 1, kappa = 1, with which the derived
lines reproduce the printed ones; see theory.temperature).

p0* (:data:`P0_STAR`) is chosen once here: 3.81, the J = 0, v0 = 0 rigidity point the paper takes
from Bi et al. 2015 (Model and Methods: "When v0 = 0, the rigidity transition occurs for
p0 = p0* = 3.81"). The paper's other number, q = 3.813, is the mean shape index measured on the
D_self = 10⁻³ line (same paragraph), a different quantity: analysis.phases.Q_STAR.

Fits (:class:`Fit`) report χ²/dof and the p-value; when χ²/dof > 1 the quoted error
``k_err_scaled`` is the statistical error times √(χ²/dof) (the PDG scale-factor convention) and
``scaled`` says so.

* fit_k_from_pc / fit_k_from_Jc: the cage stiffness k from measured flocking-solid melting points,
  p_c(J) = p0* - v0^2 Dr/(d kappa mu^2 k J)  or  J_c(p0) = v0^2 Dr/(d kappa mu^2 k (p0* - p0));
* Jc_collapse: the constancy of J_c (p0* - p0);
* mu_k_from_msd_plateau / mu_k_from_mean_square_speed: mu k of the J = 0 solid, inverting the
  tethered-cell results (which MSD: see the `kind` argument);
* J_flock_solid_deviation / J_flock_liquid_deviation: J_flock against Dr and 1/tau*_cage + Dr.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np
import sympy as sp
from scipy import optimize, stats

from spvmpi.theory import symbols as S
from spvmpi.theory import tethered, transitions

P0_STAR = 3.81
PAPER = dict(v0=1.0, Dr=0.5, mu=1.0, p0_star=P0_STAR, kappa=1.0, d=1.0)


@dataclasses.dataclass(frozen=True)
class Fit:
    """Weighted least-squares fit. k, k_err: the cage stiffness and its standard error (from the
    stated measurement errors, absolute_sigma); chi2, dof, chi2_dof, p_value: goodness of fit;
    extra: other fitted parameters {name: (value, err)}."""

    k: float
    k_err: float
    chi2: float
    dof: int
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def chi2_dof(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    @property
    def p_value(self) -> float:
        return float(stats.chi2.sf(self.chi2, self.dof)) if self.dof > 0 else float("nan")

    @property
    def scale(self) -> float:
        """√(χ²/dof) when it exceeds 1, else 1: the factor applied to every quoted error."""
        c = self.chi2_dof
        return float(np.sqrt(c)) if np.isfinite(c) and c > 1 else 1.0

    @property
    def scaled(self) -> bool:
        return self.scale > 1.0

    @property
    def k_err_scaled(self) -> float:
        return self.k_err * self.scale


def _lam(expr, args):
    return sp.lambdify(args, expr, modules="numpy")


@functools.lru_cache(maxsize=None)
def _pc_flock_fn():
    return _lam(transitions.pc_flocking(), (S.J, S.k, S.v0, S.Dr, S.mu, S.p0s, S.kappa, S.d))


@functools.lru_cache(maxsize=None)
def _Jc_fn():
    return _lam(transitions.Jc(), (S.p0, S.k, S.v0, S.Dr, S.mu, S.p0s, S.kappa, S.d))


def _fit(model, x, y, yerr, p_init, names):
    x, y, yerr = (np.asarray(a, dtype=float) for a in (x, y, yerr))
    if np.any(yerr <= 0):
        raise ValueError("all errors must be positive")
    popt, pcov = optimize.curve_fit(model, x, y, p0=p_init, sigma=yerr, absolute_sigma=True,
                                    maxfev=20000)
    chi2 = float(np.sum(((y - model(x, *popt)) / yerr) ** 2))
    errs = np.sqrt(np.diag(pcov))
    extra = {n: (float(v), float(e)) for n, v, e in zip(names[1:], popt[1:], errs[1:])}
    return Fit(float(popt[0]), float(errs[0]), chi2, int(x.size - len(popt)), extra)


def fit_k_from_pc(J, pc, pc_err, fit_p0_star: bool = False, k_init: float = 1.0, **params) -> Fit:
    """Fit k to measured melting points p_c(J) of the flocking solid (use points with J >> Dr).
    params: v0, Dr, mu, p0_star, kappa, d (defaults PAPER). fit_p0_star=True also fits p0*."""
    p = {**PAPER, **params}
    f = _pc_flock_fn()
    if fit_p0_star:
        def model(Jv, k, p0s):
            return f(Jv, k, p["v0"], p["Dr"], p["mu"], p0s, p["kappa"], p["d"])
        return _fit(model, J, pc, pc_err, [k_init, p["p0_star"]], ("k", "p0_star"))

    def model(Jv, k):
        return f(Jv, k, p["v0"], p["Dr"], p["mu"], p["p0_star"], p["kappa"], p["d"])
    return _fit(model, J, pc, pc_err, [k_init], ("k",))


def fit_k_from_Jc(p0, Jc, Jc_err, k_init: float = 1.0, fit_p0_star: bool = False, **params) -> Fit:
    """Fit k to measured flocking-solid -> flocking-liquid points J_c(p0) (eq. Jc), p0 < p0*.
    fit_p0_star=True also fits p0* (extra["p0_star"]): the collapse J_c (p0* − p0) = const
    with p0* free."""
    p = {**PAPER, **params}
    f = _Jc_fn()
    if fit_p0_star:
        def model_free(p0v, k, p0s):
            return f(p0v, k, p["v0"], p["Dr"], p["mu"], p0s, p["kappa"], p["d"])
        return _fit(model_free, p0, Jc, Jc_err, [k_init, p["p0_star"]], ("k", "p0_star"))

    def model(p0v, k):
        return f(p0v, k, p["v0"], p["Dr"], p["mu"], p["p0_star"], p["kappa"], p["d"])
    return _fit(model, p0, Jc, Jc_err, [k_init], ("k",))


def Jc_collapse(p0, Jc, Jc_err, p0_err=None, **params) -> dict:
    """Test J_c (p0* - p0) = v0^2 Dr/(d kappa mu^2 k) = const.

    Returns values c_i and errors (J and optionally p0 errors propagated), their weighted mean and
    its error, chi2 of constancy with dof = n - 1 and its p-value, and the k implied by the mean."""
    p = {**PAPER, **params}
    p0, Jc, Jc_err = (np.asarray(a, dtype=float) for a in (p0, Jc, Jc_err))
    gap = p["p0_star"] - p0
    c = Jc * gap
    var = (Jc_err * gap) ** 2
    if p0_err is not None:
        var = var + (Jc * np.asarray(p0_err, dtype=float)) ** 2
    err = np.sqrt(var)
    w = 1.0 / var
    mean = float(np.sum(w * c) / np.sum(w))
    mean_err = float(np.sqrt(1.0 / np.sum(w)))
    chi2 = float(np.sum(((c - mean) / err) ** 2))
    dof = int(c.size - 1)
    scale = p["v0"] ** 2 * p["Dr"] / (p["d"] * p["kappa"] * p["mu"] ** 2)
    return {"values": c, "errors": err, "mean": mean, "mean_err": mean_err, "chi2": chi2,
            "dof": dof, "p_value": float(stats.chi2.sf(chi2, dof)) if dof > 0 else float("nan"),
            "k": scale / mean, "k_err": scale * mean_err / mean ** 2}


_P = sp.Symbol("P", positive=True)  # measured plateau / mean-square speed


@functools.lru_cache(maxsize=None)
def _inverse(kind: str):
    """Positive root k(P) of expr(k) = P and dk/dP, lambdified in (P, v0, Dr, mu)."""
    expr = {"stationary": tethered.msd_stationary_plateau(), "variance": tethered.variance(),
            "speed": tethered.mean_square_speed()}[kind]
    roots = [r for r in sp.solve(sp.Eq(expr, _P), S.k) if r.is_positive is not False]
    test = {_P: sp.Rational(1, 3), S.v0: 1, S.Dr: sp.Rational(1, 2), S.mu: 1}
    roots = [r for r in roots if complex(r.subs(test)).real > 0] or roots
    root = sp.simplify(roots[0])
    args = (_P, S.v0, S.Dr, S.mu)
    return _lam(root, args), _lam(sp.diff(root, _P), args), root


def mu_k_from_msd_plateau(plateau, plateau_err, kind: str = "stationary", v0=1.0, Dr=0.5,
                          mu=1.0) -> tuple[float, float]:
    """mu k of the J = 0 solid from the MSD plateau, inverting the tethered-cell theory.

    kind="stationary": MSD between two stationary times (the usual time-averaged MSD of a
    simulation), plateau = 2 v0^2/(mu k (mu k + Dr)).
    kind="variance": MSD measured from the cage centre (= stationary <|dr|^2>), plateau =
    v0^2/(mu k (mu k + Dr)), which is what the SI calls lim MSD.
    Returns (mu k, standard error by linear propagation)."""
    f, df, _ = _inverse(kind)
    k = f(plateau, v0, Dr, mu)
    return float(mu * k), float(abs(mu * df(plateau, v0, Dr, mu)) * plateau_err)


def mu_k_from_mean_square_speed(v2, v2_err, v0=1.0, Dr=0.5, mu=1.0, dt: float | None = None
                                ) -> tuple[float, float]:
    """mu k of the J = 0 solid from the stationary mean-square cell speed <|v|^2> (velocity
    variance, the mean velocity being 0): <|v|^2> = v0^2 Dr/(mu k + Dr). With dt given, the exact
    Euler-scheme value (theory.euler) is inverted instead, removing the O(dt) bias."""
    if dt is None:
        f, df, _ = _inverse("speed")
        k = f(v2, v0, Dr, mu)
        return float(mu * k), float(abs(mu * df(v2, v0, Dr, mu)) * v2_err)
    from spvmpi.theory import euler
    g = _lam(euler.tethered_mean_square_speed(), (S.k, S.v0, S.Dr, S.mu, S.h))

    def solve(target):
        return optimize.brentq(lambda kk: g(kk, v0, Dr, mu, dt) - target, 1e-8, 0.9 / (mu * dt))
    k = solve(v2)
    eps = max(1e-6, 1e-3 * v2_err)
    dk = (solve(v2 + eps) - solve(v2 - eps)) / (2 * eps)
    return float(mu * k), float(abs(mu * dk) * v2_err)


def deviation(measured, measured_err, predicted, predicted_err=0.0) -> float:
    """(measured - predicted) in units of the combined standard error."""
    return float((measured - predicted) / np.hypot(measured_err, predicted_err))


def J_flock_solid_deviation(J_flock, J_flock_err, Dr=0.5) -> dict:
    """J_flock measured deep in the solid against the prediction Dr."""
    pred = float(transitions.J_flock_solid().subs(S.Dr, Dr))
    return {"predicted": pred, "measured": float(J_flock), "err": float(J_flock_err),
            "z": deviation(J_flock, J_flock_err, pred)}


@functools.lru_cache(maxsize=None)
def _J_flock_fn():
    expr = transitions.J_flock()
    args = (S.tau_cage, S.v0, S.Dr, S.a_size)
    return _lam(expr, args), _lam(sp.diff(expr, S.tau_cage), args)


#: Relative uncertainty of the free-flight time τ_free = a/v0: the cage size a is √A0 = 1 up to
#: the choice of cell diameter (a square of area A0 has side 1, a regular hexagon of area A0 has
#: inscribed diameter 1.07 and vertex diameter 1.24), taken as ±10 %.
TAU_FREE_REL_ERR = 0.1


def J_flock_liquid_deviation(J_flock, J_flock_err, tau_cage, tau_cage_err, v0=1.0, Dr=0.5,
                             a=1.0, a_rel_err: float = TAU_FREE_REL_ERR) -> dict:
    """J_flock(p0) against 1/tau*_cage + Dr, tau*_cage = tau_cage - tau_free, tau_free = a/v0,
    with the errors of tau_cage and of tau_free (relative ``a_rel_err``) propagated.

    The prediction diverges as tau_cage -> tau_free; where tau*_cage is not at least twice its
    own error (``near_divergence``) the prediction is undetermined and z is NaN, as it is where
    tau*_cage <= 0 (``valid`` False). Arrays broadcast; z has the same shape."""
    f, df = _J_flock_fn()
    tau_cage = np.asarray(tau_cage, dtype=float)
    tau_free = a / v0
    star = tau_cage - tau_free
    star_err = np.hypot(np.asarray(tau_cage_err, dtype=float), a_rel_err * tau_free)
    with np.errstate(divide="ignore", invalid="ignore"):
        pred = f(tau_cage, v0, Dr, a)
        pred_err = np.abs(df(tau_cage, v0, Dr, a)) * star_err  # d/dτ_free = −d/dτ_cage
        J_flock, J_flock_err = np.asarray(J_flock, float), np.asarray(J_flock_err, float)
        z = (J_flock - pred) / np.hypot(J_flock_err, pred_err)
    valid = star > 0
    near = star < 2 * star_err
    return {"predicted": pred, "predicted_err": pred_err, "tau_star": star, "tau_star_err": star_err,
            "z": np.where(valid & ~near, z, np.nan), "valid": valid, "near_divergence": near}


def ratio_R(p0_star, p0_star_err, pc0, pc0_err, collapse, collapse_err) -> tuple[float, float]:
    """R = [p0* − p_c(J=0)] / [J_c (p0* − p0)] with linear error propagation (inputs independent).
    The theory gives R = μk/(D_r(μk + D_r)) (:func:`ratio_R_theory`), free of d and κ."""
    num = p0_star - pc0
    R = num / collapse
    err = abs(R) * np.hypot(np.hypot(p0_star_err, pc0_err) / num, collapse_err / collapse)
    return float(R), float(err)


@functools.lru_cache(maxsize=None)
def _R_fn():
    """R(k) = [p0* − p_c(J=0)] / [J_c (p0* − p0)] from the derived lines, and dR/dk."""
    expr = sp.simplify((S.p0s - transitions.pc_isotropic()) / (transitions.Jc() * (S.p0s - S.p0)))
    args = (S.k, S.v0, S.Dr, S.mu, S.kappa, S.d)
    return _lam(expr, args), _lam(sp.diff(expr, S.k), args), expr


def ratio_R_theory(mu_k, mu_k_err, **params) -> tuple[float, float]:
    """The theory's R at the measured μk (= μk/(D_r(μk + D_r)) with the paper's lines), and its
    error from that of μk."""
    p = {**PAPER, **params}
    f, df, _ = _R_fn()
    k, k_err = mu_k / p["mu"], mu_k_err / p["mu"]
    args = (p["v0"], p["Dr"], p["mu"], p["kappa"], p["d"])
    return float(f(k, *args)), float(abs(df(k, *args)) * k_err)
