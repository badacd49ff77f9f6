"""The caged velocity of a relaxed solid from its normal modes: variance AND time correlation, and
the mean-field flocking onset built on them (no single fitted cage).

Linear model (theory.normal_modes; paper eq. 2 linearised at a relaxed configuration, J = 0):
du/dt = v0 N - mu H u, mode amplitude a_n obeys da_n/dt = v0 N_n - g_n a_n with g_n = mu lambda_n
and <N_n(t) N_n(0)> = (1/2) exp(-Dr t) (one Cartesian component of a free rotor). The mode's
velocity w_n = v0 N_n - g_n a_n has the spectrum v0^2 Dr w^2/((Dr^2 + w^2)(g^2 + w^2)), hence
(`mode_correlation`, derived by partial fractions in sympy)
    c_n(t) = <w_n(t) w_n(0)> = v0^2 Dr (g_n e^{-g_n t} - Dr e^{-Dr t}) / (2 (g_n^2 - Dr^2)),
with c_n(0) = v0^2 Dr/(2 (Dr + g_n)) (theory.tethered mean-square speed / 2) and
int_0^oo c_n dt = 0: a caged velocity is the derivative of a bounded displacement, so its
integrated correlation time vanishes and cannot be "the" correlation time. The cell-averaged
caged velocity correlation is C_w(t) = <w_i(t).w_i(0)> = (1/N) sum_n c_n(t) over the 2N - 2
non-translation modes (`caged_correlation`; sigma_w^2 = C_w(0), harmonic_network.caged_speed_sum).
Two positive correlation times of it (`correlation_times`), with rho = C_w/C_w(0):
  tau_w2  = int_0^oo rho^2 dt   (what sets the variance of time averages of w),
  tau_dir = int_0^oo <cos(alpha(t) - alpha(0))> dt, alpha = arg w: the correlation time of the
            direction of w, the one that enters the alignment torque -J sin(theta - arg v);
            for an isotropic Gaussian w, <cos dalpha> = (pi/4) rho 2F1(1/2, 1/2; 2; rho^2)
            (`direction_correlation`; the standard result for the angle between two
            correlated 2D Gaussian vectors).

Mean field from the modes (`mean_field_onset`): one tagged cell with v = V e_x + w, V = v0 r the
centre-of-mass velocity, r = <cos theta>, and the polarity rule of paper eq. 3 kept exactly:
dtheta = -J sin(theta - arg v) dt + sqrt(2 Dr) dW. Its caged velocity w = w_self + w_bath has the
statistics of the mode sums to second order, with no cage fitted:
  w_self = sum_k c_k F_k[n],  the response of the cell to its own polarity through every mode
           (cell-averaged weight c_k of the modes in spectral bin k, sum c_k = 1),
  w_bath = sum_k F_k[x_k],    the other cells' polarities, a Gaussian process of covariance
           <x_k x_l> = c_k delta_kl - c_k c_l (the bin projectors minus the self part),
with F_k[x] = v0 x - g_k b, db/dt = v0 x - g_k b the mode filter of bin k; x_k = sqrt(c_k) xi_k -
c_k sum_m sqrt(c_m) xi_m from independent Gaussian OU processes xi_m with the rotor correlation
(1/2) exp(-Dr t). At J = 0 the total has exactly the correlation C_w(t) of the binned spectrum
(self + bath = sum_k c_k c_k(t)); it keeps the correlation of w with the cell's own polarity
(the first correction of theory.onset drops it) and the finite correlation time. Onset: the
linear response chi(J) = d<cos theta>/dV (antithetic +-V with common noise); self-consistency
r = chi V = chi v0 r gives J_c at v0 chi(J_c) = 1 (`onset_from_response`). Approximations: the
bath at free-rotor (J = 0) statistics and Gaussian, the local density of states replaced by its
cell average, N -> oo (V enters only through the mean field). Integrator: Euler at dt, as the
harmonic network (theory.harmonic_network), so both see the same discretisation.
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import functools
import math

import numpy as np
import sympy as sp

from spvmpi.engine.jit import kernel
from spvmpi.theory import symbols as S

_g = sp.Symbol("g", positive=True)  # mode rate mu lambda_n
_w = sp.Symbol("omega", real=True)


@functools.lru_cache(maxsize=None)
def mode_correlation_expr() -> sp.Expr:
    """c_n(t) of one Cartesian mode velocity from its spectrum by partial fractions:
    v0^2 Dr w^2/((Dr^2 + w^2)(g^2 + w^2)) = v0^2 Dr [g^2/(g^2 + w^2) - Dr^2/(Dr^2 + w^2)]/(g^2 - Dr^2)
    and (1/2 pi) int 2a/(a^2 + w^2) e^{i w t} dw = e^{-a |t|}."""
    spec = S.v0**2 * S.Dr * _w**2 / ((S.Dr**2 + _w**2) * (_g**2 + _w**2))
    parts = sp.apart(sp.together(spec), _w)
    out = sp.S.Zero
    for term in sp.Add.make_args(parts):  # each term A/(a^2 + w^2) -> A e^{-a t}/(2 a)
        num, den = sp.fraction(sp.factor(term))
        a2 = sp.Poly(den, _w).all_coeffs()
        lead, const = a2[0], a2[-1]
        a = sp.sqrt(const / lead)
        out += (num / lead) * sp.exp(-a * S.t) / (2 * a)
    return sp.simplify(out)


def mode_correlation_checks() -> dict[str, sp.Expr]:
    """Residuals (0): c(0) is half the tethered mean-square speed at mu k = g; the integral of
    c over t > 0 vanishes; c is the closed form of the module docstring."""
    from spvmpi.theory import tethered
    c = mode_correlation_expr()
    closed = S.v0**2 * S.Dr * (_g * sp.exp(-_g * S.t) - S.Dr * sp.exp(-S.Dr * S.t)) / (
        2 * (_g**2 - S.Dr**2))
    w2 = tethered.mean_square_speed().subs(S.k, _g / S.mu) / 2
    return {"c(0) - <w^2>/2 (tethered)": sp.simplify(c.subs(S.t, 0) - w2),
            "int_0^oo c dt": sp.simplify(sp.integrate(c, (S.t, 0, sp.oo))),
            "c - closed form": sp.simplify(c - closed)}


def mode_correlation(t, rates, v0: float, Dr: float) -> np.ndarray:
    """c_n(t) for every rate (array (len(t), len(rates))); rates within 1e-6 of Dr are moved by
    1e-6 Dr (the removable singularity)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
    g = np.asarray(rates, dtype=float)[None, :]
    g = np.where(np.abs(g - Dr) < 1e-6 * Dr, Dr * (1 + 1e-6), g)
    return v0**2 * Dr * (g * np.exp(-g * t) - Dr * np.exp(-Dr * t)) / (2 * (g**2 - Dr**2))


