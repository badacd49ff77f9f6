"""Phase classification (solid/liquid x flocking/stationary) and transition lines in (p0, J).

Criteria (paper, Model and Methods and Results; SI 'Finite-size effects'):

* **solid** if D_self < 1e-3, **liquid** otherwise. Cross-check: the mean shape index
  q < 3.813 means solid; points where the two criteria disagree are reported.
* **flocking** if phi is well above its value for random orientations,
  phi > ``phi_factor`` * sqrt(pi/(4N)) (default factor 4, i.e. about six standard deviations of
  the random-orientation distribution, sd = sqrt((1 - pi/4)/N), above its mean), and, where the
  chi_phi peak J_c(p0) of that p0 is located, J > J_c. The two criteria are reported separately
  and their disagreement flagged.
* **solid-liquid line** p0_c(J): first up-crossing of D_self(p0) through 1e-3 at fixed J, by
  linear interpolation of log10 D_self between the bracketing grid points.
* **flocking line** J_c(p0): location of the maximum of chi_phi(J) at fixed p0, refined by the
  parabola through the maximum and its two neighbours (grid may be non-uniform); at the edge of
  the grid the grid value is returned and flagged.

* **solid-liquid line in J** J_c(p0): the down-crossing of D_self(J) through 1e-3 at fixed p0
  (the flocking solid melting as J falls, theory J_c(p0) ∝ 1/(p0* − p0)).

Uncertainties of the lines: the point errors (analysis.stats.combine_replicas) propagated by
parametric resampling (:func:`resample_points`), plus the interpolation error between grid
points (:func:`crossing_interpolation_error`, :func:`peak_interpolation_error`, at most h/√12
for a bracket of width h), in quadrature; both parts are kept in the result.
"""

from __future__ import annotations

import numpy as np

from .vicsek import phi_random

__all__ = ["D_SOLID", "Q_STAR", "classify_solid", "classify_flocking", "classify_point",
           "log_crossing", "crossing_interpolation_error", "parabolic_peak",
           "peak_interpolation_error", "resample_points", "solid_liquid_line", "flocking_line",
           "phase_diagram", "PHASES"]

D_SOLID = 1e-3
Q_STAR = 3.813
PHASES = ("stationary solid", "stationary liquid", "flocking solid", "flocking liquid")


def classify_solid(D_self, q=None, D_threshold: float = D_SOLID, q_threshold: float = Q_STAR) -> dict:
    """Solid/liquid labels from D_self (primary) with the shape index q as a cross-check.

    Returns dict: ``solid`` (bool array, NaN D_self -> decided by q if given, else False),
    ``by_D``, ``by_q`` (bool arrays or None), ``disagree`` (bool array, False where q missing),
    ``decided_by`` ('d_self' or 'q' per point).
    """
    D = np.asarray(D_self, dtype=np.float64)
    by_D = D < D_threshold
    if q is None:
        return dict(solid=by_D & np.isfinite(D), by_D=by_D, by_q=None,
                    disagree=np.zeros(D.shape, bool), decided_by=np.full(D.shape, "d_self"))
    qq = np.asarray(q, dtype=np.float64)
    by_q = qq < q_threshold
    have_D, have_q = np.isfinite(D), np.isfinite(qq)
    solid = np.where(have_D, by_D, by_q & have_q)
    disagree = have_D & have_q & (by_D != by_q)
    decided = np.where(have_D, "d_self", np.where(have_q, "q", "none"))
    return dict(solid=solid, by_D=by_D, by_q=by_q, disagree=disagree, decided_by=decided)


def classify_flocking(phi, n_cells, J=None, J_c=None, phi_factor: float = 4.0) -> dict:
    """Flocking labels: phi > phi_factor sqrt(pi/(4N)), and J > J_c where J_c is known.

    ``J`` and ``J_c`` are arrays of the same shape as ``phi`` (J_c may hold NaN where the chi
    peak was not located). Returns dict: ``flocking``, ``by_phi``, ``by_chi`` (J > J_c, None
    without J_c), ``disagree``, ``phi_threshold``.
    """
    phi = np.asarray(phi, dtype=np.float64)
    thr = phi_factor * phi_random(n_cells) * np.ones_like(phi)
    by_phi = phi > thr
    if J is None or J_c is None:
        return dict(flocking=by_phi, by_phi=by_phi, by_chi=None,
                    disagree=np.zeros(phi.shape, bool), phi_threshold=thr)
    J = np.asarray(J, dtype=np.float64)
    Jc = np.asarray(J_c, dtype=np.float64) * np.ones_like(phi)
    known = np.isfinite(Jc)
    by_chi = np.where(known, J > Jc, by_phi)
    flocking = by_phi & by_chi
    disagree = known & (by_phi != (J > Jc))
    return dict(flocking=flocking, by_phi=by_phi, by_chi=by_chi, disagree=disagree,
                phi_threshold=thr)


