"""The paper's claims and the checks of the method, as rows, from the reduced runs of
``jobs/paper/`` (:mod:`analysis.paper_reduce`); the claims are found by what the runs hold (sizes,
D_r, dt, seeds), not by their names. :mod:`analysis.paper_scale` renders them.

z is (measured − expected)/(combined uncertainty); a verdict "agrees" means |z| ≤ 3.
Units: length √A0, time 1/(μ K_A A0), J and D_r in μ K_A A0.
"""
from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Iterable

import numpy as np

from .phases import Q_STAR
from .reproduction import Q_RANDOM, value_at_crossing, verdict_of, z_score
from .stats import z_threshold

SOLID_P0 = 3.1      # the solid of the paper's onset study (Fig. S1)
LIQUID_P0 = 3.7

# Tolerances, fixed from the paper's own precision before any data (half the last digit it quotes):
#: q on the line: the paper gives p0* = 3.81 ("When v0 = 0, the rigidity transition occurs for
#: p0 = p0* = 3.81", Methods), two decimals
Q_LINE_TOL = 0.005
#: φ_max: "φ_max^liquid ∼ 0.8" (SI, finite-size effects), one decimal; the same for → 1
PHI_MAX_TOL = 0.05
#: the gas: "q ≃ 4.19" for p0 ≳ 4.2 (Flocking requires slow rearrangements), two decimals
Q_GAS_TOL = 0.005


def tolerance_z(x: float, err: float, expected: float, tol: float) -> float:
    """How far ``x`` lies outside ``expected ± tol``, in units of its error (0 inside)."""
    out = max(abs(x - expected) - tol, 0.0)
    return out / err if err and err > 0 else (0.0 if out == 0 else math.inf)


def tolerance_verdict(z: float) -> str:
    """"agrees (within the tolerance)" when the value is at most 3σ outside the tolerance band."""
    return "agrees (within the tolerance)" if z <= 3.0 else "disagrees (beyond the tolerance)"


def lines_of(runs: dict) -> list[dict]:
    """Every located line of every run, with its run's settings."""
    out = []
    for name, r in sorted(runs.items()):
        for ln in (r.get("refine") or {}).get("lines", []):
            v, e = ln.get("value"), ln.get("err")
            if v is None or e is None or not (math.isfinite(v) and math.isfinite(e)):
                continue
            out.append({**r["settings"], "run": name, "kind": ln["kind"], "fixed": ln["fixed"],
                        "value": v, "err": e, "status": ln["status"], "fixing": ln.get("fixing", []),
                        "tasks": ln["tasks"]})
    return out


def select_lines(lines, kind, fixed=None, **settings) -> list[dict]:
    return [ln for ln in lines if ln["kind"] == kind and (fixed is None or abs(ln["fixed"] - fixed) < 1e-9)
            and all(abs(ln[k] - v) < 1e-12 for k, v in settings.items())]


def best_by(lines, key) -> dict[Any, dict]:
    """Per value of ``key`` the line with the smallest error."""
    out: dict[Any, dict] = {}
    for ln in lines:
        if ln[key] not in out or ln["err"] < out[ln[key]]["err"]:
            out[ln[key]] = ln
    return dict(sorted(out.items()))


def _row(claim, paper, where, measured, z, verdict=None, note="") -> dict:
    """One claim or check; ``note``: a measured fact that helps to read a disagreement."""
    row = {"claim": claim, "paper": paper, "where": where, "measured": measured, "z": z,
           "verdict": verdict or verdict_of(z)}
    return row | ({"note": note} if note else {})