def caged_correlation(t, eigenvalues, n_cells: int, v0: float, Dr: float, mu: float) -> np.ndarray:
    """C_w(t) = <w_i(t) . w_i(0)> = (1/N) sum_n c_n(t) over the non-translation modes."""
    lam = np.asarray(eigenvalues, dtype=float)
    return mode_correlation(t, mu * lam, v0, Dr).sum(axis=1) / n_cells


def direction_correlation(rho) -> np.ndarray:
    """<cos(alpha(t) - alpha(0))> of an isotropic 2D Gaussian vector with correlation
    coefficient rho between the two times: (pi/4) rho 2F1(1/2, 1/2; 2; rho^2)."""
    from scipy.special import hyp2f1
    rho = np.clip(np.asarray(rho, dtype=float), -1.0, 1.0)
    return 0.25 * math.pi * rho * hyp2f1(0.5, 0.5, 2.0, rho**2)


def correlation_times(eigenvalues, n_cells: int, v0: float, Dr: float, mu: float,
                      points: int = 4000) -> dict:
    """tau_w2 = int rho^2 dt and tau_dir = int <cos dalpha> dt of the mode-sum C_w (module
    docstring), by the trapezoid rule on a grid dense at short times, up to 40 times the
    slowest of 1/Dr and 1/(mu lambda_min); also sigma_w2 = C_w(0) and the zero crossing t0
    of C_w."""
    lam = np.asarray(eigenvalues, dtype=float)
    t_max = 40.0 / min(Dr, mu * lam.min())
    t = np.concatenate([[0.0], np.geomspace(1e-4 / max(Dr, mu * lam.max()), t_max, points)])
    C = caged_correlation(t, lam, n_cells, v0, Dr, mu)
    rho = C / C[0]
    sign = np.flatnonzero(np.diff(np.sign(rho)) != 0)
    t0 = float(t[sign[0]] - rho[sign[0]] * (t[sign[0] + 1] - t[sign[0]]) /
               (rho[sign[0] + 1] - rho[sign[0]])) if sign.size else math.nan
    return {"sigma_w2": float(C[0]), "tau_w2": float(np.trapezoid(rho**2, t)),
            "tau_dir": float(np.trapezoid(direction_correlation(rho), t)), "t_zero": t0}


