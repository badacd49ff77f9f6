"""Onsets in the thermodynamic limit (issue 24): reduced onset lines (:mod:`analysis.onset_reduce`)
-> ``onsets.json`` entries, the verdicts on the paper's onset claims, and the report's section.

Per line (one (p0, D_r, phase)) :func:`onset_entry` runs the finite-size analysis of
:func:`analysis.fss.analyse_points` on the sizes measured so far: J_c(∞) from the Binder crossings
of U_P between every pair of sizes, extrapolated in N̄^(−θ) (θ = the collapse's 1/ν̄), with a
statistical error (joint resampling of every curve) and a systematic one (the shift of J_c(∞) when
θ is doubled or the smallest size is left out); the per-N peaks of χ_φ and χ_P
(:func:`analysis.fss.susceptibility_peak`) as finite-size data, never as the onset.

``status`` of an entry (the issue's words):

* ``target reached`` — the line stopped with its total error ≤ its target (spvmpi.refine.onset);
* ``stopped at <reason>`` — the line stopped otherwise (``systematic``: the drift across sizes
  exceeds the target; ``budget``, ``resolution``, ``max rounds``);
* ``in progress`` — the line has not stopped (a J_c(∞) then is provisional: the line may still
  add points and replicas, and stopping is part of its error model);
* ``bound only`` — no Binder crossing in the line's J range at any pair of sizes: J_c(∞) lies
  outside it, on the side the cumulants say (U_P grows with N in the ordered phase and falls in
  the disordered one), and ``bound`` gives it — a bound, not a value.

The claims (paper section in brackets), judged only from J_c(∞):

1. J_c = D_r in the solid [SI, finite-size effects]: z = (J_c(∞) − D_r)/err;
2. J_c independent of p0 in the solid [SI]: χ² of one common J_c(∞) over the p0 of one D_r;
3. J_c ∝ D_r [SI]: the local exponents α = Δ ln J_c / Δ ln D_r between neighbouring D_r, each
   against 1 (one power law over all D_r is not assumed);
4. J_c(liquid) > J_c(solid) at one D_r [SI, flocking transition]: Δ = J_c(liquid) − J_c(solid)
   against 0, one-sided.

A verdict is given only when every line a claim needs has stopped; for lines in progress the
measured value is shown with "no verdict yet", for lines not measured "not yet measured at
N → ∞ (run X pending)". A verdict "agrees" means |z| ≤ 3. Units: J and D_r in μ K_A A0.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from spvmpi._format import fmt

from . import fss
from .reproduction import verdict_of, z_score

__all__ = ["onset_entry", "onsets_document", "claim_rows", "report_lines", "write_onset_figures",
           "cost_table", "span_s", "D_SELF_SOLID"]

#: the D_self criterion of a solid point (docs/ANALYSIS.md, "Phases and transition lines")
D_SELF_SOLID = 1e-3
_MIN_J = 4  # J values a size needs before its curve enters the analysis (a crossing needs 2 + 2)


def _measured_phase(points: Sequence[dict]) -> dict[str, Any]:
    """The state of the line's points by D_self (solid if D_self < 10⁻³) and, where stored, by the
    neighbour-relative D_nn: counts, so that a mixed line says so."""
    ds = [p["d_self"] for p in points if p.get("d_self") is not None]
    dn = [p["d_nn"] for p in points if p.get("d_nn") is not None]
    n_solid = sum(d < D_SELF_SOLID for d in ds)
    out: dict[str, Any] = {"points": len(ds), "solid_by_d_self": n_solid}
    if dn:
        out["solid_by_d_nn"] = sum(d < D_SELF_SOLID for d in dn)
    out["phase"] = ("solid" if ds and n_solid == len(ds) else "liquid" if ds and n_solid == 0
                    else f"mixed ({n_solid} of {len(ds)} points solid by D_self)" if ds else "unknown")
    return out


def _by_size(points, y: str, sizes) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """{N: (J, y, y_err)} sorted in J, over the points where y and its error are known."""
    out = {}
    for n in sizes:
        rows = sorted((p["J"], p[y], p[y + "_err"]) for p in points
                      if p["N"] == n and p.get(y) is not None and p.get(y + "_err") is not None)
        if rows:
            out[n] = tuple(np.array(c, np.float64) for c in zip(*rows))
    return out


def _usable_sizes(points) -> list[int]:
    sizes = sorted({int(p["N"]) for p in points})
    return [n for n in sizes if sum(1 for p in points if p["N"] == n and p.get("binder_P") is not None
                                    and p.get("binder_P_err")) >= _MIN_J]


def _bound(points, sizes) -> dict[str, Any]:
    """The side of the range J_c(∞) lies on when no pair of sizes crosses, from the level of the
    largest size's cumulant: U_P → 2/3 in the ordered phase and → 1/3 in the disordered one (a
    Gaussian 2-d polarisation vector), so a mean U_P above 1/2 over the whole range means the
    range is ordered (J_c(∞) below it), below 1/2 disordered (J_c(∞) above it)."""
    J, u, _ = _by_size(points, "binder_P", sizes)[max(sizes)]
    lo, hi = float(min(p["J"] for p in points)), float(max(p["J"] for p in points))
    level = float(np.mean(u))
    if level > 0.5:
        return {"relation": "<", "J": lo, "why": f"U_P(N = {max(sizes)}) averages {level:.3f} > 1/2 over [{lo:g}, {hi:g}]: ordered"}
    return {"relation": ">", "J": hi, "why": f"U_P(N = {max(sizes)}) averages {level:.3f} < 1/2 over [{lo:g}, {hi:g}]: disordered"}


def _peaks(points, sizes, chi: str, n_boot: int) -> dict[str, dict]:
    """Per N the peak of :func:`analysis.fss.susceptibility_peak`, beside the grid's largest point
    (``grid_x``, ``grid_height``, ``grid_err``); ``resolved`` is False when the parabola's vertex
    is not within one spacing of that point or falls below it by more than 2 errors (a peak
    narrower than the grid: the parabola through the top points then misses it, and the grid
    maximum, known to ± the spacing, is all the data say: then ``x``, ``height`` and their errors
    are the grid maximum's, x_err = spacing/√3 for a peak anywhere within one spacing of it, and
    the parabola's values are kept as ``parabola_x``, ``parabola_height``)."""
    out = {}
    for n, (x, c, e) in _by_size(points, chi, sizes).items():
        pk = fss.susceptibility_peak(x, c, e, n_boot=n_boot, seed=n)
        k = int(np.argmax(c))
        h = float(np.max(np.diff(x))) if x.size > 1 else math.nan
        resolved = abs(pk["x"] - x[k]) <= h * (1 + 1e-9) and pk["height"] >= c[k] - 2 * e[k]
        pk |= {"grid_x": float(x[k]), "grid_height": float(c[k]), "grid_err": float(e[k]), "spacing": h,
               "resolved": bool(resolved)}
        if not resolved:  # what the data say: the grid maximum, the peak within ± one spacing of it
            pk |= {"parabola_x": pk["x"], "parabola_height": pk["height"], "x": float(x[k]),
                   "x_err": h / math.sqrt(3.0), "height": float(c[k]), "height_err": float(e[k])}
        out[str(n)] = pk
    return out


def onset_entry(red: dict, n_boot: int = 400, phase: str | None = None) -> dict[str, Any]:
    """One ``onsets.json`` entry from a reduced onset line (module docstring). ``phase``: the
    phase the line is planned in (its job file); without it the phase most of its points have
    by D_self. The measured state of the points is in ``phase_points`` either way."""
    st, line, points = red["settings"], red["line"], red["points"]
    sizes = _usable_sizes(points)
    pts = [p for p in points if p["N"] in sizes]
    measured = _measured_phase(pts or points)
    if phase is None:
        phase = "solid" if 2 * measured["solid_by_d_self"] > measured["points"] else "liquid"
    entry: dict[str, Any] = {
        "p0": st["p0"], "D_r": st["Dr"], "phase": phase, "phase_points": measured,
        "run": red["run"], "dt": st["dt"], "sizes_planned": st["sizes"], "sizes": sizes,
        "target": line.get("target"), "J_c_inf": None, "error_stat": None, "error_syst": None,
        "error": None, "method": None, "line": line,
        "chi_phi_peaks": _peaks(pts, sizes, "chi", n_boot) if pts else {},
        "chi_P_peaks": _peaks(pts, sizes, "chi_P", n_boot) if pts else {},
        "provenance": red["provenance"],
        "cost": {"tasks": red["cost"]["tasks"], "cell_steps": red["cost"]["cell_steps"],
                 "cpu_h": red["cost"]["task_cpu_s"] / 3600.0},
    }
    stopped = line["state"] == "stopped"
    if len(sizes) < 2:
        entry["status"] = "in progress"
        entry["method"] = f"no value: {len(sizes)} size(s) with at least {_MIN_J} J values measured so far"
        return entry
    ub = _by_size(pts, "binder_P", sizes)
    crossing = fss.onset(sizes, *zip(*(ub[n] for n in sizes)), n_boot=min(n_boot, 50), seed=0)
    if math.isfinite(crossing["x_c"]):  # the whole analysis (θ from the collapse) only where U_P crosses
        an = fss.analyse_points(pts, control="J", m="P", binder="binder_P", chi="chi_P", other_chi="chi",
                                n_boot=n_boot, seed=0)
        on = an["onset"]
        entry["collapse"] = an["collapse"]
        if "gamma_nu" in an:
            entry["gamma_nu_P"] = an["gamma_nu"]
    else:
        on = crossing
    entry["pairs"] = on["pairs"]
    if not math.isfinite(on["x_c"]):
        complete = stopped or line.get("tasks_done", 0) >= line.get("tasks_planned", 1)
        entry["status"] = "bound only" if complete and set(sizes) == set(st["sizes"]) else "in progress"
        entry["method"] = f"Binder crossings of U_P: none in the range over N = {', '.join(map(str, sizes))}"
        if entry["status"] == "bound only":
            entry["bound"] = _bound(pts, sizes)
        return entry
    entry |= {"J_c_inf": on["x_c"], "error_stat": on["err_stat"], "error_syst": on["err_sys"],
              "error": on["err"], "method": "Binder crossings of U_P: " + on["method"]}
    if stopped:
        entry["status"] = "target reached" if line.get("line_status") == "target" else f"stopped at {line.get('line_status')}"
    else:
        entry["status"] = "in progress"
    return entry


def onsets_document(entries: Sequence[dict], planned: Sequence[dict]) -> dict[str, Any]:
    """The ``onsets.json`` document: the measured entries, and the planned lines not yet reduced
    (``status`` "not yet measured")."""
    have = {e["run"] for e in entries}
    pending = [{"p0": p["p0"], "D_r": p["D_r"], "phase": p["phase"], "run": p["run"], "job": p["job"],
                "sizes_planned": p["sizes"], "target": p["target"], "status": "not yet measured",
                "J_c_inf": None, "error_stat": None, "error_syst": None}
               for p in planned if p["run"] not in have]
    return {"schema": "one entry per (p0, D_r, phase): J_c_inf, error_stat, error_syst (J units "
                      "mu K_A A0), sizes, method, chi_phi_peaks and chi_P_peaks per N, status "
                      "(target reached | stopped at <reason> | in progress | bound only | not yet measured); "
                      "see docs/reproduction/paper/README.md",
            "entries": sorted([*entries, *pending], key=lambda e: (e["phase"] != "solid", e["D_r"], e["p0"]))}


# --------------------------------------------------------------------------------------------
# The claims
# --------------------------------------------------------------------------------------------
def _final(e) -> bool:
    return e.get("J_c_inf") is not None and (e["status"] == "target reached" or e["status"].startswith("stopped"))


def _value(e) -> str:
    if e.get("J_c_inf") is not None:
        return f"{fmt(e['J_c_inf'], e['error'], digits=4)} (stat {fmt(e['error_stat'], digits=2)}, syst {fmt(e['error_syst'], digits=2)})"
    if e.get("bound"):
        return f"J_c(∞) {e['bound']['relation']} {e['bound']['J']:g} (bound)"
    return "—"


def _pending(es) -> str:
    runs = ", ".join(e["run"] for e in es)
    return f"not yet measured at N → ∞ (run {runs} pending)"


def _in_progress(es) -> str:
    runs = ", ".join(f"{e['run']} ({e['status']})" for e in es)
    return f"no verdict yet: {runs}"


def _row(claim, paper, where, measured, z, verdict) -> dict:
    return {"claim": claim, "paper": paper, "where": where, "measured": measured, "z": z, "verdict": verdict}


def _gate(es) -> str | None:
    """The verdict placeholder when a claim's lines are not all final, else None."""
    missing = [e for e in es if e["status"] == "not yet measured"]
    if missing:
        return _pending(missing)
    open_ = [e for e in es if not _final(e) and e["status"] != "bound only"]
    return _in_progress(open_) if open_ else None


def claim_rows(doc: dict) -> list[dict]:
    """The four onset claims as rows (claim, paper, where, measured, z, verdict)."""
    es = doc["entries"]
    solid = [e for e in es if e["phase"] == "solid" or (e["status"] == "not yet measured" and e["phase"] == "solid")]
    liquid = [e for e in es if e["phase"] == "liquid"]
    rows = []
    for e in sorted(solid, key=lambda e: (e["D_r"], e["p0"])):
        where = f"p0 = {e['p0']:g}, D_r = {e['D_r']:g} ({e['run']}; N = {', '.join(map(str, e.get('sizes') or e['sizes_planned']))})"
        z = z_score(e["J_c_inf"], e["error"], e["D_r"]) if e.get("J_c_inf") is not None and e.get("error") else math.nan
        rows.append(_row("J_c(∞) = D_r in the solid", f"{e['D_r']:g}", where, _value(e), z,
                         _gate([e]) or verdict_of(z)))
    # 2. independent of p0, per D_r with more than one p0 planned
    for Dr in sorted({e["D_r"] for e in solid}):
        grp = sorted((e for e in solid if e["D_r"] == Dr), key=lambda e: e["p0"])
        if len(grp) < 2:
            continue
        p0s = ", ".join(f"{e['p0']:g}" for e in grp)
        where = f"D_r = {Dr:g}, p0 = {p0s}"
        gate = _gate(grp)
        if gate:
            rows.append(_row("J_c(∞) independent of p0 in the solid", "one value", where,
                             "; ".join(f"p0 = {e['p0']:g}: {_value(e)}" for e in grp if e.get("J_c_inf") is not None) or "—",
                             math.nan, gate))
            continue
        from scipy import stats
        v = np.array([e["J_c_inf"] for e in grp])
        s = np.array([e["error"] for e in grp])
        w = 1 / s**2
        mean = float(np.sum(w * v) / np.sum(w))
        chi2 = float(np.sum(((v - mean) / s) ** 2))
        p = float(stats.chi2.sf(chi2, len(v) - 1))
        rows.append(_row("J_c(∞) independent of p0 in the solid", "one value", where,
                         f"common {mean:.4f}; χ² = {chi2:.3g} for {len(v) - 1} dof (p = {p:.2g})",
                         float(stats.norm.isf(p / 2)), "agrees" if p >= 0.0027 else "disagrees"))
    # 3. local exponents d ln J_c / d ln D_r between neighbouring D_r at one p0
    for p0 in sorted({e["p0"] for e in solid}):
        grp = sorted((e for e in solid if e["p0"] == p0), key=lambda e: e["D_r"])
        for a, b in zip(grp[:-1], grp[1:]):
            where = f"p0 = {p0:g}, D_r = {a['D_r']:g} → {b['D_r']:g}"
            gate = _gate([a, b])
            if gate:
                rows.append(_row("J_c ∝ D_r: local exponent d ln J_c / d ln D_r", "1", where, "—", math.nan, gate))
                continue
            L = math.log(b["D_r"] / a["D_r"])
            alpha = math.log(b["J_c_inf"] / a["J_c_inf"]) / L
            err = math.hypot(a["error"] / a["J_c_inf"], b["error"] / b["J_c_inf"]) / abs(L)
            z = z_score(alpha, err, 1.0)
            rows.append(_row("J_c ∝ D_r: local exponent d ln J_c / d ln D_r", "1", where,
                             f"α = {alpha:.3f} ± {err:.2g}", z, verdict_of(z)))
    # 4. liquid later than solid at the same D_r
    for lq in liquid:
        for sd in (e for e in solid if e["D_r"] == lq["D_r"] and e["p0"] == max(x["p0"] for x in solid if x["D_r"] == lq["D_r"])):
            where = f"D_r = {lq['D_r']:g}: p0 = {lq['p0']:g} against p0 = {sd['p0']:g}"
            gate = _gate([lq, sd])
            if gate:
                rows.append(_row("J_c(liquid) > J_c(solid)", "> 0", where, "—", math.nan, gate))
                continue
            if lq.get("bound"):
                b = lq["bound"]
                d = b["J"] - sd["J_c_inf"]
                z = d / sd["error"]
                ok = b["relation"] == ">" and z > 3
                rows.append(_row("J_c(liquid) > J_c(solid)", "> 0", where,
                                 f"liquid {_value(lq)}; solid {_value(sd)}", z if b["relation"] == ">" else -z,
                                 "agrees (liquid bound above the solid value)" if ok else "inconclusive (bound only)"))
                continue
            d = lq["J_c_inf"] - sd["J_c_inf"]
            err = math.hypot(lq["error"], sd["error"])
            z = d / err
            rows.append(_row("J_c(liquid) > J_c(solid)", "> 0", where, f"Δ = {d:.4f} ± {err:.2g}", z,
                             "agrees" if z > 3 else "disagrees" if z < -3 else "inconclusive (|Δ| ≤ 3σ)"))
    return rows


# --------------------------------------------------------------------------------------------
# The report's section and figures
# --------------------------------------------------------------------------------------------
def _peak_cell(pk: dict | None) -> str:
    if not pk:
        return "—"
    if not pk.get("resolved", True):
        return (f"unresolved: grid maximum at {pk['grid_x']:.3f} (spacing {pk['spacing']:.3g}); "
                f"{pk['grid_height']:.3g} ± {pk['grid_err']:.2g}")
    edge = " (edge)" if pk["at_edge"] else ""
    return f"{pk['x']:.3f} ± {pk['x_err']:.2g}{edge}; {pk['height']:.3g} ± {pk['height_err']:.2g}"


def _z(z: float) -> str:
    return f"{z:+.1f}" if math.isfinite(z) else "—"


def report_lines(doc: dict, figures: Sequence[str] = ()) -> list[str]:
    """The report's section on the onsets in the thermodynamic limit."""
    rows = claim_rows(doc)
    out = ["## Onsets in the thermodynamic limit", "",
           "J_c(∞) from the Binder crossings of the polarisation cumulant U_P between every pair of sizes "
           "(spvmpi.analysis.fss.onset; docs/ANALYSIS.md, \"Finite-size scaling\"), with its statistical and "
           "systematic errors; the machine-readable values are in [onsets.json](onsets.json) (its keys: [README.md](README.md)). "
           "Verdicts only from lines that have stopped; |z| ≤ 3 agrees.", "",
           "| claim | paper | where | J_c(∞) / measured | z | verdict |", "|---|---|---|---|---|---|"]
    out += [f"| {r['claim']} | {r['paper']} | {r['where']} | {r['measured']} | {_z(r['z'])} | {r['verdict']} |"
            for r in rows]
    out += ["", "### The lines", "",
            "| run | p0 | D_r | phase (points solid by D_self / by D_nn) | sizes measured | J_c(∞) | status | tasks | CPU |",
            "|---|---|---|---|---|---|---|---|---|"]
    for e in doc["entries"]:
        if e["status"] == "not yet measured":
            out.append(f"| {e['run']} | {e['p0']:g} | {e['D_r']:g} | {e['phase']} (job) | — (planned "
                       f"{', '.join(map(str, e['sizes_planned']))}) | — | not yet measured (`spvmpi run {e['job']}`) | — | — |")
            continue
        ph = e["phase_points"]
        nn = f" / {ph['solid_by_d_nn']}" if "solid_by_d_nn" in ph else ""
        state = "" if ph["phase"] == e["phase"] else f"; measured {ph['phase']}"
        ln = e["line"]
        prog = (f"; {ln['note']}" if ln["state"] == "in progress" else "")
        out.append(f"| {e['run']} | {e['p0']:g} | {e['D_r']:g} | {e['phase']} ({ph['solid_by_d_self']}{nn} of {ph['points']}{state}) | "
                   f"{', '.join(map(str, e['sizes'])) or '—'} of {', '.join(map(str, e['sizes_planned']))} | {_value(e)} | "
                   f"{e['status']}{prog} | {e['cost']['tasks']} | {e['cost']['cpu_h']:.2f} h |")
    out += ["", "### Susceptibility peaks per N (finite-size data, not onsets)", "",
            "The peak position J_peak and height of χ_φ and of χ_P at each size (weighted parabola through "
            "the top points, errors by resampling; \"edge\": the largest value is at the end of the range; "
            "\"unresolved\": the peak is narrower than the grid, and only the grid's largest point is given). "
            "The two drift with N in different directions, so neither is J_c(∞).", "",
            "| run | N | χ_φ peak: J_peak; height | χ_P peak: J_peak; height |", "|---|---|---|---|"]
    for e in doc["entries"]:
        for n in sorted({*map(int, e.get("chi_phi_peaks", {})), *map(int, e.get("chi_P_peaks", {}))}):
            out.append(f"| {e['run']} | {n} | {_peak_cell(e['chi_phi_peaks'].get(str(n)))} | "
                       f"{_peak_cell(e['chi_P_peaks'].get(str(n)))} |")
    if figures:
        out += ["", "Figures: " + ", ".join(f"[{Path(f).stem}](figures/{f})" for f in figures) + "."]
    return out + [""]


def write_onset_figures(reduced: dict[str, dict], doc: dict, fig_dir: Path) -> list[str]:
    """Per measured line: U_P(J) per N, the collapse P N^{β/ν̄} against (J − J_c) N^{1/ν̄}, and the
    χ_φ and χ_P peak heights against N (log-log). Returns the file names."""
    from matplotlib.figure import Figure

    fig_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for e in doc["entries"]:
        red = reduced.get(e["run"])
        if red is None or not e.get("sizes"):
            continue
        pts = red["points"]
        fig = Figure(figsize=(12.0, 3.8), layout="constrained")
        ax_u, ax_c, ax_m = fig.subplots(1, 3)
        col = e.get("collapse") or {}
        xc = e["J_c_inf"] if e.get("J_c_inf") is not None else col.get("x_c")
        for n in e["sizes"]:
            rows = sorted((p for p in pts if p["N"] == n and p.get("binder_P") is not None), key=lambda p: p["J"])
            J = np.array([p["J"] for p in rows])
            ax_u.errorbar(J, [p["binder_P"] for p in rows], yerr=[p["binder_P_err"] for p in rows],
                          marker="o", ms=3, capsize=2, label=f"N = {n}")
            if col.get("inv_nu") is not None:  # on the collapse's own x_c, 1/ν̄, β/ν̄
                P = np.array([p["P"] for p in rows])
                ax_c.plot((J - col["x_c"]) * n ** col["inv_nu"], P * n ** col["beta_nu"], "o", ms=3, label=f"N = {n}")
        if xc is not None:
            ax_u.axvline(xc, color="k", lw=0.8, ls="--", label="J_c(∞)" if e.get("J_c_inf") is not None else "collapse J_c")
        ax_u.set(xlabel=r"$J$ [$\mu K_A A_0$]", ylabel=r"$U_P$", title=f"{e['run']}: Binder cumulant")
        ax_u.legend(fontsize=7)
        if col.get("inv_nu") is not None:
            ax_c.set(xlabel=r"$(J - J_c) N^{1/\bar\nu}$", ylabel=r"$P N^{\beta/\bar\nu}$",
                     title=f"collapse: x_c = {col['x_c']:.3f}, 1/ν̄ = {col['inv_nu']:.2f}, β/ν̄ = {col['beta_nu']:.2f}, S = {col['S']:.2g}")
        for key, lab in (("chi_phi_peaks", r"$\chi_\phi$"), ("chi_P_peaks", r"$\chi_P$")):
            pk = e.get(key) or {}
            ns = sorted(int(n) for n in pk)
            if ns:  # the parabola's height where the peak is resolved, else the grid maximum
                res = [pk[str(n)].get("resolved", True) for n in ns]
                hs = [pk[str(n)]["height"] if r else pk[str(n)]["grid_height"] for n, r in zip(ns, res)]
                es = [pk[str(n)]["height_err"] if r else pk[str(n)]["grid_err"] for n, r in zip(ns, res)]
                ax_m.errorbar(ns, hs, yerr=es, marker="s", capsize=2,
                              label=lab + ("" if all(res) else " (open: grid maximum, unresolved)"))
                ax_m.plot([n for n, r in zip(ns, res) if not r], [h for h, r in zip(hs, res) if not r], "s",
                          mfc="white", color="k", ms=5)
        ax_m.set(xscale="log", yscale="log", xlabel="N", ylabel=r"$\chi_{max}$", title="peak heights")
        ax_m.legend(fontsize=7)
        name = f"onset_{e['run']}.png"
        fig.savefig(fig_dir / name, dpi=100, metadata={"Software": None})
        names.append(name)
    return names


# --------------------------------------------------------------------------------------------
# The cost table of the planned runs (rows of spvmpi.refine.costs.job_cost)
# --------------------------------------------------------------------------------------------
def span_s(cost: dict[str, Any], cores: int) -> float:
    """The wall time on ``cores`` cores: CPU over the cores, at least the unsplittable chain."""
    return max(cost["cpu_s"] / cores, cost["chain_s"])


def _h(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "—"
    return f"{s / 3600:.2f} h" if s >= 3600 else f"{s / 60:.1f} min"


def cost_table(rows: Sequence[dict], rate: float, cores: Sequence[int] = (2, 64),
               measured_rate: float | None = None) -> list[str]:
    """Markdown lines: one row per priced job (kind, N, tasks, cell-steps, core-hours at ``rate``,
    the span on each of ``cores``, the budget); with ``measured_rate`` (cell-steps/s per core,
    measured on a run) a second core-hours column at that rate."""
    extra = f" core-hours at {measured_rate:.3g} (measured) |" if measured_rate else ""
    out = [f"| job | kind | N | tasks | cell-steps | core-hours at {rate:.3g} |{extra} "
           f"{' | '.join(f'span on {k} cores' for k in cores)} | budget (ceiling) |",
           "|---|---|---|---|---|---|" + ("---|" if extra else "") + "---|" * len(cores) + "---|"]
    for c in rows:
        meas = f" {c['cell_steps'] / measured_rate / 3600:.2f} |" if extra else ""
        out.append(f"| `{Path(c['job']).name}` | {c['kind']} | {c['N']} | {c['tasks']} | {c['cell_steps']:.3g} | "
                   f"{c['cpu_s'] / 3600:.2f} |{meas} {' | '.join(_h(span_s(c, k)) for k in cores)} | {_h(c['budget_cpu_s'])} |")
    cells = sum(c["cell_steps"] for c in rows)
    meas = f" {cells / measured_rate / 3600:.2f} |" if extra else ""
    out.append(f"| all | | | {sum(c['tasks'] for c in rows)} | {cells:.3g} | {sum(c['cpu_s'] for c in rows) / 3600:.2f} |{meas} "
               + " | ".join(_h(sum(span_s(c, k) for c in rows)) for k in cores) + " | |")
    return out
