"""Findings of the accuracy report, computed from the run that writes them.

Every statement with a number or a verdict is derived here from the results of this run; the
fixed text around them says how to read them (the method), not what they are.
"""
from __future__ import annotations

import math

import numpy as np

from spvmpi._format import pm
from spvmpi.studies.accuracy.config import OBSERVABLES


def fastest_text(cfg, spv):
    """For each SPV observable, the scheme that reaches a 1 % bias at the least wall time per
    unit of simulated time (cost ∝ wall per cell-step / dt), among the schemes whose bias was
    resolved."""
    lines = []
    for case in spv:
        for obs, label in OBSERVABLES:
            o = case["observables"][obs]
            cand = []
            for s in cfg.schemes:
                d = o["schemes"][s]
                dt1 = d["dt_1pct"]
                if not np.isfinite(dt1):
                    continue
                per_step = np.mean([case["wall"][(s, dt)] / case["cell_steps"][(s, dt)]
                                    for dt in cfg.spv_dts])
                cand.append((per_step * cfg.spv_cells / dt1, s, dt1))
            if not cand:
                lines.append(f"- {case['name']}, {label}: bias not resolved for any scheme "
                             "(statistical error too large to rank them)")
                continue
            cand.sort()
            txt = ", ".join(f"{s} {c:.3g} s (dt = {dt1:.3g}{', extrapolated' if dt1 > max(cfg.spv_dts) else ''})"
                            for c, s, dt1 in cand)
            lines.append(f"- {case['name']}, {label}: **{cand[0][1]}** — wall s per time unit at N = "
                         f"{cfg.spv_cells} for a 1 % bias: {txt}")
    return lines


def _alignment_alone(j8) -> str:
    return (f"- Alignment term alone (reduced model, exact answer): at J·dt = {j8['J'] * j8['dt']:g} Euler "
            f"relaxes a small misalignment at the rate −ln(1 − J dt)/dt = {j8['rate_euler']:.4f} instead of "
            f"J = {j8['J']:g} ({(j8['rate_euler'] / j8['J'] - 1):+.1%}); from ψ0 = {j8['psi0']:g}, "
            f"ψ(t={j8['t']:g}) = {j8['psi_euler']:.5f} (Euler), {j8['psi_heun']:.5f} (Heun), "
            f"{j8['psi_exact_align']:.5f} (exact_align) against exact {j8['psi_exact']:.5f}.")


def _phi_row(s, d, k, ref, sref) -> str:
    return (f"- φ at J = 8, dt = 0.01, {s}: {pm(d['values'][k], d['sigmas'][k])}, bias "
            f"{d['errors'][k]:+.2e} ({d['errors'][k] / ref:+.3%} of φ, "
            f"{d['errors'][k] / max(1 - ref, 1e-12):+.2%} of 1 − φ); reference {pm(ref, sref)}.")


def _phi_verdict(o, k, j8) -> str:
    """Whether the Euler bias on φ is below 1 %, and whether exact_align changes it."""
    ref, sref = o["ref"], o["ref_sigma"]
    e, a, h = (o["schemes"][s] for s in ("euler", "exact_align", "heun"))
    bound = (abs(e["errors"][k]) + 2 * math.hypot(e["sigmas"][k], sref)) / ref
    diff = e["values"][k] - a["values"][k]
    sdiff = math.hypot(e["sigmas"][k], a["sigmas"][k])
    jdt = j8["J"] * j8["dt"]
    if abs(diff) < 2 * sdiff:
        why = ("Euler and exact_align agree within error bars at dt = 0.01 "
               f"(difference {diff:+.1e} ± {sdiff:.1e}): the {j8['rate_euler'] / j8['J'] - 1:+.1%} error "
               f"of Euler's alignment rate is *not* the dominant error at J·dt = {jdt:g}; the rest comes "
               f"from the position update (Heun's bias at dt = 0.01: {h['errors'][k] / ref:+.2%} of φ).")
    else:
        why = (f"Euler and exact_align differ by {diff:+.1e} ± {sdiff:.1e} at dt = 0.01: the "
               "alignment-term error is visible; exact_align removes it at the same cost per step.")
    return (f"- Verdict for φ: {'yes, within 1 %' if bound < 0.01 else 'not shown to 1 %'} — the Euler "
            f"bias on φ at dt = 0.01 is {e['errors'][k] / ref:+.2%} of φ (|bias| < {bound:.2%} at 2σ). "
            + why + " For 1 % on φ at J = 8 use dt ≤ the 'dt for 1 %' of the flocking rows above.")


