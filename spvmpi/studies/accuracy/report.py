"""The accuracy report (Markdown) and its figure, written from the results of one run.

Each section is one function returning its lines; the numbers and verdicts come from the run
(see :mod:`spvmpi.studies.accuracy.findings`), the fixed text states the method.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from spvmpi._format import fmt, pm
from spvmpi.studies.accuracy.config import OBSERVABLES, ORDER_TOLERANCE, expected_order
from spvmpi.studies.accuracy.figure import make_figure, wall_per_time_unit
from spvmpi.studies.accuracy.findings import spv_findings
from spvmpi.studies.accuracy.fits import dt_for_tolerance, exact_case_orders


def _header(cfg, res, command, runtime, figname):
    return [
        "# Accuracy of the step schemes: error against dt and against run time\n",
        f"Produced by `{command}` (spvmpi {res['version']}, {res['date']}, {cfg.jobs} worker "
        f"processes, total {runtime:.0f} s, load average at start {res['load']:.1f} on "
        f"{os.cpu_count()} cores: the machine is shared, so wall times compare schemes within this "
        "run only). Units: length √A0, time 1/(μ K_A A0). Package: `spvmpi/studies/accuracy/` (its "
        "docstring has every formula).\n",
        f"![error against dt and wall time](figures/{figname})\n",
        "Top row: exact cases, |error| against dt (dotted: the scheme's own exact expectation for "
        "the free particle). Other rows: SPV observables, relative |bias| against wall time per "
        "unit of simulated time, dashed line 1 %.\n"]


def _exact_summary_rows(cfg, case):
    L = []
    orders = exact_case_orders(case, cfg.schemes)
    for s in cfg.schemes:
        o, C, n = orders[s]
        exp = expected_order(case["name"], s)
        if exp is None:
            maxerr = max(abs(r["error"]) for r in case["rows"] if r["scheme"] == s)
            L.append(f"| {case['name']} | {s} | exact (max error {maxerr:.1e}) | exact | — | any |")
        else:
            dt1 = dt_for_tolerance(o, C, 0.01 * abs(case["exact"]))
            L.append(f"| {case['name']} | {s} | {fmt(o)} | {fmt(exp)} | {n} | {fmt(dt1)} |")
    return L


def _spv_summary_rows(cfg, case):
    L = []
    for obs, label in OBSERVABLES:
        for s in cfg.schemes:
            d = case["observables"][obs]["schemes"][s]
            dt1 = d["dt_1pct"]
            dt1s = f"{fmt(dt1)} ({d['dt_1pct_how']})" if np.isfinite(dt1) else d["dt_1pct_how"]
            ordr = fmt(d["order"]) if np.isfinite(d["order"]) else f"not resolved ({d['npts']} pts > 2σ)"
            L.append(f"| SPV {case['name']} {label} | {s} | {ordr} | {fmt(expected_order('spv', s))} | "
                     f"{d['npts']} | {dt1s} |")
    return L


def _summary(cfg, res):
    L = ["## Summary\n",
         "| case | scheme | measured weak order | expected | points used | dt for 1 % error |",
         "| --- | --- | --- | --- | --- | --- |"]
    for case in (res["alignment"], res["tethered"]):
        L += _exact_summary_rows(cfg, case)
    for case in res["spv"]:
        L += _spv_summary_rows(cfg, case)
    L += ["", f"Order tolerance used by the tests: ±{ORDER_TOLERANCE}. The weak order is the slope "
          "of log|error| on log dt over the points whose error exceeds twice its statistical error "
          "(for SPV: twice the statistical error of the value and of the reference, combined); "
          "'dt for 1 %' comes from that power law, or, with one resolved point, from the expected "
          "order through it.\n",
          "### Which scheme reaches a given error fastest\n", *res["fastest"], "",
          "### Is the paper's dt = 0.01 good enough at J = 8 (J·dt = 0.08)?\n", *res["j8_text"], "",
          "### What the SPV rows mean for a user\n", *spv_findings(cfg, res["spv"]), ""]
    return L


def _monotone_text(stiff):
    by = {}
    for r in stiff:
        by.setdefault(r["scheme"], []).append(r)
    parts = []
    for s, rows in by.items():
        jdts = ", ".join(f"{r['jdt']:g}" for r in rows if r["monotone"]) or "none"
        parts.append(f"{s} at J·dt = {jdts}")
    return "In this run |ψ| decays monotonically for " + "; ".join(parts) + "."


def _alignment_section(res):
    a = res["alignment"]
    L = [f"### A1 {a['label']}\n",
         f"Exact ψ(t) = {a['exact']:.10f}. The engine cannot freeze φ; the reduced model is stepped "
         "with the engine's own `kinematics.polarity_step` (euler, exact_align) and the engine's Heun "
         "predictor/corrector formulas.\n",
         "| scheme | dt | ψ(t) | error | wall (s) |", "| --- | --- | --- | --- | --- |"]
    L += [f"| {r['scheme']} | {r['dt']:g} | {r['value']:.8f} | {r['error']:.3e} | {r['wall']:.1e} |"
          for r in a["rows"]]
    L += ["", "Stiff alignment, reduced model, J = 1, ψ0 = 1, 12 steps: does |ψ| decay monotonically?\n",
          "| J·dt | scheme | monotone decay | final |ψ| | exact |ψ| |", "| --- | --- | --- | --- | --- |"]
    L += [f"| {r['jdt']:g} | {r['scheme']} | {'yes' if r['monotone'] else '**no**'} | "
          f"{r['final']:.3g} | {r['exact']:.3g} |" for r in res["stiff_demo"]]
    L += ["", "Explicit Euler multiplies a small misalignment by (1 − J dt) per step, so it overshoots "
          "(alternating sign) for J·dt > 1 and grows for J·dt > 2; `exact_align` multiplies it by "
          f"e^(−J dt) < 1 for every J·dt. {_monotone_text(res['stiff_demo'])}\n"]
    return L


def _tethered_section(te):
    L = [f"### A2 {te['label']}\n",
         f"Exact ⟨δr²⟩(t) = {te['exact']:.6f} (stationary v0²/(μk(μk + D_r)) = {te['stationary']:.6f}; "
         f"the SI's printed MSD(t) tends to {te['si_printed']:.6f} instead, so that printed expression "
         "is inconsistent with its own limit). Errors are measured with common random numbers "
         f"against the same scheme at dt = {te['dt_fine']:.3g}, the smallest dt / {te['fine_factor']} "
         f"(for a first-order scheme its own bias is 1/{te['fine_factor']} of the bias at the smallest "
         "dt); the fine runs against the exact value:\n"]
    for s, fr in te["fine"].items():
        z = (fr["value"] - te["exact"]) / fr["sigma"]
        L.append(f"- {s} at dt = {te['dt_fine']:.3g}: {pm(fr['value'], fr['sigma'])} ({z:+.1f} σ from exact)")
    L += ["", "| scheme | dt | ⟨δr²⟩ | bias (CRN) | wall (s) |", "| --- | --- | --- | --- | --- |"]
    L += [f"| {r['scheme']} | {r['dt']:g} | {pm(r['value'], r['sigma_value'])} | "
          f"{pm(r['error'], r['sigma'])} | {r['wall']:.2f} |" for r in te["rows"]]
    return L + [""]


def _free_section(fr):
    worst = max(abs(r["scheme_bias"]) / r["sigma"] for r in fr["rows"])
    L = [f"### A3 {fr['label']}\n",
         f"Exact MSD = {fr['exact']:.5f}. 'scheme bias' is the exact expectation of the discrete scheme "
         "minus the exact MSD (θ is sampled exactly, so Euler is the midpoint rule of the double "
         f"integral: O(dt²)); in this run it is at most {worst:.2g} times the statistical error, so this "
         "case checks that the engine implements the scheme without bias (engine − exact within 3σ + "
         "scheme bias), not the order.\n",
         "| scheme | dt | engine MSD | engine − exact | (σ) | scheme bias | wall (s) |",
         "| --- | --- | --- | --- | --- | --- | --- |"]
    L += [f"| {r['scheme']} | {r['dt']:g} | {r['value']:.4f} | {r['error']:+.4f} | {r['sigma']:.4f} | "
          f"{r['scheme_bias']:+.2e} | {r['wall']:.2f} |" for r in fr["rows"]]
    return L + [""]


def _spv_case_section(cfg, case):
    L = [f"### {case['name']}: p0 = {case['p0']:g}, J = {case['J']:g}\n"]
    for obs, label in OBSERVABLES:
        o = case["observables"][obs]
        L += [f"**{label}**: reference (dt → 0) = {pm(o['ref'], o['ref_sigma'])}\n",
              "| scheme | dt | value ± stat | bias | bias/ref | wall s per time unit |",
              "| --- | --- | --- | --- | --- | --- |"]
        for s in cfg.schemes:
            d = o["schemes"][s]
            L += [f"| {s} | {dt:g} | {pm(d['values'][k], d['sigmas'][k])} | {d['errors'][k]:+.2e} | "
                  f"{d['errors'][k] / o['ref']:+.2%} | {wall_per_time_unit(cfg, case, s, dt):.3g} |"
                  for k, dt in enumerate(cfg.spv_dts)]
        L.append("")
    tot = {s: sum(case["wall"][(s, dt)] for dt in cfg.spv_dts) for s in cfg.schemes}
    return L + ["Wall time of this case per scheme (all dts and replicas): "
                + ", ".join(f"{s} {v:.1f} s" for s, v in tot.items()) + ".\n"]


def _spv_section(cfg, res):
    L = ["## B. SPV observables (real engine)\n",
         f"N = {cfg.spv_cells}, v0 = 1, D_r = 0.5, K_P/(K_A A0) = 1; {cfg.spv_replicas} replicas, each "
         f"equilibrated for {cfg.spv_t_eq:g} time units (Euler, dt = 0.01) and then run for "
         f"{cfg.spv_t_prod:g} time units by every (scheme, dt) from that same state with the same seed. "
         f"MSD at lag τ = {cfg.msd_lag:g} in the centre-of-mass frame; D_self from the MSD between lags "
         f"{cfg.dself_lags[0]:g} and {cfg.dself_lags[1]:g} (D0 = v0²/(2 D_r) = 1); φ and q are time "
         f"averages sampled every {cfg.series_dt:g}. Reference = joint Richardson fit (shared dt → 0 "
         "limit). ± is the statistical error (replica scatter); the bias column is value − reference.\n"]
    for case in res["spv"]:
        L += _spv_case_section(cfg, case)
    return L


def write_report(cfg, results, out_dir: Path, command: str, runtime: float) -> Path:
    """Write ``out_dir``/ACCURACY.md and its figure under ``out_dir``/figures; returns the path."""
    out_dir = Path(out_dir)
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    figname = "accuracy_quick.png" if cfg.quick else "accuracy.png"
    exact_cases = [results["alignment"], results["tethered"], results["free"]]
    make_figure(cfg, exact_cases, results["spv"], out_dir / "figures" / figname)
    L = (_header(cfg, results, command, runtime, figname) + _summary(cfg, results)
         + ["## A. Cases with exact answers\n"] + _alignment_section(results)
         + _tethered_section(results["tethered"]) + _free_section(results["free"])
         + _spv_section(cfg, results))
    path = out_dir / "ACCURACY.md"
    path.write_text("\n".join(L) + "\n")
    return path
