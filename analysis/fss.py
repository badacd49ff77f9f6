"""Finite-size scaling of an onset: Binder crossings, the infinite-size onset x_c(∞), the
susceptibility-peak exponent and a data collapse. Array in, array (or plain dict) out.

The control parameter x is anything the curves are taken along (J, p0, D_r, or the coupling K of
a test model); sizes are cell numbers N. Exponents are **per N**, not per length: the scaling
variable is (x − x_c) N^{1/ν̄}, the order parameter scales as m ~ N^{−β/ν̄} and the susceptibility
peak as χ_max ~ N^{γ/ν̄} (for a d-dimensional system ν̄ = dν, so β/ν̄ = β/(dν); for mean-field
models above the upper critical dimension ν̄ = 2, β/ν̄ = 1/4, γ/ν̄ = 1/2, K. Binder, Z. Phys. B 43,
119 (1981); Hong, Chaté, Park & Tang, PRL 99, 184101 (2007) for the Kuramoto model).

A finite-N susceptibility peak is not the onset of the infinite system: the χ_φ and χ_P peaks
drift with N in directions that depend on the order parameter, so they are reported only as a
bracket (:func:`peak_bracket`). The onset itself comes from the crossings of the Binder cumulant
U(x; N), whose value at x_c is size-independent up to corrections to scaling:

* :func:`binder_crossing` — x_×(N1, N2) of two curves, from a local weighted polynomial fit of
  ΔU = U(N2) − U(N1) around its most significant sign change (a change of ΔU by at least
  MIN_CHANGE_Z standard errors across it: noise alone also changes sign); a straight line
  through the 2 + 2 points around it, and a parabola through 3 + 3 as the alternative model.
  Its error is the parametric bootstrap over the point errors of BOTH curves (``err_stat``,
  half the 16–84 % width) ⊕ half the difference of the two local models (``err_model``).
* :func:`onset` — all pairs, and x_c(∞) from the extrapolation x_×(N1, N2) = x_c + a N̄^{−θ}
  (N̄ = √(N1 N2), θ = 1/ν̄ + ω; by default θ = 1/ν̄, the slowest drift ω = 0). ``err_stat``
  comes from resampling every curve together (pairs that share a size are correlated);
  ``err_sys`` is the larger shift of x_c when θ is doubled or when the pairs with the smallest
  size are left out. With fewer than three pairs there is no extrapolation (the largest pair's
  crossing, with the spread of the others as err_sys).
* :func:`susceptibility_peak`, :func:`peak_exponent` — χ_max(N) from a weighted parabola through
  the top points, and γ/ν̄ from a weighted straight line in log χ_max against log N.
* :func:`data_collapse` — (x_c, 1/ν̄, β/ν̄) that collapse m N^{β/ν̄} against (x − x_c) N^{1/ν̄},
  by minimising the quality S of J. Houdayer & A. K. Hartmann, PRB 70, 014418 (2004) (every point
  against the interpolated curves of the other sizes, in units of their combined error; S ≈ 1 for
  a collapse within the errors); errors from refitting resampled data. Parameters can be held
  fixed: :func:`analyse_points` takes x_c and 1/ν̄ from the collapse of the Binder cumulant
  (dimensionless, β/ν̄ ≡ 0) and only β/ν̄ from the collapse of m. Fitting all three on m lets
  a correction to scaling of the amplitude trade x_c against 1/ν̄ against β/ν̄: on the noisy
  Kuramoto known answer (N = 64 … 1024, docs/fss) the three-parameter collapse of R gave
  1/ν̄ = 0.579 ± 0.016 with K_c = 1.013, 3σ from the exact 1/2 and 2D = 1, and S = 3.8 at the
  exact (1, 1/2, 1/4) against 1.09 at its optimum; the mean-field corrections to scaling are
  O(N^{-1/2}): with the stationary weight exp(N K R²/(2D)) of this gradient dynamics and the
  entropy s(R) = R² + R⁴/4 + O(R⁶) of N free rotors, R = N^{-1/4} u gives the exponent
  (K/K_c − 1) N^{1/2} u² − u⁴/4 + O(N^{-1/2} u⁶)).

Every random draw comes from a ``numpy.random.default_rng(seed)``: the same input and seed give
bit-identical output.
"""
from __future__ import annotations