def log_crossing(x, y, threshold: float = D_SOLID, floor: float = 1e-6, direction: str = "up") -> float:
    """First x where y crosses ``threshold`` (``direction`` "up" or "down" in x), interpolating
    log10(y) linearly in x.

    y below ``floor`` (including the small negative D_self that noise gives in a solid) is
    clipped to ``floor`` before the logarithm: with the default 1e-6 = threshold/1000 a solid
    point whose D_self is pure noise cannot drag the interpolated crossing arbitrarily far.
    NaN points are skipped. Returns NaN when y never crosses (all below or all above).
    """
    x, ly, k = first_bracket(x, y, threshold, floor, direction)
    if k is None:
        return np.nan
    lt = np.log10(threshold)
    return float(x[k] + (lt - ly[k]) * (x[k + 1] - x[k]) / (ly[k + 1] - ly[k]))


def first_bracket(x, y, threshold, floor, direction):
    """Sorted finite x, clipped log10 y and the index k of the first bracketing pair (or None)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2:
        return x, y, None
    o = np.argsort(x)
    x, ly = x[o], np.log10(np.maximum(y[o], floor))
    lt = np.log10(threshold)
    if direction == "up":
        hit = np.flatnonzero((ly[:-1] < lt) & (ly[1:] >= lt))
    else:
        hit = np.flatnonzero((ly[:-1] >= lt) & (ly[1:] < lt))
    return x, ly, (int(hit[0]) if hit.size else None)


def crossing_interpolation_error(x, y, threshold: float = D_SOLID, floor: float = 1e-6,
                                 direction: str = "up") -> float:
    """How far the log-linear crossing can be off because the curve between two grid points is
    unknown: the largest shift of the crossing when the straight line through the bracketing
    pair is replaced by the parabola through it and the next point on either side, capped at
    h/√12 (the standard deviation of a crossing known only to lie in the bracket of width h),
    which is also the value when no third point exists. NaN without a crossing."""
    x, ly, k = first_bracket(x, y, threshold, floor, direction)
    if k is None:
        return np.nan
    h = x[k + 1] - x[k]
    cap = h / np.sqrt(12.0)
    lt = np.log10(threshold)
    lin = x[k] + (lt - ly[k]) * h / (ly[k + 1] - ly[k])
    shifts = []
    for idx in ((k - 1, k, k + 1), (k, k + 1, k + 2)):
        if idx[0] < 0 or idx[-1] >= x.size:
            continue
        c = np.polyfit(x[list(idx)], ly[list(idx)] - lt, 2)
        roots = [r.real for r in np.roots(c) if abs(r.imag) < 1e-12 and x[k] <= r.real <= x[k + 1]]
        shifts.append(min(abs(r - lin) for r in roots) if roots else cap)
    return float(min(max(shifts), cap)) if shifts else float(cap)


def parabolic_peak(x, y) -> tuple[float, float, bool]:
    """Location and height of the maximum of y(x), refined by the parabola through the maximum
    and its two neighbours (exact for a quadratic; works on non-uniform grids).

    Returns (x_peak, y_peak, at_edge); at the edge of the grid the grid maximum is returned with
    at_edge True. NaN points are skipped.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size == 0:
        return np.nan, np.nan, True
    o = np.argsort(x)
    x, y = x[o], y[o]
    k = int(np.argmax(y))
    if k == 0 or k == x.size - 1:
        return float(x[k]), float(y[k]), True
    xs, ys = x[k - 1: k + 2], y[k - 1: k + 2]
    a, b, c = np.polyfit(xs, ys, 2)
    if a >= 0:
        return float(x[k]), float(y[k]), False
    xp = -b / (2 * a)
    xp = float(np.clip(xp, xs[0], xs[2]))
    return xp, float(np.polyval([a, b, c], xp)), False


