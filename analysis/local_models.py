"""Locations of the phase lines from several local models (issue 23, "line errors that see the
design"): the peak of χ_φ(J) and the D_self = 10⁻³ crossing.

**Peaks.**
The flocking line J_flock(p0) is the maximum of χ_φ(J) (paper Fig. 2; SI "Finite-size
effects"). A parabola through the top three points is exact for a quadratic, but a measured
χ_φ(J) is skewed (at N = 900 it rises over ~0.15 in J and falls within ~0.05), so on a coarse
grid its vertex is biased toward the flat side, and the distance between two three-point models
can vanish by accident. Here the peak is read from the points around the grid maximum (up to
two on either side, ≥ 5 points in all when the grid has them) by several local models:

* ``parabola3``: the parabola through the maximum and its two neighbours;
* ``parabola5``: the least-squares parabola through the (up to) five local points;
* ``gauss5``: the least-squares parabola in log χ (a Gaussian peak);
* ``cubic5``: the least-squares cubic, which can lean (a skewed peak);
* ``logcubic5``: the least-squares cubic in log χ (a skewed, log-normal-like peak).

Each model's maximum is searched in [x_{k−1}, x_{k+1}] around the grid maximum x_k. The location
is the mean of ``parabola3``, ``cubic5`` and ``logcubic5`` (:data:`LOCATORS`; on the skewed
synthetic peak of :mod:`spvmpi.studies.refine_calibration` at spacing 0.025 their mean biases
are −0.0033, −0.0027 and −0.0011, those of ``parabola5`` and ``gauss5`` −0.012); the spread of
all five (standard deviation, ddof = 1) is the *model error*, added in quadrature to the
resampled point errors. Every function takes many curves at once
(rows of ``Y``), so resampling the point errors costs one vectorised pass.

**Crossings.** The solid-liquid line p_c(J) is the first up-crossing of D_self(p0) through
D_self = 10⁻³ (paper, Model and Methods), read in log10 D_self (values below 10⁻⁶ clipped, as in
:func:`spvmpi.analysis.phases.log_crossing`). Around the first bracketing pair (k, k + 1):

* ``secant``: the straight line through the pair (:func:`~spvmpi.analysis.phases.log_crossing`);
* ``line4``: the weighted least-squares line through the pair and one point on either side
  (weights 1/σ_log², σ_log = σ/(D ln 10));
* ``quad4``: the weighted least-squares parabola through the same four points (its root in
  [x_{k−1}, x_{k+2}] nearest the secant's).

The location is the mean of ``secant`` and ``line4`` (``line4`` averages four points' noise; a
bracket alone is a discontinuous function of noisy points, and resampling it overstates its
spread twofold when both points lie near the threshold); the spread of the three is the model
error.

**Rules 3** (:func:`window_line`; docs/REFINE.md, "Rules 3"): the windows above are set by a
count of points, so a refinement that bisects beside a noisy maximum shrinks them far below the
peak's width and their errors with them. Rules 3 fit a window set by the curve's values: a
peak by the weighted quartic in log χ over the contiguous points within the top 30 % of it
(:func:`peak_window_fit`), a crossing by the weighted straight line in log10 D_self over the
points within half a decade of the threshold (:func:`crossing_window_fit`); the error resamples
the points and reruns the whole locator, times the fit's :func:`birge_ratio`.
Units: those of x (J in μ K_A A0 for the flocking line, p0 dimensionless).
"""
from __future__ import annotations

import numpy as np

__all__ = ["MODELS", "LOCATORS", "local_vertices", "peak_location", "peak_line", "peak_window_fit",
           "crossing_window_fit", "window_line", "birge_ratio", "PEAK_WINDOW_FRACTION", "CROSSING_WINDOW_DECADES",
           "CROSSING_MODELS", "crossing_roots", "crossing_location", "crossing_line"]

MODELS = ("parabola3", "parabola5", "gauss5", "cubic5", "logcubic5")
#: the models whose mean is the location: those exact through the top three points or able to
#: lean with a skewed peak (the symmetric five-point fits are pulled toward the flat side by
#: several times more, docs/ANALYSIS.md); all five enter the model error
LOCATORS = (0, 3, 4)
_FINE = 401  # evaluation points of a cubic between the maximum's neighbours


