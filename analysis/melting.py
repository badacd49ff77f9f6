"""Melting read relative to the neighbours, and the checks on D_self (issue 23, item 5).

D_self (paper, Model and Methods) is the long-time slope of the centre-of-mass-frame MSD. A
polar domain that moves as a block while the rest of the tissue does not (or moves the other
way) gives every one of its cells a diffusive CM-frame displacement, so D_self > 10⁻³ although no
cell leaves its cage: that is not melting. A neighbour-relative criterion does not see such
motion:

* **D_nn** = slope/(8 D0) of the neighbours' mean-square separation MSS_nn(t) (SI, Eq. msdnn;
  :func:`analysis.structure.mss_nn`) on the same last decade of lags as D_self. Two independent
  diffusers separate as 8 D t, so for a gas D_nn = D_self; a block translation leaves every
  separation unchanged, D_nn = 0, whatever its D_self.

Checks reported beside D_self, per task (hence per point after the replica combination):

* **aging**: D_self of the first and of the second half of the production frames, each analysed
  alone (lags up to half of each half's span), and z = (D₂ − D₁)/√(σ₁² + σ₂²);
* **fit window**: D_self fitted on the decade of lags before the default one,
  [t_max/100, t_max/10], against the last decade [t_max/10, t_max]: a window not yet diffusive
  (a cage still opening) shows as a difference.

Units: D_self and D_nn are dimensionless (in units of D0 = v0²/(2 D_r)); times 1/(μ K_A A0).
"""
from __future__ import annotations

import math

import numpy as np

from .motion import LagCurve, d_self, msd
from .schedule import pair_frames_by_lag

__all__ = ["neighbour_diffusion", "aging_halves", "early_window"]



def neighbour_diffusion(mss: LagCurve, D0: float, window=None) -> dict:
    """D_nn = slope/(8 D0) of MSS_nn(t) = 8 D t + c on the last decade of lags (or ``window``),
    by the same fit and sub-window error as :func:`analysis.motion.d_self` (whose 4 D0 becomes
    8 D0). Returns the dict of :func:`~analysis.motion.d_self` with ``d_nn``/``d_nn_err``."""
    r = d_self(mss, 2.0 * D0, window=window)
    r["d_nn"], r["d_nn_err"] = r.pop("d_self"), r.pop("d_self_err")
    return r


def aging_halves(positions, steps, dt: float, D0: float, max_lag_fraction: float = 0.5) -> dict:
    """D_self of the first and the second half of the frames, each half on its own (frame pairs
    inside the half, lags up to ``max_lag_fraction`` of its span), and their z."""
    steps = np.asarray(steps)
    mid = 0.5 * (steps[0] + steps[-1])
    out = {}
    for name, sel in (("first", steps <= mid), ("second", steps >= mid)):
        s = steps[sel]
        if s.size < 3:
            out[name] = (math.nan, math.nan)
            continue
        span = int(s[-1] - s[0])
        pairs = pair_frames_by_lag(s, max_lag=max(int(max_lag_fraction * span), int(np.min(np.diff(s)))))
        r = d_self(msd(np.asarray(positions)[sel], s, dt, pairs=pairs), D0)
        out[name] = (r["d_self"], r["d_self_err"])
    (d1, e1), (d2, e2) = out["first"], out["second"]
    s = math.hypot(e1, e2) if np.isfinite([e1, e2]).all() else math.nan
    return {"first": out["first"], "second": out["second"],
            "z": (d2 - d1) / s if s and np.isfinite(s) else math.nan}


def early_window(curve: LagCurve, D0: float) -> dict:
    """D_self fitted on [t_max/100, t_max/10], the decade before the default window."""
    ok = np.isfinite(curve.value) & (curve.t > 0)
    if ok.sum() < 2:
        return {"d_self": math.nan, "d_self_err": math.nan, "window": [math.nan, math.nan]}
    t_max = float(curve.t[ok][-1])
    return d_self(curve, D0, window=(t_max / 100.0, t_max / 10.0))