def _wls(x, y, e) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Weighted least squares y = c0 + c1 x: coefficients, their errors (scaled by √(χ²/dof)
    when χ²/dof > 1), χ²/dof and dof."""
    x, y, e = (np.asarray(a, float) for a in (x, y, e))
    A = np.vstack([np.ones_like(x), x]).T / e[:, None]
    coef, *_ = np.linalg.lstsq(A, y / e, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    dof = len(x) - 2
    chi2 = float(np.sum(((y - (coef[0] + coef[1] * x)) / e) ** 2))
    red = chi2 / dof if dof > 0 else math.nan
    scale = math.sqrt(red) if dof > 0 and red > 1 else 1.0
    return coef, np.sqrt(np.diag(cov)) * scale, red, dof


def fit_verdict(z: float, red: float, dof: int, what: str) -> str:
    """The verdict of a value from a fit: "inconclusive" when the fit itself fails (p < 0.01),
    since an error scaled by √(χ²/dof) then only measures the misfit."""
    from scipy import stats

    if dof > 0 and math.isfinite(red) and stats.chi2.sf(red * dof, dof) < 0.01:
        return f"inconclusive: {what} does not fit (χ²/dof = {red:.3g}, p < 0.01)"
    return verdict_of(z)


def onset_rows(lines) -> list[dict]:
    solid = select_lines(lines, "J_flock", SOLID_P0, dt=0.01, Dr=0.5)
    rows = [_row("flocking onset in the solid, J_c = D_r", "0.5", f"N={ln['N']}, p0={SOLID_P0:g} ({ln['run']})",
                 f"{ln['value']:.3f} ± {ln['err']:.2g}", z_score(ln["value"], ln["err"], 0.5))
            for ln in sorted(solid, key=lambda ln: ln["N"])]
    best = best_by(solid, "N")
    if len(best) >= 3:
        Ns = np.array(list(best))
        (a, b), (ea, eb), red, dof = _wls(1.0 / Ns, [best[n]["value"] for n in Ns], [best[n]["err"] for n in Ns])
        rows.append(_row("J_c → D_r with size (fit J_c = J_∞ + b/N)", "0.5",
                         f"N = {', '.join(str(int(n)) for n in Ns)}; χ²/dof = {red:.2g}",
                         f"J_∞ = {a:.3f} ± {ea:.2g} (b = {b:.3g} ± {eb:.2g})", z_score(a, ea, 0.5),
                         fit_verdict(z_score(a, ea, 0.5), red, dof, "J_c(N) = J_∞ + b/N")))
    return rows


def dr_rows(lines) -> list[dict]:
    rows = []
    best = best_by(select_lines(lines, "J_flock", SOLID_P0, dt=0.01, N=400), "Dr")
    for Dr, ln in best.items():
        rows.append(_row("J_c ∝ D_r in the solid: J_c / D_r = 1", "1", f"N=400, p0={SOLID_P0:g}, D_r={Dr:g} ({ln['run']})",
                         f"{ln['value'] / Dr:.3f} ± {ln['err'] / Dr:.2g}", z_score(ln["value"] / Dr, ln["err"] / Dr, 1.0)))
    if len(best) >= 3:
        Drs = np.array(list(best))
        J = np.array([best[d]["value"] for d in Drs])
        (c, alpha), (_, ea), red, dof = _wls(np.log(Drs), np.log(J), np.array([best[d]["err"] for d in Drs]) / J)
        rows.append(_row("J_c ∝ D_r in the solid: exponent α of J_c ∝ D_r^α", "1",
                         f"N=400, p0={SOLID_P0:g}, D_r = {', '.join(f'{d:g}' for d in Drs)}; χ²/dof = {red:.2g}",
                         f"α = {alpha:.3f} ± {ea:.2g}", z_score(alpha, ea, 1.0),
                         fit_verdict(z_score(alpha, ea, 1.0), red, dof, "a power law J_c ∝ D_r^α")))
    liq = best_by(select_lines(lines, "J_flock", LIQUID_P0, dt=0.01, N=400), "Dr")
    for Dr in sorted(set(best) & set(liq)):
        a, b = best[Dr], liq[Dr]
        d, e = b["value"] - a["value"], math.hypot(a["err"], b["err"])
        z = z_score(d, e, 0.0)
        rows.append(_row("later onset in the liquid: J_c(liquid) > J_c(solid)", "J_c(3.7) − J_c(3.1) > 0",
                         f"N=400, D_r={Dr:g}: J_c = {a['value']:.3f} (p0={SOLID_P0:g}), {b['value']:.3f} (p0={LIQUID_P0:g})",
                         f"{d:+.3f} ± {e:.2g}", z, "agrees" if z > 3 else "disagrees"))
    return rows


def main_run(runs: dict, lines: list) -> dict | None:
    """The run with the most p_c lines at N = 400, D_r = 0.5, dt = 0.01 (jobs/paper/lines_N400.toml);
    without one (a smaller refine job), the run with the most p_c lines at any N, so that its
    located lines still reach the theory."""
    for sel in ({"N": 400, "Dr": 0.5, "dt": 0.01}, {}):
        counts: dict = defaultdict(int)
        for ln in select_lines(lines, "p_c", **sel):
            counts[ln["run"]] += 1
        if counts:
            return runs[max(counts, key=counts.get)]
    return None


def _q_at_crossing(run, ln):
    """q of the run's points on the p_c line ``ln`` (fixed J) at its crossing, or None."""
    pts = sorted((p for p in run["points"] if abs(p["J"] - ln["fixed"]) < 1e-9 and p.get("q") is not None),
                 key=lambda p: p["p0"])
    return value_at_crossing([p["p0"] for p in pts], [p["q"] for p in pts],
                             [p.get("q_err") or 0.0 for p in pts], ln["value"], ln["err"])


