"""Comparison report: SPV simulation measurements against the theory (Markdown + PNG figures).

Input: `summary_rows`, a list of plain dicts. Each has an optional "kind" (default "state"):

* kind "state" — one simulated state point:
  p0, J, N, phi, phi_err, chi, d_self, q   (required; chi is the phi susceptibility)
  optional: d_self_err, q_err; for J = 0 solid points also msd_plateau, msd_plateau_err (the
  plateau of the time-averaged MSD between stationary times) and/or v2, v2_err (mean-square cell
  speed), from which mu k of the cage is estimated.
* kind "p_c" — a measured solid/liquid transition point from a p0 scan at fixed J:
  J, p0, p0_err.
* kind "J_c" — a measured solid/liquid transition point from a J scan at fixed p0 (flocking
  solid -> flocking liquid): p0, J, J_err.
* kind "J_flock" — a measured flocking transition (peak of chi): p0, J, J_err; optional
  tau_cage, tau_cage_err (cage lifetime at J = 0 at this p0), used for the liquid prediction.

State rows may carry ``solid``/``flocking``/``phase`` from the analysis
(:func:`analysis.phases.classify_point`, the one classification); rows without them are
classified here by the same function. Rows may carry ``Dr`` (several values: J_flock is also
compared with D_r across them).

Units: length sqrt(A0), time 1/(mu K_A A0). Keyword parameters: v0, Dr, mu, p0_star, kappa, d
(defaults theory.compare.PAPER; p0* = theory.compare.P0_STAR) and a (cell size for
tau_free = a/v0, default 1); J_min_fit (only transition points with J >= J_min_fit enter the k
fits, since p_c(J) is derived for J >> Dr; default 2 Dr).

k is computed in ONE place, :func:`fit_k`: the weighted mean of the fits to p_c(J >= J_min) and
J_c(p0), each with its error scaled by √(χ²/dof) when χ²/dof > 1; every document quotes
``fits["k"]``.

Output: out_dir/theory_report.md, out_dir/phase_diagram.png, out_dir/Jc_collapse.png (when J_c
or p_c points exist). Returns a dict with the paths, the fits and the list of disagreements.
"""
from __future__ import annotations

import math
import os

import numpy as np
from spvmpi.theory import compare, results

from spvmpi._format import fmt


def _split(rows):
    kinds = {"state": [], "p_c": [], "J_c": [], "J_flock": []}
    for r in rows:
        kind = r.get("kind", "state")
        if kind not in kinds:
            raise ValueError(f"unknown row kind {kind!r}")
        kinds[kind].append(r)
    return kinds


def _arr(rows, key, default=np.nan):
    return np.array([float(r.get(key, default)) for r in rows], dtype=float)


def _fmt(x, e=None, digits=3):
    return fmt(x, e, digits=digits)


def _z(z) -> str:
    return "—" if not math.isfinite(z) else f"{z:+.1f}"


def _fit_row(name, f, n):
    note = f" (error × {f.scale:.2g} = √(χ²/dof))" if f.scaled else ""
    return (f"| {name} | {_fmt(f.k, f.k_err_scaled)}{note} | {f.chi2_dof:.2f} | {f.p_value:.3g} | "
            f"{n} |")


def fit_k(pc, jc, model, J_min) -> dict:
    """THE fitted cage stiffness k and the fits behind it (see the module docstring).

    Returns dict with ``k_from_pc`` / ``k_from_Jc`` (:class:`theory.compare.Fit`, when >= 2
    points), ``k`` = (value, error) or absent, and ``lines`` (table rows)."""
    out: dict = {"lines": []}
    pc_fit = [r for r in pc if r["J"] >= J_min]
    jc_fit = [r for r in jc if r["J"] >= J_min]
    if len(pc_fit) >= 2:
        f = compare.fit_k_from_pc(_arr(pc_fit, "J"), _arr(pc_fit, "p0"), _arr(pc_fit, "p0_err"), **model)
        out["k_from_pc"] = f
        out["lines"].append(_fit_row("k from p_c(J)", f, len(pc_fit)))
    if len(jc_fit) >= 2:
        f = compare.fit_k_from_Jc(_arr(jc_fit, "p0"), _arr(jc_fit, "J"), _arr(jc_fit, "J_err"), **model)
        out["k_from_Jc"] = f
        out["lines"].append(_fit_row("k from J_c(p0)", f, len(jc_fit)))
    ks = [(f.k, f.k_err_scaled) for n_, f in out.items() if n_.startswith("k_from") and f.k_err > 0]
    if ks:
        w = np.array([1 / e**2 for _, e in ks])
        out["k"] = (float(np.sum(w * np.array([k_ for k_, _ in ks])) / w.sum()),
                    float(1 / math.sqrt(w.sum())))
        out["lines"].append(f"| **k** (weighted mean of the above, scaled errors) | "
                            f"{_fmt(*out['k'])} | | | |")
    return out