import itertools
import math
from typing import NamedTuple, Sequence

import numpy as np
from scipy import interpolate, optimize

__all__ = ["Crossing", "binder_crossing", "onset", "susceptibility_peak", "peak_exponent",
           "data_collapse", "peak_bracket", "analyse_points"]

#: the 68 % central interval of a bootstrap distribution, as percentiles
_Q = (15.865525393145708, 84.13447460685429)


class Crossing(NamedTuple):
    """Binder crossing x_×(n1, n2) with its error (err² = err_stat² + err_model²)."""

    n1: int
    n2: int
    x: float
    err: float
    err_stat: float
    err_model: float
    n_failed: int  # bootstrap draws without a crossing


def _half_width(draws) -> float:
    d = np.asarray(draws, dtype=np.float64)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return math.nan
    lo, hi = np.percentile(d, _Q)
    return float(0.5 * (hi - lo))


def _on_grid(x1, y1, x2, y2):
    """Both curves on common control values: the shared grid when the two grids share at least
    four values, else curve 2 linearly interpolated onto curve 1's points inside its range."""
    common = np.intersect1d(np.round(x1, 12), np.round(x2, 12))
    if common.size >= 4:
        i1 = np.searchsorted(np.round(x1, 12), common)
        i2 = np.searchsorted(np.round(x2, 12), common)
        return common, y1[..., i1], y2[..., i2]
    inside = (x1 >= x2.min()) & (x1 <= x2.max())
    xs = x1[inside]
    y2i = np.apply_along_axis(lambda r: np.interp(xs, x2, r), -1, np.atleast_2d(y2))
    return xs, y1[..., inside], y2i.reshape(y1[..., inside].shape)


def _root(x, d, w, deg):
    """Root of the weighted degree-``deg`` fit of d(x), inside [x.min(), x.max()], else NaN."""
    if x.size <= deg:
        return math.nan
    c = np.polyfit(x, d, deg, w=w)
    r = np.roots(c)
    r = r[np.isreal(r)].real
    r = r[(r >= x.min()) & (r <= x.max())]
    if not r.size:
        return math.nan
    return float(r[np.argmin(np.abs(r - 0.5 * (x.min() + x.max())))])


#: a sign change of ΔU counts as a crossing only if ΔU changes by this many standard errors
#: across it (between the bracketing points, or between their outer neighbours): curves equal
#: within their errors on both sides do not cross, and noise alone gives sign changes
MIN_CHANGE_Z = 2.0


def _change_z(d, s, b):
    """Significance of the change of d across the sign change between b and b + 1."""
    z = abs(d[b + 1] - d[b]) / math.hypot(s[b], s[b + 1])
    if b >= 1 and b + 2 < d.size:
        z = max(z, abs(d[b + 2] - d[b - 1]) / math.hypot(s[b - 1], s[b + 2]))
    return z


def _crossing_point(x, d, w, half: int):
    """The crossing of d(x) through 0 from the ``half`` + ``half`` points around the most
    significant sign change (:func:`_change_z`, at least :data:`MIN_CHANGE_Z`; ``w`` = 1/σ);
    NaN without one."""
    s = np.sign(d)
    brackets = np.flatnonzero(s[:-1] * s[1:] < 0)
    if not brackets.size:
        return math.nan
    sig = 1.0 / w
    zs = [_change_z(d, sig, b) for b in brackets]
    k = int(np.argmax(zs))
    if zs[k] < MIN_CHANGE_Z:
        return math.nan
    best = brackets[k]
    lo, hi = max(best + 1 - half, 0), min(best + 1 + half, x.size)
    return _root(x[lo:hi], d[lo:hi], w[lo:hi], 1 if half == 2 else 2)