def j8_text(cfg, spv, j8):
    """Is the paper's dt = 0.01 good enough at J = 8: the alignment term alone (reduced model)
    and φ of the flocking SPV case, from this run."""
    lines = [_alignment_alone(j8)]
    fl = [c for c in spv if c["J"] == 8.0]
    if not fl:
        return lines + ["- (the J = 8 SPV case is not run in --quick mode)"]
    o = fl[0]["observables"]["phi"]
    k = cfg.spv_dts.index(0.01) if 0.01 in cfg.spv_dts else 0
    if 0.01 in cfg.spv_dts:
        lines += [_phi_row(s, o["schemes"][s], k, o["ref"], o["ref_sigma"]) for s in cfg.schemes]
    return lines + [_phi_verdict(o, k, j8)]


def _relative_bias(case, k, schemes):
    """{(observable label): {scheme: (bias/ref, σ/|ref|)}} at sweep index k."""
    out = {}
    for obs, label in OBSERVABLES:
        o = case["observables"][obs]
        out[label] = {s: (o["schemes"][s]["errors"][k] / o["ref"], o["schemes"][s]["sigmas"][k] / abs(o["ref"]))
                      for s in schemes}
    return out


def _classify(name, label, b, groups):
    """Sort one (case, observable) into the groups the findings name (Euler against Heun, and
    Euler's bias against 1 %, each at the stated multiple of σ)."""
    (be, se), (bh, sh) = b["euler"], b["heun"]
    tag = f"{name} {label}"
    if abs(be) > 3 * se and abs(bh) > 0.5 * abs(be):
        groups["common"].append(tag)
    if abs(be) > 3 * se and abs(bh) + 2 * sh < 0.5 * abs(be):
        groups["helps"].append(tag)
    if abs(be) - 2 * se > 0.01:
        groups["above"].append(tag)
    elif abs(be) + 2 * se < 0.01:
        groups["below"].append(tag)
    else:
        groups["open"].append(tag)


def _orders_below_one(spv, schemes):
    return [f"{c['name']} {o['label']} ({s} {o['schemes'][s]['order']:.2f})" for c in spv
            for o in c["observables"].values() for s in schemes
            if np.isfinite(o["schemes"][s]["order"]) and o["schemes"][s]["order"] < 1.0]


def _listed(items) -> str:
    return ", ".join(items) if items else "none in this run"


def spv_findings(cfg, spv):
    """Bias at the paper's dt = 0.01 for each observable and scheme, and what it implies, all
    computed from this run (a bias common to Euler and Heun cannot come from the order of the
    scheme)."""
    if 0.01 not in cfg.spv_dts:
        return ["- (dt = 0.01 is not in this sweep)"]
    k = cfg.spv_dts.index(0.01)
    rest = " | ".join(cfg.schemes[1:])
    lines = [f"| case | observable | {cfg.schemes[0]} bias at dt = 0.01 | {rest} |",
             "| --- | --- | " + " | ".join("---" for _ in cfg.schemes) + " |"]
    groups = {g: [] for g in ("common", "helps", "above", "below", "open")}
    for case in spv:
        for label, b in _relative_bias(case, k, cfg.schemes).items():
            lines.append(f"| {case['name']} | {label} | " + " | ".join(
                f"{b[s][0]:+.2%} ± {b[s][1]:.2%}" for s in cfg.schemes) + " |")
            _classify(case["name"], label, b, groups)
    lines += ["", _reading(cfg, spv, groups)]
    return lines


def _reading(cfg, spv, g) -> str:
    return (
        "(± = statistical error of the value only; the reference has its own, listed in section B.) "
        f"Heun's bias is at least half of Euler's (Euler's resolved at 3σ) for: {_listed(g['common'])}. "
        "Where that holds, the error cannot come from the order of the time integrator for smooth "
        "forces: a second-order scheme would have a much smaller one. A plausible source (a "
        "hypothesis, not tested here) is that the SPV forces are not smooth: the perimeter force is "
        "a sum of unit vectors along the Voronoi edges, whose derivative grows like 1/ℓ as an edge "
        "shrinks and which turn over through a T1 rearrangement (ℓ → 0), so a step near a T1 is "
        "locally stiff whatever the order of the scheme. Measured orders below 1 in this run: "
        f"{_listed(_orders_below_one(spv, cfg.schemes))}. At the paper's dt = 0.01 and N = "
        f"{cfg.spv_cells}, Euler's |bias| exceeds 1 % of the reference (at 2σ) for: "
        f"{_listed(g['above'])}; it is below 1 % (at 2σ) for: {_listed(g['below'])}; undecided: "
        f"{_listed(g['open'])}. Where it exceeds 1 %, quantitative dynamics needs a smaller dt (the "
        "'dt for 1 %' of the summary) or an extrapolation in dt. Heun's bias at dt = 0.01 is less "
        f"than half of Euler's (at 2σ) for: {_listed(g['helps'])}. The reference X0 assumes a smooth "
        "bias model (X0 + b dt + c dt²); where the measured order is below 1 it is itself uncertain "
        "by about the difference between the two smallest dts.")