def peak_interpolation_error(x, y) -> float:
    """Interpolation error of :func:`parabolic_peak`: the distance between the vertex of the
    parabola through the maximum and its neighbours in y and the vertex of the one in log y
    (a Gaussian peak), capped at h/√12 with h the mean spacing of the three points."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    xp, _, edge = parabolic_peak(x, y)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if edge or not np.isfinite(xp):
        return np.nan
    o = np.argsort(x)
    x, y = x[o], y[o]
    k = int(np.argmax(y))
    cap = (x[k + 1] - x[k - 1]) / 2.0 / np.sqrt(12.0)
    if np.any(y[k - 1: k + 2] <= 0):
        return float(cap)
    xl, _, _ = parabolic_peak(x[k - 1: k + 2], np.log(y[k - 1: k + 2]))
    return float(min(abs(xl - xp), cap))


def resample_points(values, errors, fn, n_boot: int = 500, seed: int = 0) -> tuple[float, float, float]:
    """Propagate point errors into a derived quantity by parametric resampling: each point is
    drawn from N(value, error) independently (a point without a finite error is held fixed) and
    ``fn(curve)`` recomputed. Returns (fn of the measured curve, std of the resamples, fraction
    of resamples where fn gave NaN)."""
    v = np.asarray(values, dtype=np.float64)
    e = np.nan_to_num(np.asarray(errors, dtype=np.float64), nan=0.0)
    est = float(fn(v))
    if not np.any(e > 0):
        return est, np.nan, 0.0
    rng = np.random.default_rng(seed)
    samples = np.array([fn(v + e * rng.standard_normal(v.size)) for _ in range(n_boot)])
    ok = np.isfinite(samples)
    err = float(np.std(samples[ok], ddof=1)) if ok.sum() >= 2 else np.nan
    return est, err, float(1.0 - ok.mean())


def _line(est, err_res, err_int, fail) -> dict:
    total = float(np.hypot(np.nan_to_num(err_res), np.nan_to_num(err_int)))
    return dict(err=total if np.isfinite(est) else np.nan, err_resample=err_res,
                err_interpolation=err_int, nan_fraction=fail)


def solid_liquid_line(xs, D, D_err, threshold: float = D_SOLID, n_boot: int = 500,
                      seed: int = 0, direction: str = "up") -> dict:
    """The D_self = ``threshold`` crossing of D_self(x) (x = p0 at fixed J, direction "up";
    or x = J at fixed p0, direction "down"): log-interpolated, with the point errors propagated
    by :func:`resample_points` and the :func:`crossing_interpolation_error` added in
    quadrature. Returns dict(x_c, err, err_resample, err_interpolation, nan_fraction)."""
    xs = np.asarray(xs, dtype=np.float64)
    est, er, fail = resample_points(D, D_err, lambda c: log_crossing(xs, c, threshold, direction=direction),
                                    n_boot=n_boot, seed=seed)
    ei = crossing_interpolation_error(xs, D, threshold, direction=direction)
    return dict(x_c=est, **_line(est, er, ei, fail))


def flocking_line(Js, chi, chi_err, n_boot: int = 500, seed: int = 0) -> dict:
    """J_c at fixed p0 from the peak of chi_phi(J) (:func:`parabolic_peak`), with resampled
    point errors and :func:`peak_interpolation_error` in quadrature.

    Returns dict(J_c, err, err_resample, err_interpolation, chi_peak, at_edge, nan_fraction).
    """
    Js = np.asarray(Js, dtype=np.float64)
    xp, yp, edge = parabolic_peak(Js, chi)
    est, er, fail = resample_points(chi, chi_err, lambda c: parabolic_peak(Js, c)[0],
                                    n_boot=n_boot, seed=seed)
    ei = peak_interpolation_error(Js, chi)
    return dict(J_c=est, chi_peak=yp, at_edge=bool(edge), **_line(est, er, ei, fail))


def classify_point(d_self, q, phi, n_cells: int, J=None, J_c=None, phi_factor: float = 4.0) -> dict:
    """THE phase call of one state point (analyze, report and reproduction all use it).

    solid: D_self < 10⁻³ (q < q* = 3.813 decides when D_self is missing; disagreements noted);
    flocking: φ > phi_factor·√(π/4N), the finite-size random level of φ (default 4, about six
    standard deviations √((1 − π/4)/N) above the random mean), and J > J_c(p0) where the χ_φ
    peak of that p0 is located. Returns dict(solid, flocking (True/False/None), label, notes).
    """
    D = np.nan if d_self is None else float(d_self)
    qq = np.nan if q is None else float(q)
    ph = np.nan if phi is None else float(phi)
    s = classify_solid([D], [qq]) if np.isfinite(qq) else classify_solid([D])
    solid = bool(s["solid"][0]) if (np.isfinite(D) or np.isfinite(qq)) else None
    notes = []
    if s["disagree"][0]:
        notes.append(f"D_self={D:.3g} says {'solid' if s['by_D'][0] else 'liquid'} but q={qq:.4g} "
                     f"says {'solid' if s['by_q'][0] else 'liquid'}")
    flock = None
    if np.isfinite(ph):
        Jc = np.nan if J_c is None else J_c
        f = classify_flocking([ph], n_cells, None if J is None else [J], [Jc], phi_factor)
        flock = bool(f["flocking"][0])
        if f["disagree"][0]:
            notes.append(f"phi={ph:.3g} ({'above' if f['by_phi'][0] else 'below'} "
                         f"{f['phi_threshold'][0]:.3g}) but J {'>' if J > Jc else '<='} J_c={Jc:.3g}")
    label = "" if solid is None or flock is None else (
        ("flocking " if flock else "stationary ") + ("solid" if solid else "liquid"))
    return dict(solid=solid, flocking=flock, label=label, notes=notes)


def _val(p, k):
    v = p.get(k) if p is not None else None
    return np.nan if v is None else float(v)


def _lines(grid, p0s, Js, n_boot, seed):
    """Flocking line (χ_φ peak in J at each p0) and the D_self crossings in p0 at each J and
    in J at each p0."""
    def curve(keys, key):
        pts_ = [grid.get(k) for k in keys]
        return np.array([_val(p, key) for p in pts_]), np.array([_val(p, key + "_err") for p in pts_])

    fl, sl, slJ = [], [], []
    for p0 in p0s:
        chi, chi_e = curve([(p0, J) for J in Js], "chi")
        if np.isfinite(chi).sum() >= 3:
            fl.append(dict(p0=float(p0), **flocking_line(Js, chi, chi_e, n_boot=n_boot, seed=seed)))
        D, D_e = curve([(p0, J) for J in Js], "d_self")
        if np.isfinite(D).sum() >= 2:
            r = solid_liquid_line(Js, D, D_e, n_boot=n_boot, seed=seed, direction="down")
            if np.isfinite(r["x_c"]):
                slJ.append(dict(p0=float(p0), J_c=r.pop("x_c"), **r))
    for J in Js:
        D, D_e = curve([(p0, J) for p0 in p0s], "d_self")
        if np.isfinite(D).sum() >= 2:
            r = solid_liquid_line(p0s, D, D_e, n_boot=n_boot, seed=seed)
            sl.append(dict(J=float(J), p0_c=r.pop("x_c"), **r))
    return fl, sl, slJ


def _labels(grid, p0s, Js, n_cells, Jc_of_p0, phi_factor):
    """Label, solid and flocking arrays (n_J, n_p0) from :func:`classify_point`, and its notes."""
    shape = (Js.size, p0s.size)
    label = np.full(shape, "", dtype=object)
    solid = np.full(shape, None, dtype=object)
    flock = np.full(shape, None, dtype=object)
    notes = []
    for iJ, J in enumerate(Js):
        for ip, p0 in enumerate(p0s):
            p = grid.get((p0, J))
            if p is None:
                continue
            c = classify_point(_val(p, "d_self"), _val(p, "q"), _val(p, "phi"), n_cells, J,
                               Jc_of_p0.get(float(p0), np.nan), phi_factor)
            solid[iJ, ip], flock[iJ, ip], label[iJ, ip] = c["solid"], c["flocking"], c["label"]
            notes += [f"N={n_cells} p0={p0:g} J={J:g}: {n}" for n in c["notes"]]
    return label, solid, flock, notes


def phase_diagram(points: list, n_cells: int | None = None, phi_factor: float = 4.0,
                  n_boot: int = 500, seed: int = 0) -> dict:
    """Assemble the phase diagram from grouped (N, p0, J) points of one system size.

    Each point is a dict with keys N, p0, J and optionally d_self, q, phi, chi (point values) with their
    errors d_self_err, chi_err. ``n_cells`` selects the
    system size (default: the N with the most points, larger N on ties).

    Returns dict: N, p0 (sorted grid), J (sorted grid), ``label`` (n_J, n_p0) array of phase
    names ('' where the point is missing or undecidable), ``solid``, ``flocking`` (object arrays
    of True/False/None), ``solid_liquid`` list of {J, p0_c, err, err_resample,
    err_interpolation}, ``solid_liquid_J`` list of {p0, J_c, err, ...}, ``flocking_line`` list of
    {p0, J_c, err, at_edge, ...}, ``disagreements`` (list of human-readable notes).
    """
    if not points:
        raise ValueError("no points")
    Ns = [int(p["N"]) for p in points]
    if n_cells is None:
        counts = {n: Ns.count(n) for n in set(Ns)}
        n_cells = max(counts, key=lambda n: (counts[n], n))
    pts = [p for p in points if int(p["N"]) == n_cells]
    p0s = np.unique([p["p0"] for p in pts])
    Js = np.unique([p["J"] for p in pts])
    grid = {(p["p0"], p["J"]): p for p in pts}
    fl, sl, slJ = _lines(grid, p0s, Js, n_boot, seed)
    Jc_of_p0 = {r["p0"]: (r["J_c"] if not r["at_edge"] else np.nan) for r in fl}
    label, solid, flock, notes = _labels(grid, p0s, Js, n_cells, Jc_of_p0, phi_factor)
    return dict(N=int(n_cells), p0=p0s, J=Js, label=label, solid=solid, flocking=flock,
                solid_liquid=sl, solid_liquid_J=slJ, flocking_line=fl, disagreements=notes, phi_factor=phi_factor)