def binder_crossing(x1, u1, e1, x2, u2, e2, *, n1: int = 0, n2: int = 0, n_boot: int = 400,
                    seed: int = 0) -> Crossing:
    """Crossing of two Binder curves U(x; N1), U(x; N2) with its error (module docstring).

    ``x*``: the control values (sorted), ``u*``, ``e*``: U and its standard error at each; n1, n2
    are only carried into the result. Returns a :class:`Crossing` (x NaN when the curves do not
    cross inside the common range)."""
    x1, u1, e1 = (np.asarray(a, dtype=np.float64) for a in (x1, u1, e1))
    x2, u2, e2 = (np.asarray(a, dtype=np.float64) for a in (x2, u2, e2))
    rng = np.random.default_rng(seed)
    b1 = u1 + e1 * rng.standard_normal((n_boot, u1.size))
    b2 = u2 + e2 * rng.standard_normal((n_boot, u2.size))
    xs, a, b = _on_grid(x1, np.vstack([u1, b1]), x2, np.vstack([u2, b2]))
    _, ea, eb = _on_grid(x1, e1, x2, e2)
    w = 1.0 / np.sqrt(ea**2 + eb**2)
    d = b - a
    x_lin = _crossing_point(xs, d[0], w, 2)
    x_quad = _crossing_point(xs, d[0], w, 3)
    draws = np.array([_crossing_point(xs, dd, w, 2) for dd in d[1:]])
    stat = _half_width(draws)
    model = 0.5 * abs(x_quad - x_lin) if np.isfinite(x_quad) else 0.0
    err = math.hypot(stat, model) if np.isfinite(x_lin) else math.nan
    return Crossing(int(n1), int(n2), x_lin, err, stat, model, int(np.sum(~np.isfinite(draws))))


def _extrapolate(nbar, xc, w, theta):
    """(x_c, a) of the weighted fit x_× = x_c + a N̄^{−θ}."""
    A = np.stack([np.ones_like(nbar), nbar ** (-theta)], axis=1) * w[:, None]
    sol, *_ = np.linalg.lstsq(A, xc * w, rcond=None)
    return float(sol[0]), float(sol[1])


def _pair_crossings(xs, us, es, idx):
    """The straight-line crossing of every pair (i, j) of curves in ``idx``."""
    out = []
    for i, j in idx:
        xs_, a, b = _on_grid(xs[i], us[i], xs[j], us[j])
        _, ea, eb = _on_grid(xs[i], es[i], xs[j], es[j])
        out.append(_crossing_point(xs_, b - a, 1.0 / np.sqrt(ea**2 + eb**2), 2))
    return np.array(out)


