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

Uncertainties of both lines: bootstrap over replicas (resampled independently at each grid
point), :func:`analysis.stats.bootstrap_replicas`.
"""

from __future__ import annotations

import numpy as np

from .stats import bootstrap_replicas
from .vicsek import phi_random

__all__ = ["D_SOLID", "Q_STAR", "classify_solid", "classify_flocking", "log_crossing",
           "parabolic_peak", "solid_liquid_line", "flocking_line", "phase_diagram", "PHASES"]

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


def log_crossing(x, y, threshold: float = D_SOLID, floor: float = 1e-6) -> float:
    """First x where y crosses ``threshold`` upwards, interpolating log10(y) linearly in x.

    y below ``floor`` (including the small negative D_self that noise gives in a solid) is
    clipped to ``floor`` before the logarithm: with the default 1e-6 = threshold/1000 a solid
    point whose D_self is pure noise cannot drag the interpolated crossing arbitrarily far.
    NaN points are skipped. Returns NaN when y never crosses upwards (all below or all above).
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2:
        return np.nan
    o = np.argsort(x)
    x, ly = x[o], np.log10(np.maximum(y[o], floor))
    lt = np.log10(threshold)
    up = np.flatnonzero((ly[:-1] < lt) & (ly[1:] >= lt))
    if up.size == 0:
        return np.nan
    k = up[0]
    return float(x[k] + (lt - ly[k]) * (x[k + 1] - x[k]) / (ly[k + 1] - ly[k]))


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


def solid_liquid_line(p0s, D_replicas, threshold: float = D_SOLID, n_boot: int = 500,
                      seed: int = 0) -> dict:
    """p0_c at fixed J from D_self(p0): log-interpolated crossing of ``threshold``.

    ``D_replicas[k]`` holds the replica D_self values at p0s[k]. Returns dict(p0_c, err,
    nan_fraction) with err from the replica bootstrap.
    """
    p0s = np.asarray(p0s, dtype=np.float64)
    est, err, fail = bootstrap_replicas(D_replicas, lambda c: log_crossing(p0s, c, threshold),
                                        n_boot=n_boot, seed=seed)
    return dict(p0_c=est, err=err, nan_fraction=fail)


def flocking_line(Js, chi_replicas, n_boot: int = 500, seed: int = 0) -> dict:
    """J_c at fixed p0 from the peak of chi_phi(J) (:func:`parabolic_peak`), bootstrap error.

    Returns dict(J_c, err, chi_peak, at_edge, nan_fraction).
    """
    Js = np.asarray(Js, dtype=np.float64)
    curve = np.array([np.nanmean(r) if len(r) else np.nan for r in chi_replicas])
    xp, yp, edge = parabolic_peak(Js, curve)
    est, err, fail = bootstrap_replicas(chi_replicas, lambda c: parabolic_peak(Js, c)[0],
                                        n_boot=n_boot, seed=seed)
    return dict(J_c=est, err=err, chi_peak=yp, at_edge=bool(edge), nan_fraction=fail)


def phase_diagram(points: list, n_cells: int | None = None, phi_factor: float = 4.0,
                  n_boot: int = 500, seed: int = 0) -> dict:
    """Assemble the phase diagram from grouped (N, p0, J) points of one system size.

    Each point is a dict with keys N, p0, J and optionally d_self, q, phi, chi (replica means)
    and replicas = {"d_self": [...], "chi": [...]} (per-replica values). ``n_cells`` selects the
    system size (default: the N with the most points, larger N on ties).

    Returns dict: N, p0 (sorted grid), J (sorted grid), ``label`` (n_J, n_p0) array of phase
    names ('' where the point is missing or undecidable), ``solid``, ``flocking`` (object arrays
    of True/False/None), ``solid_liquid`` list of {J, p0_c, err}, ``flocking_line`` list of
    {p0, J_c, err, at_edge}, ``disagreements`` (list of human-readable notes).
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

    def val(p, k):
        v = p.get(k) if p is not None else None
        return np.nan if v is None else float(v)

    def reps(p, k):
        if p is None:
            return np.zeros(0)
        r = p.get("replicas", {}).get(k)
        if r is None:
            v = p.get(k)
            r = [] if v is None else [v]
        r = np.asarray(r, dtype=np.float64)
        return r[np.isfinite(r)]

    # flocking line: chi peak in J at each p0
    fl = []
    Jc_of_p0 = {}
    for p0 in p0s:
        chi_r = [reps(grid.get((p0, J)), "chi") for J in Js]
        if sum(len(r) > 0 for r in chi_r) >= 3:
            r = flocking_line(Js, chi_r, n_boot=n_boot, seed=seed)
            r["p0"] = float(p0)
            fl.append(r)
            Jc_of_p0[p0] = r["J_c"] if not r["at_edge"] else np.nan
    # solid-liquid line: D_self crossing in p0 at each J
    sl = []
    for J in Js:
        D_r = [reps(grid.get((p0, J)), "d_self") for p0 in p0s]
        if sum(len(r) > 0 for r in D_r) >= 2:
            r = solid_liquid_line(p0s, D_r, n_boot=n_boot, seed=seed)
            r["J"] = float(J)
            sl.append(r)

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
            D, q, phi = val(p, "d_self"), val(p, "q"), val(p, "phi")
            s = classify_solid([D], [q]) if np.isfinite(q) else classify_solid([D])
            if np.isfinite(D) or np.isfinite(q):
                solid[iJ, ip] = bool(s["solid"][0])
            if s["disagree"][0]:
                notes.append(f"N={n_cells} p0={p0:g} J={J:g}: D_self={D:.3g} says "
                             f"{'solid' if s['by_D'][0] else 'liquid'} but q={q:.4g} says "
                             f"{'solid' if s['by_q'][0] else 'liquid'}")
            if np.isfinite(phi):
                f = classify_flocking([phi], n_cells, [J], [Jc_of_p0.get(p0, np.nan)], phi_factor)
                flock[iJ, ip] = bool(f["flocking"][0])
                if f["disagree"][0]:
                    notes.append(f"N={n_cells} p0={p0:g} J={J:g}: phi={phi:.3g} "
                                 f"({'above' if f['by_phi'][0] else 'below'} "
                                 f"{f['phi_threshold'][0]:.3g}) but J "
                                 f"{'>' if J > Jc_of_p0[p0] else '<='} J_c={Jc_of_p0[p0]:.3g}")
            if solid[iJ, ip] is not None and flock[iJ, ip] is not None:
                label[iJ, ip] = (("flocking " if flock[iJ, ip] else "stationary ")
                                 + ("solid" if solid[iJ, ip] else "liquid"))
    return dict(N=int(n_cells), p0=p0s, J=Js, label=label, solid=solid, flocking=flock,
                solid_liquid=sl, flocking_line=fl, disagreements=notes, phi_factor=phi_factor)