def main_run_rows(main: dict | None, lines) -> tuple[list[dict], list[dict]]:
    """Claims 3, 4, 5 from the main N = 400 run; also its p_c and J_flock lines (for the theory)."""
    if main is None:
        return [], []
    mine = [ln for ln in lines if ln["run"] == main["run"]]
    pc = sorted((ln for ln in mine if ln["kind"] == "p_c"), key=lambda ln: ln["fixed"])
    rows = []
    N = main["settings"]["N"]
    if len(pc) >= 2:
        a, b = pc[0], pc[-1]
        z = z_score(b["value"] - a["value"], math.hypot(a["err"], b["err"]), 0.0)
        rows.append(_row("alignment promotes solidification: p_c(J) rises", f"p_c(J = {b['fixed']:g}) > p_c(J = {a['fixed']:g})",
                         f"N={N}, J = {a['fixed']:g} → {b['fixed']:g}",
                         f"p_c = {a['value']:.3f} ± {a['err']:.2g} → {b['value']:.3f} ± {b['err']:.2g}",
                         z, "agrees" if z > 3 else "disagrees"))
    if len(pc) >= 3:  # the paper: no effect for J << D_r, solidification for J >> D_r; a dip between?
        steps = [(b["value"] - a["value"], math.hypot(a["err"], b["err"]), a, b) for a, b in zip(pc, pc[1:])]
        d, e, a, b = min(steps, key=lambda t: z_score(t[0], t[1], 0.0))
        z = z_score(d, e, 0.0)
        zt = z_threshold(looks=len(steps))  # the worst of len(steps) pairs: Šidák look-elsewhere
        rows.append(_row("p_c(J) does not fall with J anywhere (largest fall between neighbouring J)", "≥ 0",
                         f"N={N}, J = {a['fixed']:g} → {b['fixed']:g}; worst of {len(steps)} pairs, |z| threshold {zt:.2f}",
                         f"p_c = {a['value']:.3f} → {b['value']:.3f}: {d:+.3f} ± {e:.2g}", z,
                         "agrees" if z > -zt else "disagrees"))
    for ln in pc:
        got = _q_at_crossing(main, ln)
        if got is None:
            continue
        q, err = got
        z = tolerance_z(q, err, Q_STAR, Q_LINE_TOL)
        rows.append(_row("q on the solid–liquid line", f"{Q_STAR} ± {Q_LINE_TOL:g} (tolerance)",
                         f"N={N}, J={ln['fixed']:g} (p_c = {ln['value']:.3f})",
                         f"{q:.4f} ± {err:.2g} (q − {Q_STAR} = {q - Q_STAR:+.4f})", z, tolerance_verdict(z)))
    if pc:
        Jmax = pc[-1]["fixed"]
        on = [p for p in main["points"] if abs(p["J"] - Jmax) < 1e-9 and p.get("phi") is not None]
        for label, sel, expect in (("solid", [p for p in on if p["solid"]], 1.0),
                                   ("liquid", [p for p in on if p["solid"] is False and p["p0"] < 4.0], 0.8)):
            if sel:
                p = max(sel, key=lambda p: p["phi"])
                z = tolerance_z(p["phi"], p["phi_err"], expect, PHI_MAX_TOL)
                rows.append(_row(f"phi_max in the {label}", f"{'→ 1' if expect == 1 else '≈ 0.8'} ± {PHI_MAX_TOL:g} (tolerance)",
                                 f"N={N}, J={Jmax:g}: the largest φ of {len(sel)} {label} points (p0={p['p0']:g})",
                                 f"{p['phi']:.3f} ± {p['phi_err']:.2g} (φ − {expect:g} = {p['phi'] - expect:+.3f})", z,
                                 tolerance_verdict(z)))
    return rows, mine