def onset(sizes: Sequence[int], xs, us, es, *, theta: float = 0.5, n_boot: int = 400,
          seed: int = 0) -> dict:
    """Binder crossings of every pair of sizes and the infinite-size onset x_c(∞).

    Parameters
    ----------
    sizes : the N of each curve (distinct).
    xs, us, es : one array per size: control values (sorted), U, its standard error.
    theta : exponent of the drift x_× − x_c ∝ N̄^{−θ}, θ = 1/ν̄ + ω; the default 1/2 is the
        mean-field 1/ν̄ with ω = 0, the slowest drift (pass the collapse's 1/ν̄ when known).

    x_c(∞) is the weighted fit x_× = x_c + a N̄^{−θ} over the pairs that cross; ``err_stat`` is
    half the 16–84 % width of the same fit on jointly resampled curves (pairs that share a size
    are correlated, so a fit error would be wrong); ``err_sys`` is the larger of the shift of x_c
    when θ is doubled (ω from 0 to 1/ν̄) and, when at least 3 pairs remain, when the pairs with
    the smallest size are left out (are the small sizes asymptotic?). With fewer than 3 pairs
    there is no extrapolation: x_c is the largest pair's crossing and err_sys the spread of the
    others about it (NaN for a single pair).

    Returns
    -------
    dict: ``pairs`` (list of :class:`Crossing` as dicts, each with ``residual_z``, its distance
    from the fitted drift law in its own error), ``x_c``, ``err_stat``, ``err_sys``, ``err`` (the
    two in quadrature), ``theta``, ``drift_a``, ``chi2_dof`` of the drift fit (pairs treated as
    independent: < 1 is expected from their correlations), ``method``.
    """
    order = np.argsort(sizes)
    sizes = [int(sizes[i]) for i in order]
    xs = [np.asarray(xs[i], np.float64) for i in order]
    us = [np.asarray(us[i], np.float64) for i in order]
    es = [np.asarray(es[i], np.float64) for i in order]
    pairs = [binder_crossing(xs[i], us[i], es[i], xs[j], us[j], es[j], n1=sizes[i], n2=sizes[j],
                             n_boot=n_boot, seed=seed + 7919 * i + j)
             for i, j in itertools.combinations(range(len(sizes)), 2)]
    ok = [p for p in pairs if np.isfinite(p.x) and p.err > 0]
    out = dict(pairs=[p._asdict() | {"residual_z": math.nan} for p in pairs])
    nan = dict(err_stat=math.nan, err_sys=math.nan, err=math.nan, theta=float(theta),
               drift_a=math.nan, chi2_dof=math.nan)
    if not ok:
        return {**out, **nan, "x_c": math.nan, "method": "no crossing"}
    nbar = np.array([math.sqrt(p.n1 * p.n2) for p in ok])
    xc = np.array([p.x for p in ok])
    w = 1.0 / np.array([p.err for p in ok])
    largest = ok[int(np.argmax(nbar))]
    if len(ok) < 3:
        value = largest.x
        sys = float(np.max(np.abs(xc - value))) if len(ok) > 1 else math.nan
        return {**out, **nan, "x_c": value, "err_stat": largest.err_stat, "err_sys": sys,
                "err": math.hypot(largest.err, sys) if np.isfinite(sys) else largest.err,
                "method": f"largest pair N = {largest.n1}, {largest.n2} (fewer than 3 pairs: no "
                          "extrapolation; err_sys = spread of the other pairs)"}
    value, a = _extrapolate(nbar, xc, w, theta)
    resid = w * (xc - value - a * nbar ** (-theta))
    chi2_dof = float(np.sum(resid**2) / (len(ok) - 2)) if len(ok) > 2 else math.nan
    rz = {(p.n1, p.n2): float(r) for p, r in zip(ok, resid)}
    for d in out["pairs"]:
        d["residual_z"] = rz.get((d["n1"], d["n2"]), math.nan)
    shifts = {"2θ": abs(_extrapolate(nbar, xc, w, 2.0 * theta)[0] - value)}
    keep = np.array([p.n1 != sizes[0] for p in ok])
    if keep.sum() >= 3:
        shifts[f"without N = {sizes[0]}"] = abs(_extrapolate(nbar[keep], xc[keep], w[keep], theta)[0] - value)
    how_sys, sys = max(shifts.items(), key=lambda kv: kv[1])
    # joint resampling of every curve: the statistical error of the extrapolated x_c
    rng = np.random.default_rng(seed + 1)
    idx = [(sizes.index(p.n1), sizes.index(p.n2)) for p in ok]
    draws = []
    for _ in range(n_boot):
        bx = _pair_crossings(xs, [u + e * rng.standard_normal(u.size) for u, e in zip(us, es)],
                             es, idx)
        good = np.isfinite(bx)
        draws.append(_extrapolate(nbar[good], bx[good], w[good], theta)[0] if good.sum() >= 2
                     else math.nan)
    stat = _half_width(draws)
    return {**out, "x_c": value, "err_stat": stat, "err_sys": float(sys),
            "err": math.hypot(stat, sys), "theta": float(theta), "drift_a": a, "chi2_dof": chi2_dof,
            "method": f"fit x_× = x_c + a N̄^(−θ) over {len(ok)} of {len(pairs)} pairs, θ = {theta:.3g}; "
                      f"err_sys = the larger shift of x_c for {' and '.join(shifts)} ({how_sys})"}