def _fit_disagreements(fits) -> list:
    return [f"{name}: the derived line does not fit the measured points (chi2/dof = "
            f"{f.chi2_dof:.2f}, p = {f.p_value:.2g}); its error is scaled by {f.scale:.2g}."
            for name, f in fits.items() if name.startswith("k_from") and f.dof > 0 and f.p_value < 0.01]


def _collapse(jc, model, J_min) -> tuple[list, list, dict]:
    """J_c (p0* − p0) = const with p0* fitted (and at the chosen p0*)."""
    jc_fit = [r for r in jc if r["J"] >= J_min]
    if len(jc_fit) < 3:
        return ([f"| J_c (p0* − p0) collapse | needs >= 3 J_c(p0) points with J >= {J_min:g} "
                 f"(have {len(jc_fit)}) | | | |"], [], {})
    x, y, e = _arr(jc_fit, "p0"), _arr(jc_fit, "J"), _arr(jc_fit, "J_err")
    free = compare.fit_k_from_Jc(x, y, e, fit_p0_star=True, **model)
    p0s, p0s_err = free.extra["p0_star"]
    col = compare.Jc_collapse(x, y, e, **{**model, "p0_star": p0s})
    col.update(p0_star=p0s, p0_star_err=p0s_err * free.scale, fit=free, p0=x)
    lines = [f"| fitted p0* (J_c = C/(p0* − p0)) | {_fmt(p0s, p0s_err * free.scale, 4)} | "
             f"{free.chi2_dof:.2f} | {free.p_value:.3g} | {len(jc_fit)} |",
             f"| J_c (p0* − p0) at fitted p0* | {_fmt(col['mean'], col['mean_err'])} | "
             f"{col['chi2'] / max(col['dof'], 1):.2f} | {col['p_value']:.3g} | {len(jc_fit)} |"]
    dis = ([f"J_c (p0* - p0) is not constant even with p0* fitted (p = {col['p_value']:.2g})."]
           if col["dof"] > 0 and col["p_value"] < 0.01 else [])
    return lines, dis, col


def _mu_k_cage(st, p) -> list:
    """μk of the J = 0 solid from the MSD plateau and from ⟨|v|²⟩ (tethered-cell inversion)."""
    cage = []
    for r in st:
        if r["J"] != 0 or not r["solid"]:
            continue
        if _ok(r.get("msd_plateau")):
            val, err = compare.mu_k_from_msd_plateau(r["msd_plateau"], r.get("msd_plateau_err", 0.0),
                                                     "stationary", p["v0"], p["Dr"], p["mu"])
            cage.append(("MSD plateau", r["p0"], val, err))
        if _ok(r.get("v2")):
            val, err = compare.mu_k_from_mean_square_speed(r["v2"], r.get("v2_err", 0.0),
                                                           p["v0"], p["Dr"], p["mu"])
            cage.append(("<v^2>", r["p0"], val, err))
    return cage


def _ok(x) -> bool:
    return x is not None and isinstance(x, (int, float, np.floating)) and math.isfinite(x)


def _cage_section(cage, fits, p) -> tuple[list, list]:
    lines, dis = [], []
    if not cage:
        lines.append("| μk at J = 0 (cage) | no J = 0 solid with an MSD plateau or mean-square speed | | | |")
    for how, p0v, val, err in cage:
        lines.append(f"| mu k at J=0, p0={p0v:g} ({how}) | {_fmt(val, err)} | | | 1 |")
        if "k" in fits:
            z = compare.deviation(val, err, p["mu"] * fits["k"][0], p["mu"] * fits["k"][1])
            if abs(z) > 3:
                dis.append(f"mu k from the J=0 cage ({how}, p0={p0v:g}) = {val:.3g} ± {err:.2g} differs "
                           f"from the phase-diagram fit mu k = {p['mu'] * fits['k'][0]:.3g} by {z:.1f} "
                           "sigma: the tethered-cell picture does not describe both with one cage stiffness.")
    return lines, dis