def gas_rows(runs) -> list[dict]:
    rows = []
    for name, r in sorted(runs.items()):
        for p in r["points"]:
            if p["p0"] >= 4.2 and p["J"] == 0 and p.get("q") is not None:
                dq, dp = p["q"] - Q_RANDOM, p["q"] - p["p0"]
                follows = "q_rand" if abs(dq) < abs(dp) else "p0"
                rows.append(_row("gas-like above p0 ≈ 4.2: q → q_rand", f"{Q_RANDOM} ± {Q_GAS_TOL:g} (tolerance)",
                                 f"N={r['settings']['N']}, p0={p['p0']:g}, J=0 ({p['n_replicas']} replicas, {name})",
                                 f"q − q_rand = {dq:+.3f}, q − p0 = {dp:+.3f} (q = {p['q']:.4f} ± {p['q_err']:.1g})", None,
                                 ("agrees" if abs(dq) <= Q_GAS_TOL else f"differs by {dq:+.3f} (> {Q_GAS_TOL:g})")
                                 + f"; q is nearer {follows}"))
    return rows


def _pairs(lines, differ: str) -> Iterable[tuple[dict, dict]]:
    """Pairs of the same line (kind, fixed value, N, D_r) from two runs that differ in ``differ``
    (and agree in dt unless dt is what differs)."""
    same = ("kind", "fixed", "N", "Dr") + (() if differ == "dt" else ("dt",))
    groups = defaultdict(list)
    for ln in lines:
        groups[tuple(ln[k] for k in same)].append(ln)
    for _, lns in sorted(groups.items()):
        for i, a in enumerate(lns):
            for b in lns[i + 1:]:
                if a[differ] != b[differ]:
                    yield (a, b) if a[differ] > b[differ] else (b, a)


def line_name(ln) -> str:
    return f"p_c(J={ln['fixed']:g})" if ln["kind"] == "p_c" else f"J_flock(p0={ln['fixed']:g})"


def check_rows(lines) -> list[dict]:
    rows = []
    for a, b in _pairs(lines, "dt"):
        d, e = b["value"] - a["value"], math.hypot(a["err"], b["err"])
        z = z_score(d, e, 0.0)
        rows.append(_row(f"time step: {line_name(a)} at dt = {b['dt']:g} minus dt = {a['dt']:g}", "0 (dt → 0)",
                         f"N={a['N']}, D_r={a['Dr']:g} ({b['run']} − {a['run']})", f"{d:+.3f} ± {e:.2g}", z,
                         "within its uncertainty" if abs(z) <= 3 else "beyond its uncertainty"))
    for a, b in _pairs(lines, "seed"):
        d, e = a["value"] - b["value"], math.hypot(a["err"], b["err"])
        z = z_score(d, e, 0.0)
        rows.append(_row(f"independent runs agree: {line_name(a)}, seed {a['seed']} minus seed {b['seed']}", "0",
                         f"N={a['N']}, D_r={a['Dr']:g}, dt={a['dt']:g} ({a['run']} − {b['run']})",
                         f"{d:+.3f} ± {e:.2g}", z))
    return rows


def theory_rows(main: dict | None, mine: list) -> list[dict]:
    """Rows for :func:`analysis.comparison.write_report` from the main N = 400 run."""
    if main is None:
        return []
    st = main["settings"]
    rows = [{"kind": "state", "p0": p["p0"], "J": p["J"], "N": st["N"], "Dr": st["Dr"], "solid": p["solid"],
             **{k: p[k] for k in ("phi", "phi_err", "chi", "d_self", "d_self_err", "q", "q_err") if p.get(k) is not None}}
            for p in main["points"]]
    solid_at_J0 = {p["p0"] for p in main["points"] if p["J"] == 0 and p["solid"]}
    for ln in mine:
        if ln["kind"] == "p_c":
            rows.append({"kind": "p_c", "N": st["N"], "J": ln["fixed"], "p0": ln["value"], "p0_err": ln["err"]})
        elif ln["fixed"] in solid_at_J0:  # the liquid's J_flock = 1/τ*_cage + D_r needs τ_cage, not measured here
            rows.append({"kind": "J_flock", "N": st["N"], "p0": ln["fixed"], "J": ln["value"], "J_err": ln["err"]})
    return rows
