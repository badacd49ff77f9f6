"""Fits of the accuracy study: weak order, dt for a tolerance, joint Richardson reference.

The weak order p is the slope of log|error| against log dt over the points whose bias is
resolved (> 2σ); "dt for 1 %" solves C dt^p = 1 % of the reference on that power law (with one
resolved point: the expected order through it).
"""
from __future__ import annotations

import math

import numpy as np

def fit_order(dts, errors, sigmas=None, resolve=2.0):
    """Weak order: slope of log|error| on log dt over the points with |error| > resolve·σ.
    Returns (order, prefactor C with |error| ≈ C dt^order, n_points) or (nan, nan, n)."""
    dts = np.asarray(dts, float)
    e = np.abs(np.asarray(errors, float))
    s = np.zeros_like(e) if sigmas is None else np.asarray(sigmas, float)
    ok = (e > resolve * s) & (e > 0) & np.isfinite(e)
    if ok.sum() < 2:
        return math.nan, math.nan, int(ok.sum())
    # weighted by the inverse relative error of each point (σ_log ≈ σ/|e|)
    w = None if not np.any(s[ok] > 0) else e[ok] / np.maximum(s[ok], 1e-3 * e[ok])
    slope, icpt = np.polyfit(np.log(dts[ok]), np.log(e[ok]), 1, w=w)
    return float(slope), float(math.exp(icpt)), int(ok.sum())


def dt_for_tolerance(order, prefactor, target):
    """dt at which C dt^p = target."""
    if not (np.isfinite(order) and np.isfinite(prefactor)) or order <= 0 or prefactor <= 0:
        return math.nan
    return float((target / prefactor) ** (1.0 / order))


def richardson_joint(dts, values, sigmas):
    """Joint weighted fit X_{s,dt} = X0 + b_s dt + c_s dt² (shared X0) over the schemes.

    ``values``/``sigmas``: dict scheme → array over dts. c_s is dropped for a scheme with
    fewer than 3 dts. Returns (X0, σ(X0), {scheme: (b_s, c_s)}).
    """
    dts = np.asarray(dts, float)
    names = list(values)
    quad = len(dts) >= 3
    ncol = 1 + len(names) * (2 if quad else 1)
    rows, rhs, w = [], [], []
    for j, s in enumerate(names):
        for k, dt in enumerate(dts):
            r = np.zeros(ncol)
            r[0] = 1.0
            if quad:
                r[1 + 2 * j] = dt
                r[2 + 2 * j] = dt * dt
            else:
                r[1 + j] = dt
            rows.append(r)
            rhs.append(values[s][k])
            w.append(1.0 / max(sigmas[s][k], 1e-300))
    A = np.array(rows) * np.array(w)[:, None]
    y = np.array(rhs) * np.array(w)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    cov = np.linalg.pinv(A.T @ A)
    res = y - A @ coef
    dof = max(len(y) - ncol, 1)
    scale = max(1.0, float(res @ res) / dof)  # inflate when the model does not fit
    sig0 = float(np.sqrt(cov[0, 0] * scale))
    out = {}
    for j, s in enumerate(names):
        out[s] = (coef[1 + 2 * j], coef[2 + 2 * j]) if quad else (coef[1 + j], 0.0)
    return float(coef[0]), sig0, out


def spv_dt_for_1pct(dts, err, sig, ref, order, C, npts, expected):
    """dt giving a 1 % bias on an SPV observable, and how it was obtained: from the measured
    power law (≥ 2 resolved points), from the expected order through the one resolved point,
    or not resolved (returns nan and the bound on |bias|/ref over the sweep)."""
    target = 0.01 * abs(ref)
    if npts >= 2 and order > 0:
        return dt_for_tolerance(order, C, target), "measured order"
    dts = np.asarray(dts, float)
    e = np.abs(np.asarray(err, float))
    ok = e > 2.0 * np.asarray(sig, float)
    if npts == 1:
        k = int(np.nonzero(ok)[0][0])
        return dt_for_tolerance(expected, e[k] / dts[k] ** expected, target), f"expected order {expected:g}"
    bound = float(np.max((e + 2.0 * np.asarray(sig, float)) / abs(ref)))
    return math.nan, f"not resolved: |bias| < {bound:.2g} × reference for dt ≤ {dts.max():g}"


def exact_case_orders(case: dict, schemes=None) -> dict:
    """Measured weak order per scheme on one exact case: {scheme: (order, C, n_points)}, for
    ``schemes`` (default: every scheme in the case's rows)."""
    if schemes is None:
        schemes = list(dict.fromkeys(r["scheme"] for r in case["rows"]))
    out = {}
    for s in schemes:
        rows = [r for r in case["rows"] if r["scheme"] == s]
        dts = [r["dt"] for r in rows]
        out[s] = fit_order(dts, [r["error"] for r in rows], [r["sigma"] for r in rows])
    return out