def susceptibility_peak(x, chi, err, *, n_top: int = 5, n_boot: int = 400, seed: int = 0) -> dict:
    """Position and height of a susceptibility peak from the weighted parabola through the
    ``n_top`` points around the largest χ; errors from resampling the points (half the 16–84 %
    width). ``at_edge`` when the maximum is the first or last point (then the grid value is
    kept). Returns dict x, x_err, height, height_err, at_edge."""
    x, chi, err = (np.asarray(a, dtype=np.float64) for a in (x, chi, err))

    def peak(c):
        k = int(np.argmax(c))
        if k in (0, c.size - 1) or c.size < 3:
            return float(x[k]), float(c[k]), True
        h = max(1, n_top // 2)
        lo, hi = max(k - h, 0), min(k + h + 1, c.size)
        a2, a1, a0 = np.polyfit(x[lo:hi], c[lo:hi], 2, w=1.0 / err[lo:hi])
        if a2 >= 0:
            return float(x[k]), float(c[k]), False
        xp = float(np.clip(-a1 / (2 * a2), x[lo], x[hi - 1]))
        return xp, float(np.polyval([a2, a1, a0], xp)), False

    xp, hp, edge = peak(chi)
    rng = np.random.default_rng(seed)
    bs = np.array([peak(chi + err * rng.standard_normal(chi.size))[:2] for _ in range(n_boot)])
    return dict(x=xp, x_err=_half_width(bs[:, 0]), height=hp, height_err=_half_width(bs[:, 1]),
                at_edge=bool(edge))


def peak_exponent(sizes, heights, errs) -> dict:
    """γ/ν̄ from the weighted straight line log χ_max = c + (γ/ν̄) log N. The error is the fit's,
    scaled by √(χ²/dof) when that exceeds 1; returns dict gamma_nu, err, chi2_dof, dof."""
    n = np.asarray(sizes, dtype=np.float64)
    h = np.asarray(heights, dtype=np.float64)
    e = np.asarray(errs, dtype=np.float64)
    y, ey = np.log(h), e / h
    c, cov = np.polyfit(np.log(n), y, 1, w=1.0 / ey, cov="unscaled")
    dof = n.size - 2
    chi2 = float(np.sum(((y - np.polyval(c, np.log(n))) / ey) ** 2))
    red = chi2 / dof if dof > 0 else math.nan
    err = math.sqrt(cov[0, 0]) * (math.sqrt(red) if np.isfinite(red) and red > 1 else 1.0)
    return dict(gamma_nu=float(c[0]), err=float(err), chi2_dof=red, dof=int(dof))


def _collapse_quality(params, sizes, xs, ms, es):
    """Houdayer–Hartmann quality S of the collapse for (x_c, 1/ν̄, β/ν̄): every point against
    the weighted mean of the other sizes' curves at its scaled abscissa (cubic-spline
    interpolation, so that the curvature of the master curve does not bias the fit; the
    interpolated variance is the linear interpolation of the neighbours' variances), in units of
    the combined error."""
    xc, inv_nu, beta_nu = params
    X = [(x - xc) * n**inv_nu for n, x in zip(sizes, xs)]
    Y = [m * n**beta_nu for n, m in zip(sizes, ms)]
    V = [(e * n**beta_nu) ** 2 for n, e in zip(sizes, es)]
    splines = [interpolate.CubicSpline(x, y) for x, y in zip(X, Y)]
    num, count = 0.0, 0
    for i in range(len(sizes)):
        sw = np.zeros(X[i].size)
        swy = np.zeros(X[i].size)
        for j in range(len(sizes)):
            if j == i:
                continue
            inside = (X[i] >= X[j][0]) & (X[i] <= X[j][-1])
            w = np.where(inside, 1.0 / np.interp(X[i], X[j], V[j]), 0.0)
            sw += w
            swy += w * np.where(inside, splines[j](X[i]), 0.0)
        ok = sw > 0
        if ok.any():
            ybar = swy[ok] / sw[ok]
            num += float(np.sum((Y[i][ok] - ybar) ** 2 / (V[i][ok] + 1.0 / sw[ok])))
            count += int(ok.sum())
    return num / count if count >= 3 else 1e30


def data_collapse(sizes, xs, ms, es, *, start=(0.0, 0.5, 0.25), n_boot: int = 40,
                  seed: int = 0, fixed: dict | None = None, fixed_draws=None,
                  return_draws: bool = False):
    """Fit (x_c, 1/ν̄, β/ν̄) so that m N^{β/ν̄} against (x − x_c) N^{1/ν̄} falls on one curve.

    ``xs, ms, es``: one sorted array per size of control values, m and its standard error;
    ``start``: the starting guess. Minimises the Houdayer–Hartmann quality S (Nelder–Mead);
    errors: half the 16–84 % width of the refits of ``n_boot`` parametric resamplings.
    ``fixed``: parameters held at given values ({"beta_nu": 0.0} collapses a dimensionless
    quantity such as the Binder cumulant; {"x_c": .., "inv_nu": ..} fits β/ν̄ alone);
    ``fixed_draws``: optionally (n_boot, len(fixed)) values of the fixed parameters, one row per
    resampling (in ``fixed``'s order), which carries their own uncertainty into the errors of the
    free ones. Returns dict x_c, inv_nu, beta_nu (each with ``_err``, 0 for a fixed one without
    draws) and S (≈ 1 for a good collapse); with ``return_draws`` also the (n_boot, 3) array of
    the refits."""
    sizes = [float(n) for n in sizes]
    xs = [np.asarray(a, np.float64) for a in xs]
    ms = [np.asarray(a, np.float64) for a in ms]
    es = [np.asarray(a, np.float64) for a in es]
    names = ("x_c", "inv_nu", "beta_nu")
    fixed = dict(fixed or {})
    unknown = set(fixed) - set(names)
    if unknown:
        raise ValueError(f"fixed: unknown parameter(s) {sorted(unknown)}; allowed {names}")
    free = [k for k, name in enumerate(names) if name not in fixed]
    fix_idx = [names.index(name) for name in fixed]

    def full(p_free, p_fixed):
        p = np.empty(3)
        p[free] = p_free
        p[fix_idx] = p_fixed
        return p

    def fit(mm, x0, p_fixed):
        r = optimize.minimize(lambda q: _collapse_quality(full(q, p_fixed), sizes, xs, mm, es),
                              x0[free], method="Nelder-Mead",
                              options=dict(xatol=1e-5, fatol=1e-6, maxiter=4000))
        return full(r.x, p_fixed), float(r.fun)

    fixed_vals = np.array([float(fixed[n]) for n in fixed])
    best, s_min = fit(ms, np.asarray(start, np.float64), fixed_vals)
    rng = np.random.default_rng(seed)
    if fixed_draws is not None:
        fixed_draws = np.asarray(fixed_draws, np.float64).reshape(-1, len(fixed))
        n_boot = min(n_boot, fixed_draws.shape[0])
    draws = np.array([fit([m + e * rng.standard_normal(m.size) for m, e in zip(ms, es)], best,
                          fixed_vals if fixed_draws is None else fixed_draws[b])[0]
                      for b in range(n_boot)]).reshape(n_boot, 3)
    out = dict(S=s_min, n_boot=int(n_boot))
    if fixed:
        out["fixed"] = sorted(fixed)
    for k, name in enumerate(names):
        out[name] = float(best[k])
        if name in fixed and fixed_draws is None:
            out[name + "_err"] = 0.0
        else:
            out[name + "_err"] = _half_width(draws[:, k]) if n_boot else math.nan
    return (out, draws) if return_draws else out


def peak_bracket(peaks_a: dict, peaks_b: dict) -> dict:
    """The susceptibility peaks of two order parameters (e.g. χ_φ and χ_P) as a bracket per
    size, not a verdict: ``{N: (low, high)}`` of the two peak positions, and ``largest`` for the
    largest size holding both. ``peaks_*``: {N: peak position}."""
    both = sorted(set(peaks_a) & set(peaks_b))
    br = {int(n): (float(min(peaks_a[n], peaks_b[n])), float(max(peaks_a[n], peaks_b[n])))
          for n in both}
    return dict(by_size=br, largest=br[both[-1]] if both else None)


def _curves(points, x: str, y: str, sizes=None):
    """{N: (x values, y, y_err)} from analysis points (dicts with N, x, y, y_err), sorted by x."""
    out = {}
    for n in sorted({int(p["N"]) for p in points} if sizes is None else sizes):
        rows = sorted((p for p in points if int(p["N"]) == n and np.isfinite(p.get(y, np.nan))
                       and np.isfinite(p.get(y + "_err", np.nan))), key=lambda p: p[x])
        if rows:
            out[n] = tuple(np.array([r[k] for r in rows], np.float64) for k in (x, y, y + "_err"))
    return out


def analyse_points(points, *, control: str = "J", m: str = "P", binder: str = "binder_P",
                   chi: str = "chi_P", other_chi: str | None = "chi", theta: float | None = None,
                   collapse_window: float | None = None, n_boot: int = 400, seed: int = 0) -> dict:
    """The whole finite-size analysis of a list of analysis points (``spvmpi analyze``'s
    ``points``: dicts with ``N``, the control, and each output with ``_err``).

    Returns a JSON-able dict: ``onset`` (:func:`onset`, θ = the collapse's 1/ν̄ unless given),
    ``collapse``: x_c and 1/ν̄ from the collapse of the Binder cumulant (:func:`data_collapse`
    with β/ν̄ ≡ 0; its quality ``S_binder``), β/ν̄ from the collapse of ``m`` at those (``S``;
    ``m`` restricted to |x − x_×| ≤ ``collapse_window`` when given); with ≥ 3 sizes each
    parameter also has ``_sys``, its shift when the smallest size is left out, the corrections
    to scaling the statistical errors do not see, ``peaks`` (per
    size :func:`susceptibility_peak` of ``chi``), ``gamma_nu`` (:func:`peak_exponent`), and
    ``bracket`` (:func:`peak_bracket` of ``chi`` and ``other_chi``)."""
    ub = _curves(points, control, binder)
    sizes = sorted(ub)
    first = onset(sizes, *zip(*(ub[n] for n in sizes)), theta=theta or 0.5, n_boot=n_boot,
                  seed=seed)
    mc = _curves(points, control, m, sizes)
    if collapse_window is not None and np.isfinite(first["x_c"]):
        for n, (xx, yy, ee) in list(mc.items()):
            k = np.abs(xx - first["x_c"]) <= collapse_window
            mc[n] = (xx[k], yy[k], ee[k])
    x0 = first["x_c"] if np.isfinite(first["x_c"]) else 0.0
    nb = max(n_boot // 10, 10)
    # (x_c, 1/ν̄) from the collapse of the dimensionless U (β/ν̄ ≡ 0), then β/ν̄ from the collapse
    # of m at those (their resampled values carried along): fitting x_c, 1/ν̄ and β/ν̄ of m
    # together trades one against the other along a valley of S, and corrections to scaling
    # of m pull 1/ν̄ (module docstring)
    ucol, udraws = data_collapse(sizes, *zip(*(ub[n] for n in sizes)), start=(x0, 0.5, 0.0),
                                 fixed={"beta_nu": 0.0}, n_boot=nb, seed=seed, return_draws=True)
    col = data_collapse(sizes, *zip(*(mc[n] for n in sizes)),
                        start=(ucol["x_c"], ucol["inv_nu"], 0.25),
                        fixed={"x_c": ucol["x_c"], "inv_nu": ucol["inv_nu"]},
                        fixed_draws=udraws[:, :2], n_boot=nb, seed=seed + 1)
    col["S_binder"] = ucol["S"]
    if len(sizes) >= 3:  # corrections to scaling: the same collapses without the smallest size
        rest_u = data_collapse(sizes[1:], *zip(*(ub[n] for n in sizes[1:])),
                               start=(ucol["x_c"], ucol["inv_nu"], 0.0), fixed={"beta_nu": 0.0},
                               n_boot=0)
        rest = data_collapse(sizes[1:], *zip(*(mc[n] for n in sizes[1:])),
                             start=(rest_u["x_c"], rest_u["inv_nu"], col["beta_nu"]),
                             fixed={"x_c": rest_u["x_c"], "inv_nu": rest_u["inv_nu"]}, n_boot=0)
        for k in ("x_c", "inv_nu", "beta_nu"):
            col[k + "_sys"] = abs(rest[k] - col[k])
        col["sys"] = f"shift without N = {sizes[0]}"
    on = first if theta is not None else onset(sizes, *zip(*(ub[n] for n in sizes)),
                                                theta=col["inv_nu"], n_boot=n_boot, seed=seed)
    cc = _curves(points, control, chi, sizes)
    peaks = {n: susceptibility_peak(*cc[n], n_boot=n_boot, seed=seed + n) for n in cc}
    inner = [n for n in peaks if not peaks[n]["at_edge"]]
    out = dict(control=control, m=m, binder=binder, chi=chi, sizes=sizes, onset=on,
               collapse=col, peaks={str(n): v for n, v in peaks.items()})
    if len(inner) >= 3:
        out["gamma_nu"] = peak_exponent(inner, [peaks[n]["height"] for n in inner],
                                        [peaks[n]["height_err"] for n in inner])
    if other_chi:
        oc = _curves(points, control, other_chi, sizes)
        other = {n: susceptibility_peak(*oc[n], n_boot=n_boot, seed=seed + n)["x"] for n in oc}
        b = peak_bracket({n: peaks[n]["x"] for n in peaks}, other)
        out["bracket"] = dict(by_size={str(k): v for k, v in b["by_size"].items()},
                              largest=b["largest"], names=[chi, other_chi])
    return out