def spectral_bins(eigenvalues, mu: float, n_bins: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """(g_k, c_k): the sorted non-translation rates mu lambda_n in n_bins bins of equal mode
    count; g_k the geometric mean of a bin's rates, c_k its fraction of the modes (sum 1)."""
    g = np.sort(mu * np.asarray(eigenvalues, dtype=float))
    parts = np.array_split(g, n_bins)
    rates = np.array([math.exp(np.mean(np.log(p))) for p in parts])
    weights = np.array([p.size for p in parts], dtype=float) / g.size
    return rates, weights


@kernel
def _tagged_cells(g, c, v0, Dr, J, V, dt, n_equil, n_prod, n_cells, seed, out):
    """n_cells independent tagged cells (module docstring), each as a pair at +V and -V sharing
    every random number; out[i] = time mean over the production of (cos theta_+ - cos theta_-)/2
    of cell i."""
    np.random.seed(seed)  # noqa: NPY002 (numba's per-thread generator, seeded per call)
    K = g.size
    sq = np.sqrt(c)
    xi = np.empty((K, 2))
    a = np.zeros((K, 2))
    bp = np.zeros((K, 2))
    bm = np.zeros((K, 2))
    x = np.empty((K, 2))
    s_ou = math.sqrt(Dr * dt)
    s_th = math.sqrt(2.0 * Dr * dt)
    for i in range(n_cells):
        for k in range(K):
            for d in range(2):
                xi[k, d] = math.sqrt(0.5) * np.random.standard_normal()  # noqa: NPY002
                a[k, d] = 0.0
                bp[k, d] = 0.0
                bm[k, d] = 0.0
        thp = np.random.uniform(-math.pi, math.pi)  # noqa: NPY002
        thm = thp
        acc = 0.0
        for step in range(n_equil + n_prod):
            zx = 0.0
            zy = 0.0
            for k in range(K):
                zx += sq[k] * xi[k, 0]
                zy += sq[k] * xi[k, 1]
            bx = 0.0
            by = 0.0
            for k in range(K):
                x[k, 0] = sq[k] * xi[k, 0] - c[k] * zx
                x[k, 1] = sq[k] * xi[k, 1] - c[k] * zy
                bx += v0 * x[k, 0] - g[k] * a[k, 0]
                by += v0 * x[k, 1] - g[k] * a[k, 1]
            cp, sp_ = math.cos(thp), math.sin(thp)
            cm, sm = math.cos(thm), math.sin(thm)
            fpx = 0.0
            fpy = 0.0
            fmx = 0.0
            fmy = 0.0
            for k in range(K):
                fpx += c[k] * g[k] * bp[k, 0]
                fpy += c[k] * g[k] * bp[k, 1]
                fmx += c[k] * g[k] * bm[k, 0]
                fmy += c[k] * g[k] * bm[k, 1]
            vpx = V + v0 * cp - fpx + bx
            vpy = v0 * sp_ - fpy + by
            vmx = -V + v0 * cm - fmx + bx
            vmy = v0 * sm - fmy + by
            spd_p = math.sqrt(vpx * vpx + vpy * vpy)
            spd_m = math.sqrt(vmx * vmx + vmy * vmy)
            tp = (sp_ * vpx - cp * vpy) / spd_p if spd_p > 0.0 else 0.0
            tm = (sm * vmx - cm * vmy) / spd_m if spd_m > 0.0 else 0.0
            if step >= n_equil:
                acc += 0.5 * (cp - cm)
            for k in range(K):
                a[k, 0] += dt * (v0 * x[k, 0] - g[k] * a[k, 0])
                a[k, 1] += dt * (v0 * x[k, 1] - g[k] * a[k, 1])
                bp[k, 0] += dt * (v0 * cp - g[k] * bp[k, 0])
                bp[k, 1] += dt * (v0 * sp_ - g[k] * bp[k, 1])
                bm[k, 0] += dt * (v0 * cm - g[k] * bm[k, 0])
                bm[k, 1] += dt * (v0 * sm - g[k] * bm[k, 1])
                xi[k, 0] += -Dr * dt * xi[k, 0] + s_ou * np.random.standard_normal()  # noqa: NPY002
                xi[k, 1] += -Dr * dt * xi[k, 1] + s_ou * np.random.standard_normal()  # noqa: NPY002
            eta = s_th * np.random.standard_normal()  # noqa: NPY002
            thp += -J * dt * tp + eta
            thm += -J * dt * tm + eta
        out[i] = acc / n_prod


def response(rates, weights, J: float, seed: int, v0: float = 1.0, Dr: float = 0.5,
             V: float = 0.03, dt: float = 0.01, t_equil: float = 40.0, t_prod: float = 160.0,
             n_cells: int = 1000) -> tuple[float, float]:
    """chi(J) = d<cos theta>/dV of the tagged cell at the binned spectrum (rates, weights), from
    the antithetic pair +-V: (mean, standard error over the independent tagged cells)."""
    g = np.ascontiguousarray(rates, dtype=np.float64)
    c = np.ascontiguousarray(weights, dtype=np.float64)
    if abs(c.sum() - 1.0) > 1e-9:
        raise ValueError(f"weights must sum to 1 (got {c.sum():.12g})")
    out = np.empty(n_cells)
    _tagged_cells(g, c, v0, Dr, J, V, dt, int(round(t_equil / dt)), int(round(t_prod / dt)),
                  n_cells, seed, out)
    return float(out.mean() / V), float(out.std(ddof=1) / math.sqrt(n_cells) / V)


def onset_from_response(Js, chi, chi_err, v0: float = 1.0) -> tuple[float, float]:
    """J_c where v0 chi(J) = 1, by linear interpolation between the two grid points around the
    first upward crossing; the error from the chi errors of those two points (propagated
    through the interpolation). NaN if v0 chi never crosses 1 on the grid."""
    Js, y = np.asarray(Js, float), v0 * np.asarray(chi, float) - 1.0
    e = v0 * np.asarray(chi_err, float)
    for k in range(len(Js) - 1):
        if y[k] < 0.0 <= y[k + 1]:
            s = (y[k + 1] - y[k]) / (Js[k + 1] - Js[k])
            Jc = Js[k] - y[k] / s
            f = (Jc - Js[k]) / (Js[k + 1] - Js[k])  # interpolation weight of the upper point
            err = math.hypot((1 - f) * e[k], f * e[k + 1]) / s
            return float(Jc), float(err)
    return math.nan, math.nan


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Result
    return (
        Result(name="caged_modes.mode_correlation",
               title="time correlation of one normal mode's velocity at J = 0 (the caged velocity "
                     "correlation is C_w(t) = (1/N) sum over the non-translation modes)",
               expr=mode_correlation_expr().subs(_g, S.mu * S.k), variable=S.t,
               model="linearised SPV dynamics at a relaxed solid, J = 0 (paper eqs. 1-2); "
                     "one Cartesian mode of rate mu k = mu lambda_n",
               assumptions=("stationary state", "free rotor polarities (J = 0)"),
               defaults=P.DEFAULTS,
               checks=("caged_modes.mode_correlation_checks (c(0) = tethered <w^2>/2, zero "
                       "integral, closed form)",
                       "tests/physics/test_caged_modes.py (C_w(t) against the harmonic network "
                       "at J = 0; a missing mode or a wrong Dr rejected)",
                       "docs/theory_data/caged_modes.json (tau_w2, tau_dir per point and N; "
                       "mean-field J_c)"),
               note="Its integral vanishes (a caged velocity is the derivative of a bounded "
                    "displacement); tau_w2 = int rho^2 dt and the direction time tau_dir are "
                    "the positive correlation times reported."),
    )