def _poly_max(u_win, Yw, deg, lo, hi):
    """Per row, the argmax over [lo, hi] of the least-squares polynomial of degree ``deg``
    through (u_win, Yw[row]); u measured from the grid maximum. NaN rows stay NaN."""
    A = np.vander(u_win, deg + 1, increasing=True)
    C = Yw @ np.linalg.pinv(A).T  # (m, deg + 1)
    if deg == 2:
        c1, c2 = C[:, 1], C[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(c2 < 0, -c1 / (2.0 * c2), np.nan)
        # no downward curvature: the grid maximum itself
        u = np.where(np.isfinite(u), u, 0.0)
        return np.clip(u, lo, hi)
    grid = np.linspace(lo, hi, _FINE)
    vals = C @ np.vander(grid, deg + 1, increasing=True).T
    return grid[np.argmax(vals, axis=1)]


def local_vertices(x, Y, k_fixed: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The peak location of every model (:data:`MODELS`) for each row of ``Y`` (m, n) on the
    sorted abscissae ``x`` (n,). Returns (V (m, len(MODELS)), k (m,) the grid maximum's index,
    n_local (m,) the points used). A model that needs more points than the grid holds around
    the maximum, or a log model with a non-positive value, gives NaN; a maximum at an edge
    gives NaN for every model. ``k_fixed``: use this index as every row's maximum (the window
    of the measured curve, for resampling)."""
    x = np.asarray(x, dtype=np.float64)
    Y = np.atleast_2d(np.asarray(Y, dtype=np.float64))
    m, n = Y.shape
    V = np.full((m, len(MODELS)), np.nan)
    k = np.argmax(np.where(np.isfinite(Y), Y, -np.inf), axis=1) if k_fixed is None else np.full(m, k_fixed)
    n_local = np.zeros(m, dtype=np.int64)
    for kk in np.unique(k):
        rows = np.flatnonzero(k == kk)
        if kk == 0 or kk == n - 1:
            n_local[rows] = 1 + (kk > 0) + (kk < n - 1)
            continue
        idx = np.arange(max(kk - 2, 0), min(kk + 3, n))
        n_local[rows] = idx.size
        u = x[idx] - x[kk]
        lo, hi = x[kk - 1] - x[kk], x[kk + 1] - x[kk]
        Yw = Y[np.ix_(rows, idx)]
        three = np.isin(idx, (kk - 1, kk, kk + 1))
        V[rows, 0] = _poly_max(u[three], Yw[:, three], 2, lo, hi)
        with np.errstate(invalid="ignore", divide="ignore"):
            L = np.log(Yw)
        pos = np.all(np.isfinite(L), axis=1)
        if idx.size >= 4:
            V[rows, 1] = _poly_max(u, Yw, 2, lo, hi)
            if pos.any():
                V[rows[pos], 2] = _poly_max(u, L[pos], 2, lo, hi)
        if idx.size >= 5:
            V[rows, 3] = _poly_max(u, Yw, 3, lo, hi)
            if pos.any():
                V[rows[pos], 4] = _poly_max(u, L[pos], 3, lo, hi)
        V[rows] += x[kk]
    return V, k, n_local


def peak_location(x, Y, k_fixed: int | None = None) -> np.ndarray:
    """The located peak (the mean of the available models of :func:`local_vertices`) for each
    row of ``Y``; NaN where the maximum is at an edge of the grid."""
    V = local_vertices(x, Y, k_fixed)[0][:, LOCATORS]
    ok = np.isfinite(V)
    n = ok.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(ok, V, 0.0).sum(axis=1) / n, np.nan)


def peak_line(xs, y, y_err, n_boot: int = 300, seed: int = 0) -> dict:
    """The maximum of y(x) by the local models, with its errors: ``err_resample`` the std of the
    location over ``n_boot`` parametric resamples of the points (each drawn from N(y, y_err)),
    ``err_model`` the spread of the models on the measured curve, ``err`` both in quadrature.
    Also ``models`` (model -> location), ``n_local`` (points around the maximum), ``at_edge``,
    ``x_peak`` (NaN at an edge) and ``y_peak`` (the grid maximum)."""
    xs = np.asarray(xs, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    e = np.nan_to_num(np.asarray(y_err, dtype=np.float64), nan=0.0)
    o = np.argsort(xs)
    xs, y, e = xs[o], y[o], e[o]
    V, k, n_local = local_vertices(xs, y[None, :])
    at_edge = bool(k[0] == 0 or k[0] == xs.size - 1)
    ok = np.isfinite(V[0])
    est = float(peak_location(xs, y[None, :])[0])
    err_model = float(np.std(V[0][ok], ddof=1)) if ok.sum() >= 2 else 0.0
    err_res, fail = np.nan, 0.0
    if np.any(e > 0) and np.isfinite(est):
        rng = np.random.default_rng(seed)
        S = peak_location(xs, y[None, :] + e[None, :] * rng.standard_normal((n_boot, y.size)))
        good = np.isfinite(S)
        fail = float(1.0 - good.mean())
        err_res = _spread(S[good])
    total = float(np.hypot(np.nan_to_num(err_res), err_model)) if np.isfinite(est) else np.nan
    return dict(x_peak=est, err=total, err_resample=err_res, err_model=err_model,
                models={m: float(v) for m, v in zip(MODELS, V[0])}, n_local=int(n_local[0]),
                at_edge=at_edge, y_peak=float(y[k[0]]), nan_fraction=fail)


def _spread(S) -> float:
    """Half the central 68.3 % range of resampled locations (the standard deviation for a
    Gaussian; unlike it, not inflated by the rare resamples whose grid maximum or bracket jumps
    to a neighbouring point); NaN for fewer than 2."""
    if S.size < 2:
        return np.nan
    lo, hi = np.quantile(S, [0.158655, 0.841345])
    return float(0.5 * (hi - lo))


# --------------------------------------------------------------------------------------------
# Crossings
# --------------------------------------------------------------------------------------------
CROSSING_MODELS = ("secant", "line4", "quad4")
CROSSING_LOCATORS = (0, 1)


def _first_up(L, lt):
    """Index of the first up-crossing pair of each row of L (n_rows,), −1 if none."""
    hit = (L[:, :-1] < lt) & (L[:, 1:] >= lt)
    k = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), k, -1)


def crossing_roots(x, Y, W, threshold: float = 1e-3, floor: float = 1e-6):
    """The crossing of every model (:data:`CROSSING_MODELS`) for each row of ``Y`` (m, n) on the
    sorted ``x``; ``W`` (n,) the weights 1/σ_log² of the points. Returns (R (m, 3), k (m,)
    the first bracketing pair, −1 without one). A model without its points gives NaN."""
    x = np.asarray(x, dtype=np.float64)
    L = np.log10(np.maximum(np.atleast_2d(np.asarray(Y, dtype=np.float64)), floor))
    lt = np.log10(threshold)
    m, n = L.shape
    R = np.full((m, len(CROSSING_MODELS)), np.nan)
    k = _first_up(L, lt)
    for kk in np.unique(k):
        if kk < 0:
            continue
        rows = np.flatnonzero(k == kk)
        a, b = L[rows, kk], L[rows, kk + 1]
        R[rows, 0] = x[kk] + (lt - a) * (x[kk + 1] - x[kk]) / (b - a)
        if kk - 1 < 0 or kk + 2 >= n:
            continue
        idx = np.arange(kk - 1, kk + 3)
        u = x[idx] - x[kk]
        w = np.sqrt(np.asarray(W, dtype=np.float64)[idx])
        Lw = (L[np.ix_(rows, idx)] - lt) * w
        A1 = np.vander(u, 2, increasing=True) * w[:, None]
        c = Lw @ np.linalg.pinv(A1).T  # c0 + c1 u = 0
        with np.errstate(divide="ignore", invalid="ignore"):
            r1 = np.where(c[:, 1] > 0, -c[:, 0] / c[:, 1], np.nan)
        R[rows, 1] = np.clip(r1, u[0], u[-1]) + x[kk]
        A2 = np.vander(u, 3, increasing=True) * w[:, None]
        q = Lw @ np.linalg.pinv(A2).T  # q0 + q1 u + q2 u² = 0
        sec = R[rows, 0] - x[kk]
        with np.errstate(invalid="ignore", divide="ignore"):
            disc = q[:, 1] ** 2 - 4 * q[:, 2] * q[:, 0]
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            lin = np.where(q[:, 1] != 0, -q[:, 0] / q[:, 1], np.nan)
            r_a = np.where(np.abs(q[:, 2]) > 1e-12, (-q[:, 1] + sq) / (2 * q[:, 2]), lin)
            r_b = np.where(np.abs(q[:, 2]) > 1e-12, (-q[:, 1] - sq) / (2 * q[:, 2]), lin)
        in_a = np.isfinite(r_a) & (r_a >= u[0]) & (r_a <= u[-1])
        in_b = np.isfinite(r_b) & (r_b >= u[0]) & (r_b <= u[-1])
        da = np.where(in_a, np.abs(r_a - sec), np.inf)
        db = np.where(in_b, np.abs(r_b - sec), np.inf)
        r2 = np.where(da <= db, r_a, r_b)
        R[rows, 2] = np.where(np.isfinite(np.minimum(da, db)), r2 + x[kk], np.nan)
    return R, k


def crossing_location(x, Y, W, threshold: float = 1e-3) -> np.ndarray:
    """The located crossing (the mean of :data:`CROSSING_LOCATORS` that exist) of each row."""
    R = crossing_roots(x, Y, W, threshold)[0][:, CROSSING_LOCATORS]
    ok = np.isfinite(R)
    n = ok.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(ok, R, 0.0).sum(axis=1) / n, np.nan)


def crossing_line(xs, y, y_err, threshold: float = 1e-3, n_boot: int = 300, seed: int = 0) -> dict:
    """The first up-crossing of y(x) through ``threshold`` by the local models, with its errors:
    ``err_resample`` (std over ``n_boot`` parametric resamples, each point from N(y, y_err)),
    ``err_model`` (spread of the three models on the measured curve) and ``err`` (both in
    quadrature); ``x_c`` NaN without a crossing; ``k`` the bracketing pair's index (sorted x)."""
    xs = np.asarray(xs, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    e = np.nan_to_num(np.asarray(y_err, dtype=np.float64), nan=0.0)
    o = np.argsort(xs)
    xs, y, e = xs[o], y[o], e[o]
    with np.errstate(divide="ignore", invalid="ignore"):
        s_log = np.where(y > 0, e / (np.abs(y) * np.log(10.0)), np.inf)
    W = np.where(np.isfinite(s_log) & (s_log > 0), 1.0 / np.maximum(s_log, 1e-3) ** 2, 1e-6)
    R, k = crossing_roots(xs, y[None, :], W, threshold)
    est = float(crossing_location(xs, y[None, :], W, threshold)[0])
    ok = np.isfinite(R[0])
    err_model = float(np.std(R[0][ok], ddof=1)) if ok.sum() >= 2 else 0.0
    err_res, fail = np.nan, 0.0
    if np.any(e > 0) and np.isfinite(est):
        rng = np.random.default_rng(seed)
        S = crossing_location(xs, y[None, :] + e[None, :] * rng.standard_normal((n_boot, y.size)), W, threshold)
        good = np.isfinite(S)
        fail = float(1.0 - good.mean())
        err_res = _spread(S[good])
    total = float(np.hypot(np.nan_to_num(err_res), err_model)) if np.isfinite(est) else np.nan
    return dict(x_c=est, err=total, err_resample=err_res, err_model=err_model, k=int(k[0]),
                models={mname: float(v) for mname, v in zip(CROSSING_MODELS, R[0])}, nan_fraction=fail)


# --------------------------------------------------------------------------------------------
# Rules 3: window fits over the points of the whole peak top / crossing region
# --------------------------------------------------------------------------------------------
#: rules 3, peaks: the fit window is the contiguous run of points around the maximum whose values
#: are at least this fraction of it (the top 30 % of the peak; docs/REFINE.md, "Rules 3", gives
#: the noise-free bias of the quartic over windows from 50 % to 80 %)
PEAK_WINDOW_FRACTION = 0.7
#: rules 3, peaks: the degree of the polynomial in log y (a quartic follows the skewness and the
#: flattening of a peak's top; a cubic is biased by 3.5× more on the skewed synthetic peak)
PEAK_DEGREE = 4
#: rules 3, crossings: the fit window is the contiguous run of points around the crossing whose
#: log10 D_self lies within this many decades of the threshold (one decade in all)
CROSSING_WINDOW_DECADES = 0.5
_MIN_PEAK_WINDOW = PEAK_DEGREE + 2  # one degree of freedom left


def _contiguous(ok, k):
    """Per row, the (first, last) index of the run of True in ``ok`` (m, n) that contains
    index k (m,) (k itself always counts)."""
    m, n = ok.shape
    idx = np.arange(n)[None, :]
    bad = ~ok
    kk = k[:, None]
    left = np.where(bad & (idx < kk), idx, -1).max(axis=1) + 1
    right = np.where(bad & (idx > kk), idx, n).min(axis=1) - 1
    return left, right


def _widen(left, right, n, size):
    """Widen the index ranges [left, right] to at least ``size`` points inside [0, n − 1]."""
    need = np.maximum(size - (right - left + 1), 0)
    left = left - (need + 1) // 2
    right = right + need // 2
    shift = np.maximum(-left, 0)
    left, right = left + shift, right + shift
    shift = np.maximum(right - (n - 1), 0)
    return np.maximum(left - shift, 0), right - shift


def _wpoly(U, L, W, mask, deg):
    """Per row, the weighted least-squares polynomial (coefficients in increasing powers, (m,
    deg + 1)) of ``L`` against ``U`` (both (m, n)) with weights ``W`` on ``mask``; NaN rows where
    the window holds fewer than deg + 1 points or the normal matrix is singular."""
    m = L.shape[0]
    A = np.stack([U ** p for p in range(deg + 1)], axis=-1)          # (m, n, p)
    Wm = np.where(mask, W, 0.0)
    M = np.einsum("mn,mnp,mnq->mpq", Wm, A, A)
    b = np.einsum("mn,mnp,mn->mp", Wm, A, np.where(mask, L, 0.0))
    C = np.full((m, deg + 1), np.nan)
    ok = mask.sum(axis=1) >= deg + 1
    ok[ok] = np.linalg.cond(M[ok]) < 1e14
    if ok.any():
        C[ok] = np.linalg.solve(M[ok], b[ok][..., None])[..., 0]
    return C


def _horner(C, G):
    """Per row, the polynomial with coefficients ``C`` (m, p; increasing powers) at ``G`` (m, k)."""
    F = np.repeat(C[:, [-1]], G.shape[1], axis=1)
    for p in range(C.shape[1] - 2, -1, -1):
        F *= G
        F += C[:, [p]]
    return F


def _chi2(U, L, W, mask, C):
    """Per row, the weighted χ² of the polynomial ``C`` over ``mask`` and its degrees of freedom."""
    F = _horner(C, U)
    r2 = np.where(mask, W * (np.where(mask, L, 0.0) - F) ** 2, 0.0)
    return r2.sum(axis=1), mask.sum(axis=1) - C.shape[1]


def _log_weights(Y, E, log):
    """log(Y) corrected for the bias of the log of a noisy value, log Y + (E/Y)²/(2 ln b) (the
    second-order term of E[log Ŷ] = log Y − σ²/(2Y²) + …; NaN where Y ≤ 0), and the weights
    1/σ_log² of the points, σ_log = E/(Y ln b), for the logarithm ``log`` (np.log or np.log10,
    base b); a point without an error weighs as one known to 10⁻⁶."""
    scale = 1.0 if log is np.log else np.log(10.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(Y > 0, np.nan_to_num(E, nan=0.0) / np.abs(Y), np.inf)
        # log of an unbiased but noisy value is biased low by rel²/2 (second-order delta method)
        L = log(np.where(Y > 0, Y, np.nan)) + 0.5 * np.minimum(rel, 1.0) ** 2 / scale
        s = rel / scale
    W = np.where(np.isfinite(L), 1.0 / np.maximum(s, 1e-6) ** 2, 0.0)
    return L, W


def peak_window_fit(x, Y, E, fraction: float = PEAK_WINDOW_FRACTION, deg: int = PEAK_DEGREE):
    """Rules 3: the peak of y(x) for each row of ``Y`` (m, n), from the weighted least-squares
    polynomial of degree ``deg`` (a quartic) in log y over the *window*: the contiguous points
    around the maximum whose values are at least ``fraction`` of it (widened to deg + 2 points). The window is chosen twice: first
    around the grid maximum, then around the point nearest the first fit's vertex and relative
    to the fitted maximum, so that one noisy point sets neither the window nor its anchor. The
    polynomial's maximum is searched over the window's span. Weights 1/σ_log², σ_log = E/Y
    (``E`` (n,) or (m, n)). Returns (location (m,), first and last window index (m,), at_edge
    (m,): the anchor is an end point of the grid, χ² of the fit and its degrees of freedom
    (m,) each). Units of x."""
    x = np.asarray(x, dtype=np.float64)
    Y = np.atleast_2d(np.asarray(Y, dtype=np.float64))
    m, n = Y.shape
    E = np.broadcast_to(np.asarray(E, dtype=np.float64), Y.shape)
    L, W = _log_weights(Y, E, np.log)
    k = np.argmax(np.where(np.isfinite(Y), Y, -np.inf), axis=1)
    ref = Y[np.arange(m), k]
    rows = np.arange(m)
    idx = np.arange(n)[None, :]
    fine = np.linspace(0.0, 1.0, _FINE)
    loc = np.full(m, np.nan)
    for _ in range(2):
        left, right = _contiguous(Y >= fraction * ref[:, None], k)
        left, right = _widen(np.minimum(left, np.maximum(k - 1, 0)), np.maximum(right, np.minimum(k + 1, n - 1)),
                             n, _MIN_PEAK_WINDOW)
        mask = (idx >= left[:, None]) & (idx <= right[:, None]) & (W > 0)
        x0 = x[k]
        U = x[None, :] - x0[:, None]  # measured from the anchor: a well-scaled normal matrix
        Lz = np.where(np.isfinite(L), L, 0.0)
        C = _wpoly(U, Lz, W, mask, deg)
        lo, hi = x[left] - x0, x[right] - x0
        G = lo[:, None] + (hi - lo)[:, None] * fine[None, :]
        F = _horner(C, G)
        good = np.all(np.isfinite(C), axis=1)
        j = np.argmax(np.where(np.isfinite(F), F, -np.inf), axis=1)
        loc = np.where(good, G[rows, j] + x0, np.nan)
        k = np.where(good, np.argmin(np.abs(x[None, :] - loc[:, None]), axis=1), k)
        ref = np.where(good, np.exp(F[rows, j]), ref)
    at_edge = (k == 0) | (k == n - 1)
    chi2, dof = _chi2(U, Lz, W, mask, C)
    return loc, left, right, at_edge, chi2, dof


def crossing_window_fit(x, Y, E, threshold: float = 1e-3, decades: float = CROSSING_WINDOW_DECADES,
                        floor: float = 1e-6):
    """Rules 3: the first up-crossing of y(x) through ``threshold`` for each row of ``Y`` (m, n),
    from the weighted least-squares line in log10 y over the *window*: the contiguous points
    around the first bracketing pair whose log10 y lies within ``decades`` of log10 threshold
    (the pair itself always in). Values below ``floor`` are clipped (as in
    :func:`spvmpi.analysis.phases.log_crossing`); weights 1/σ_log², σ_log = E/(y ln 10). The
    root is kept inside the grid (not the window: a root clipped to the window's end would
    resample to a point mass there). Returns (location (m,), first and last window index (m,),
    χ² of the line and its degrees of freedom (m,) each; −1 and NaN without a crossing or
    without a rising fit)."""
    x = np.asarray(x, dtype=np.float64)
    Y = np.atleast_2d(np.asarray(Y, dtype=np.float64))
    m, n = Y.shape
    E = np.broadcast_to(np.asarray(E, dtype=np.float64), Y.shape)
    L, W = _log_weights(np.maximum(Y, floor), E, np.log10)
    lt = np.log10(threshold)
    k = _first_up(L, lt)
    has = k >= 0
    kk = np.maximum(k, 0)
    near = np.abs(L - lt) <= decades
    left = _contiguous(near, kk)[0]
    right = _contiguous(near, np.minimum(kk + 1, n - 1))[1]
    idx = np.arange(n)[None, :]
    mask = (idx >= left[:, None]) & (idx <= right[:, None]) & (W > 0) & has[:, None]
    x0 = x[kk]
    U = x[None, :] - x0[:, None]
    Lz = np.where(np.isfinite(L), L - lt, 0.0)
    C = _wpoly(U, Lz, W, mask, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(C[:, 1] > 0, -C[:, 0] / C[:, 1], np.nan)
    loc = np.where(has, np.clip(r + x0, x[0], x[-1]), np.nan)
    chi2, dof = _chi2(U, Lz, W, mask, C)
    return loc, np.where(has, left, -1), np.where(has, right, -1), chi2, dof


def window_line(kind: str, xs, y, y_err, threshold: float = 1e-3, n_boot: int = 300, seed: int = 0) -> dict:
    """Rules 3: a peak (``kind`` "peak", :func:`peak_window_fit`) or a crossing ("crossing",
    :func:`crossing_window_fit`) with its error from resampling the whole location: each of
    ``n_boot`` resamples draws every point from N(y, y_err) and reruns the full locator (window
    choice, anchor and fit), so the error sees the choice of the window as well as the noise;
    ``err`` is half the central 68.3 % range of the resampled locations times the fit's
    :func:`birge_ratio` on the measured points (no separate model or interpolation term).
    Returns ``value`` (NaN without one; a peak anchored at an edge of the grid is NaN), ``err``,
    ``err_resample`` (the resampled spread alone), ``scale`` (the Birge ratio), ``chi2``, ``dof``,
    ``window`` (first, last index, sorted x), ``n_local`` (points in the window), ``at_edge`` and
    ``nan_fraction``."""
    xs = np.asarray(xs, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    e = np.nan_to_num(np.asarray(y_err, dtype=np.float64), nan=0.0)
    o = np.argsort(xs)
    xs, y, e = xs[o], y[o], e[o]

    def locate(Y):
        if kind == "peak":
            loc, lo, hi, edge, chi2, dof = peak_window_fit(xs, Y, e)
            return np.where(edge, np.nan, loc), lo, hi, edge, chi2, dof
        loc, lo, hi, chi2, dof = crossing_window_fit(xs, Y, e, threshold)
        return loc, lo, hi, np.zeros(loc.shape, dtype=bool), chi2, dof

    loc, lo, hi, edge, chi2, dof = locate(y[None, :])
    est = float(loc[0])
    err, fail = np.nan, 0.0
    scale = birge_ratio(float(chi2[0]), int(dof[0]))
    if np.isfinite(est) and np.any(e > 0):
        rng = np.random.default_rng(seed)
        S = locate(y[None, :] + e[None, :] * rng.standard_normal((n_boot, y.size)))[0]
        good = np.isfinite(S)
        fail = float(1.0 - good.mean())
        err = _spread(S[good])
    return dict(value=est, err=float(err * scale) if np.isfinite(est) else np.nan, err_resample=float(err),
                scale=scale, chi2=float(chi2[0]), dof=int(dof[0]),
                window=(int(lo[0]), int(hi[0])), n_local=int(hi[0] - lo[0] + 1) if lo[0] >= 0 else 0,
                at_edge=bool(edge[0]), nan_fraction=fail)


def birge_ratio(chi2: float, dof: int) -> float:
    """The factor max(1, √(χ²/dof)) by which a fit's error is enlarged when its points scatter
    more than their stated errors allow (R. T. Birge, Phys. Rev. 40, 207 (1932); the Particle
    Data Group's scale factor S, Review of Particle Physics, "Introduction": errors stated too
    small by a common factor, estimated from the fit's own residuals); 1 without degrees of
    freedom."""
    if dof <= 0 or not np.isfinite(chi2):
        return 1.0
    return float(max(1.0, np.sqrt(chi2 / dof)))