def _ratio_section(pc, col, cage, p) -> tuple[list, list]:
    """R = [p0* − p_c(0)]/[J_c (p0* − p0)] against μk/(D_r(μk + D_r)) (needs neither d nor κ)."""
    pc0 = [r for r in pc if r["J"] == 0]
    if not (col and pc0 and cage):
        missing = [n for n, have in (("the J_c collapse", col), ("p_c(J=0)", pc0),
                                     ("μk of the J = 0 cage", cage)) if not have]
        return [f"| R = [p0* − p_c(0)]/[J_c(p0* − p0)] | needs {', '.join(missing)} | | | |"], []
    R, R_err = compare.ratio_R(col["p0_star"], col["p0_star_err"], pc0[0]["p0"], pc0[0]["p0_err"],
                               col["mean"], col["mean_err"])
    w = np.array([1 / e**2 for *_, e in cage])
    mk = float(np.sum(w * np.array([v for *_, v, _ in cage])) / w.sum())
    mk_err = float(1 / math.sqrt(w.sum()))
    Rt, Rt_err = compare.ratio_R_theory(mk, mk_err, **{k_: p[k_] for k_ in ("v0", "Dr", "mu", "kappa", "d")})
    z = compare.deviation(R, R_err, Rt, Rt_err)
    line = (f"| R = [p0* − p_c(0)]/[J_c(p0* − p0)] (fitted p0*) | {_fmt(R, R_err)}; theory "
            f"μk/(D_r(μk + D_r)) = {_fmt(Rt, Rt_err)} at μk = {_fmt(mk, mk_err)} (cage) | | z = {_z(z)} | |")
    dis = [f"R = {R:.3g} ± {R_err:.2g} against the theory's {Rt:.3g} ± {Rt_err:.2g} ({z:+.1f} sigma)."] \
        if abs(z) > 3 else []
    return [line], dis


def _classified(st, p):
    """Solid and flocking flags of each state row: the analysis's, or classify_point's."""
    from .phases import classify_point

    for r in st:
        if r.get("solid") is None or r.get("flocking") is None:
            c = classify_point(r.get("d_self"), r.get("q"), r.get("phi"), int(r.get("N", 100)), r["J"])
            r.setdefault("solid", c["solid"])
            r.setdefault("flocking", c["flocking"])
    return st


def write_report(summary_rows, out_dir, **params) -> dict:
    """Write the theory-vs-simulation report; see the module docstring for the input format."""
    p = {**compare.PAPER, "a": 1.0, **params}
    J_min = p.pop("J_min_fit", 2 * p["Dr"])
    a = p.pop("a")
    model = {key: p[key] for key in ("v0", "Dr", "mu", "p0_star", "kappa", "d")}
    os.makedirs(out_dir, exist_ok=True)
    kinds = _split(summary_rows)
    st, pc, jc, jf = _classified(kinds["state"], p), kinds["p_c"], kinds["J_c"], kinds["J_flock"]
    lines = ["# Theory against simulation", "",
             "Generated by `analysis.comparison.write_report` from the rows of the analysis. Theory: "
             "`theory.results` (derived; see docs/THEORY.md). Units: length sqrt(A0), time 1/(mu K_A A0).", "",
             "Parameters and conventions: " + ", ".join(f"{k_}={v}" for k_, v in model.items())
             + f", a={a} (tau_free = a/v0 ± {compare.TAU_FREE_REL_ERR:.0%}); k fits use transition "
             f"points with J >= {J_min:g}; fit errors are scaled by √(χ²/dof) when χ²/dof > 1.", ""]
    lines += ["## Fitted parameters", "", "| quantity | value | chi2/dof | p-value | points |",
              "| --- | --- | --- | --- | --- |"]
    fits = fit_k(pc, jc, model, J_min)
    lines += fits.pop("lines")
    disagreements = _fit_disagreements(fits)
    col_lines, col_dis, col = _collapse(jc, model, J_min)
    fits["Jc_collapse"] = col
    cage = _mu_k_cage(st, p)
    fits["mu_k_cage"] = cage
    for part in ((col_lines, col_dis), _cage_section(cage, fits, p), _ratio_section(pc, col, cage, p)):
        lines += part[0]
        disagreements += part[1]
    lines.append("")
    t_lines, t_dis = _theory_table(pc, jc, jf, fits, model, p, a, J_min)
    lines += t_lines
    disagreements += t_dis
    v_lines, v_dis = _validity(pc, jc, fits, model, p, J_min)
    lines += v_lines
    disagreements += v_dis
    paths = _figures(st, pc, jc, jf, fits, model, p, out_dir)
    lines += ["## Figures", "", "![phase diagram](phase_diagram.png)", ""]
    if "Jc_collapse" in paths:
        lines += ["![J_c collapse](Jc_collapse.png)", ""]
    lines += ["## Where simulation and theory disagree", ""]
    if disagreements:
        lines += [f"- {d_}" for d_ in disagreements]
    else:
        lines.append("- No disagreement beyond 3 standard errors (and no fit with p < 0.01) was "
                     "found among the supplied points.")
    if not (pc or jc):
        lines.append("- No transition points were supplied: k could not be fitted.")
    md_path = os.path.join(out_dir, "theory_report.md")
    with open(md_path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    paths["markdown"] = md_path
    return {"paths": paths, "fits": fits, "disagreements": disagreements}


def _theory_table(pc, jc, jf, fits, model, p, a, J_min) -> tuple[list, list]:
    lines = ["## Theory against simulation", "",
             "z = (measured - theory)/(combined standard error); theory uses the fitted k.", "",
             "| observable | at | measured | theory | z |", "| --- | --- | --- | --- | --- |"]
    dis: list = []
    if "k" in fits:
        a_, b_ = _transition_rows(pc, jc, fits["k"][0], model, J_min)
        lines += a_
        dis += b_
    a_, b_ = _J_flock_rows(jf, p, a)
    lines += a_ + [""]
    return lines, dis + b_


def _transition_rows(pc, jc, k_best, model, J_min) -> tuple[list, list]:
    lines, dis = [], []
    pcJ, JcR = results.get("transitions.pc_flocking"), results.get("transitions.Jc")
    pc0 = results.get("transitions.pc_isotropic")
    for r in pc:
        if r["J"] == 0:
            pred = float(pc0.numeric(k=k_best, **_kw(pc0, model)))
            tag = " (J = 0: p0* - T_eff^s)"
        else:
            pred = float(pcJ.numeric(J=r["J"], k=k_best, **_kw(pcJ, model)))
            tag = "" if r["J"] >= J_min else " (J < J_min: outside J >> Dr)"
        z = compare.deviation(r["p0"], r["p0_err"], pred)
        lines.append(f"| p_c{tag} | J = {r['J']:.3g} | {_fmt(r['p0'], r['p0_err'])} | {pred:.3g} | {z:+.1f} |")
        if abs(z) > 3 and (r["J"] >= J_min or r["J"] == 0):
            dis.append(f"p_c at J={r['J']:g}: measured {r['p0']:.3g}, theory {pred:.3g} ({z:+.1f} sigma).")
    for r in jc:
        pred = float(JcR.numeric(p0=r["p0"], k=k_best, **_kw(JcR, model)))
        z = compare.deviation(r["J"], r["J_err"], pred)
        lines.append(f"| J_c | p0 = {r['p0']:.3g} | {_fmt(r['J'], r['J_err'])} | {pred:.3g} | {z:+.1f} |")
        if abs(z) > 3 and r["J"] >= J_min:
            dis.append(f"J_c at p0={r['p0']:g}: measured {r['J']:.3g}, theory {pred:.3g} ({z:+.1f} sigma).")
    return lines, dis


def _J_flock_rows(jf, p, a) -> tuple[list, list]:
    """J_flock against D_r in the solid, 1/τ*_cage + D_r in the liquid, and against D_r across
    the D_r values a run holds."""
    lines, dis = [], []
    for r in jf:
        Dr = r.get("Dr", p["Dr"])
        if r["p0"] < p["p0_star"] and "tau_cage" not in r:
            d_ = compare.J_flock_solid_deviation(r["J"], r["J_err"], Dr)
            pred, pred_err, z, label, near = d_["predicted"], 0.0, d_["z"], "J_flock (solid, = Dr)", False
        elif "tau_cage" in r:
            d_ = compare.J_flock_liquid_deviation(r["J"], r["J_err"], r["tau_cage"],
                                                  r.get("tau_cage_err", 0.0), p["v0"], Dr, a)
            pred, pred_err, z = float(d_["predicted"]), float(d_["predicted_err"]), float(d_["z"])
            label, near = "J_flock (1/tau*_cage + Dr)", bool(d_["near_divergence"]) and bool(d_["valid"])
        else:
            lines.append(f"| J_flock | p0 = {r['p0']:.3g} | {_fmt(r['J'], r['J_err'])} | needs tau_cage | — |")
            continue
        lines.append(f"| {label} | p0 = {r['p0']:.3g}, D_r = {Dr:g} | {_fmt(r['J'], r['J_err'])} | "
                     f"{_fmt(pred, pred_err if pred_err else None)} | {_z(z)} |")
        if math.isfinite(z) and abs(z) > 3:
            dis.append(f"{label} at p0={r['p0']:g}: measured {r['J']:.3g} ± {r['J_err']:.2g}, theory "
                       f"{pred:.3g} ({z:+.1f} sigma).")
        elif near:
            dis.append(f"{label} at p0={r['p0']:g}: tau_cage = {r['tau_cage']:.3g} is within two errors "
                       "of tau_free = a/v0, where 1/(tau_cage - tau_free) diverges: undetermined.")
        elif not math.isfinite(z):
            dis.append(f"{label} at p0={r['p0']:g}: tau_cage <= a/v0, so tau*_cage <= 0 and the "
                       "prediction is undefined.")
    solid = [r for r in jf if r["p0"] < p["p0_star"] and "tau_cage" not in r]
    Drs = sorted({r.get("Dr", p["Dr"]) for r in solid})
    if len(Drs) >= 2:
        x, y, e = (np.array([r.get("Dr", p["Dr"]) for r in solid]), _arr(solid, "J"), _arr(solid, "J_err"))
        w = 1 / e**2
        slope = float(np.sum(w * x * y) / np.sum(w * x * x))
        slope_err = float(1 / math.sqrt(np.sum(w * x * x)))
        z = compare.deviation(slope, slope_err, 1.0)
        lines.append(f"| J_flock/D_r in the solid (fit through 0) | D_r = {', '.join(f'{d:g}' for d in Drs)} | "
                     f"{_fmt(slope, slope_err)} | 1 | {z:+.1f} |")
        if abs(z) > 3:
            dis.append(f"J_flock in the solid does not scale as D_r: slope {slope:.3g} ± {slope_err:.2g}.")
    else:
        lines.append(f"| J_flock against D_r | needs >= 2 D_r values (this run: D_r = "
                     f"{', '.join(f'{d:g}' for d in Drs) or '—'}) | | | |")
    return lines, dis


def _validity(pc, jc, fits, model, p, J_min) -> tuple[list, list]:
    """<θ²> and the reduction parameter of the flocking-solid theory at the fitted k."""
    if "k" not in fits:
        return [], []
    k_best = fits["k"][0]
    th2 = results.get("flocking.theta2_deep")
    red = results.get("flocking.reduction_parameter")
    lines = ["## Validity of the flocking-solid theory at the fitted k", "",
             "| J | <theta^2> (linear, vbar = v0) | reduction parameter 4J/(mu k) |", "| --- | --- | --- |"]
    bad = []
    for Jv in sorted({r["J"] for r in pc + jc if r["J"] >= J_min}):
        t2 = float(th2.numeric(J=Jv, k=k_best, **_kw(th2, model)))
        rp = float(red.numeric(J=Jv, k=k_best, vbar=p["v0"], **_kw(red, model)))
        lines.append(f"| {Jv:.3g} | {t2:.3g} | {rp:.3g} |")
        if t2 > 0.3:
            bad.append((Jv, t2))
    lines.append("")
    if not bad:
        return lines, []
    return lines, [
        f"The linearisation behind T_eff^f, p_c(J) and J_c is not controlled at the fitted k for "
        f"J = {bad[0][0]:.3g} ... {bad[-1][0]:.3g}: <theta^2> = Dr/J + Dr/(mu k) = {bad[-1][1]:.2f} ... "
        f"{bad[0][1]:.2f} is not << 1 (it cannot drop below Dr/(mu k) = {p['Dr'] / (p['mu'] * k_best):.2f}); "
        "an agreement of the lines with the data is then a fit, not a controlled prediction."]


def _figures(st, pc, jc, jf, fits, model, p, out_dir) -> dict:
    from matplotlib.figure import Figure

    from .figures import draw_phase_points, legend_outside, phase_name, title_of

    JcR = results.get("transitions.Jc")
    k_best = fits["k"][0] if "k" in fits else None
    fig = Figure(figsize=(8.4, 4.8))
    ax = fig.subplots()
    if st:
        draw_phase_points(ax, _arr(st, "p0"), _arr(st, "J"),
                          [phase_name(bool(r["solid"]), bool(r["flocking"])) for r in st],
                          s=18, alpha=0.5)
    if pc:
        ax.errorbar(_arr(pc, "p0"), _arr(pc, "J"), xerr=_arr(pc, "p0_err"), fmt="o", color="red",
                    label="measured p_c")
    if jc:
        ax.errorbar(_arr(jc, "p0"), _arr(jc, "J"), yerr=_arr(jc, "J_err"), fmt="D", color="darkred",
                    label="measured J_c")
    if jf:
        ax.errorbar(_arr(jf, "p0"), _arr(jf, "J"), yerr=_arr(jf, "J_err"), fmt="o", color="green",
                    label="measured J_flock")
    if k_best is not None:
        p0_line = np.linspace(2.9, p["p0_star"] - 0.02, 200)
        Jline = JcR.numeric(p0=p0_line, k=k_best, **_kw(JcR, model))
        ax.plot(p0_line, Jline, "b--", label=f"theory J_c(p0), k = {k_best:.3g}")
        kl, kh = k_best - fits["k"][1], k_best + fits["k"][1]
        if kl > 0:
            ax.fill_between(p0_line, JcR.numeric(p0=p0_line, k=kh, **_kw(JcR, model)),
                            JcR.numeric(p0=p0_line, k=kl, **_kw(JcR, model)), color="b", alpha=0.15)
        pc0 = results.get("transitions.pc_isotropic")
        ax.plot([float(pc0.numeric(k=k_best, **_kw(pc0, model)))], [0.0], "b*", ms=12,
                label="theory p_c(J=0)")
    ax.hlines(p["Dr"], 2.9, p["p0_star"], colors="k", linestyles=":", label="theory J_flock = Dr")
    Ns = sorted({int(r["N"]) for r in st + pc + jc + jf if r.get("N") is not None})
    ax.set_xlabel("$p_0$")
    ax.set_ylabel(r"$J$ [$\mu K_A A_0$]")
    ax.set_ylim(0, max(8.0, *(_arr(st, "J") if st else [0.0])))
    ax.set_title(title_of("phase diagram against theory", N=", ".join(map(str, Ns)) or None,
                          D_r=p["Dr"]))
    legend_outside(ax, fontsize=7)
    pd_path = os.path.join(out_dir, "phase_diagram.png")
    fig.savefig(pd_path, dpi=120, bbox_inches="tight", metadata={"Software": None})
    paths = {"phase_diagram": pd_path}
    if fits.get("Jc_collapse"):
        col = fits["Jc_collapse"]
        fig = Figure(figsize=(5, 3.5), layout="constrained")
        ax = fig.subplots()
        ax.errorbar(col["p0"], col["values"], yerr=col["errors"], fmt="o", label="measured")
        ax.axhline(col["mean"], color="k", ls="--", label="weighted mean")
        ax.set_xlabel("$p_0$")
        ax.set_ylabel(f"$J_c\\,(p_0^* - p_0)$, $p_0^*$ = {col['p0_star']:.3f} (fitted)")
        ax.set_title(title_of("collapse of J_c", N=", ".join(map(str, Ns)) or None))
        legend_outside(ax)
        paths["Jc_collapse"] = os.path.join(out_dir, "Jc_collapse.png")
        fig.savefig(paths["Jc_collapse"], dpi=120, bbox_inches="tight", metadata={"Software": None})

    return paths


def _kw(result, model):
    """The model parameters a Result's numeric function accepts."""
    names = set(result.argument_names)
    return {k_: v for k_, v in model.items() if k_ in names}
