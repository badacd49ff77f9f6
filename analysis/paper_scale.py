"""The paper's claims at the paper's scale, from the adaptive runs of ``jobs/paper/`` (issue 15).

Two steps, so that the committed report can always be regenerated from committed data::

    python -m spvmpi.analysis.paper_scale reduce RUN [RUN ...] --out docs/reproduction/paper
    python -m spvmpi.analysis.paper_scale render docs/reproduction/paper

``reduce`` reads each run folder (a refine run of :mod:`spvmpi.ensemble.refine_run` or a plain
grid run) and writes ``OUT/reduced/<run>.json``: the job's settings, every (p0, J) point with
its replicas combined (:func:`analysis.stats.combine_replicas`) and its phase call
(:func:`analysis.phases.classify_point`), the refinement's report (``refine.json``: lines,
errors, stop states, per-round history) and the run's cost (tasks, cell-steps, summed task
times, the span from the first task's start to the last one's end). ``render`` writes
``OUT/REPORT.md``, ``OUT/claims.json``, ``OUT/theory/theory_report.md`` and the figures from
``OUT/reduced/`` alone (what ``tests/unit/test_analysis_paper_scale.py`` re-renders).

The claims (paper section in brackets) are found by what the runs hold, not by their names:
1. J_c = D_r in the solid, per N, and J_c → D_r with size [SI, finite-size effects];
2. J_c ∝ D_r (solid p0 = 3.1, N = 400), and J_c(liquid) > J_c(solid) at each D_r [SI,
   finite-size effects and flocking transition];
3. alignment promotes solidification: p_c rises with J [Flocking promotes solidification];
4. q ≈ 3.813 on the solid–liquid line [Methods];
5. φ_max → 1 in the solid and ≈ 0.8 in the liquid [SI];
6. gas-like above p0 ≈ 4.2: q → q_rand = 4.186 [Flocking requires slow rearrangements];
7. the cage stiffness k = 0.85 ± 0.03 fitted to the melting line [Eq. 4];
and two checks of the method: the time step's effect on the lines (dt = 0.01 against 0.005),
and independent runs (other seeds) of the same line agreeing within their errors.
z is (measured − expected)/(combined uncertainty); a verdict "agrees" means |z| ≤ 3.
Units: length √A0, time 1/(μ K_A A0), J and D_r in μ K_A A0.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from spvmpi.ensemble import jobspec

from .phases import Q_STAR, classify_point
from .reproduction import K_PAPER, Q_RANDOM, _k_claim, _verdict, _z, value_at_crossing
from .stats import MIN_SCATTER_REPLICAS, combine_replicas, z_threshold

QUANTITIES = ("phi", "chi", "q", "d_self")
_SOLID_P0 = 3.1      # the solid of the paper's onset study (Fig. S1)
_LIQUID_P0 = 3.7
_PAPER_GRID = (22, 32)  # J x p0 points of the paper's Fig. 3a (SI, "Model simulation details")


# --------------------------------------------------------------------------------------------
# reduce: run folder -> plain JSON
# --------------------------------------------------------------------------------------------
def _settings(job: dict, run_dir: Path) -> dict:
    spec = jobspec.from_canonical(job["spec"], str(run_dir))
    return {"N": spec.n_cells[0], "dt": spec.dt, "Dr": spec.grid["Dr"][0], "v0": spec.grid["v0"][0],
            "seed": spec.seed, "equilibration_steps": spec.equilibration_steps,
            "production_steps": spec.production_steps}


def reduce_run(run_dir) -> dict[str, Any]:
    """The reduced data of one run folder (see the module docstring)."""
    from spvmpi.ensemble import taskfile

    from .pipeline import AnalysisConfig, analyze_file

    run_dir = Path(run_dir)
    job = taskfile.read_job_json(run_dir)
    if not job or "spec" not in job:
        raise SystemExit(f"error: {run_dir} is not an spvmpi run folder (no readable job.json)")
    st = _settings(job, run_dir)
    cfg = AnalysisConfig(make_figures=False)
    by_point: dict[tuple[float, float], list[dict]] = defaultdict(list)
    cost = {"tasks": 0, "cell_steps": 0, "task_cpu_s": 0.0, "ranks": 1}
    starts, ends = [], []
    for path in taskfile.task_files(run_dir):
        res = analyze_file(path, cfg)
        if "error" in res:  # a failed or unreadable task: neither a replica nor a cost
            continue
        attrs = taskfile.read_attrs(path)
        by_point[(float(attrs["p0"]), float(attrs["J"]))].append({k: res["scalars"][k] for k in QUANTITIES
                                                                  if k in res["scalars"]})
        wall = float(attrs.get("wall_time_s", 0.0))
        cost["tasks"] += 1
        cost["cell_steps"] += int(attrs["n_cells"]) * (int(attrs["equilibration_steps"]) + int(attrs["production_steps"]))
        cost["task_cpu_s"] += wall
        cost["ranks"] = max(cost["ranks"], int(attrs.get("mpi_size", 1)))
        end = os.stat(path).st_mtime
        starts.append(end - wall)
        ends.append(end)
    cost["span_s"] = (max(ends) - min(starts)) if ends else 0.0
    points = []
    for (p0, J), reps in sorted(by_point.items()):
        pt: dict[str, Any] = {"p0": p0, "J": J, "n_replicas": len(reps)}
        for k in QUANTITIES:
            ests = [r[k] for r in reps if k in r]
            if ests:
                e = combine_replicas(ests)
                pt[k], pt[f"{k}_err"] = _num(e.value), _num(e.err)
        pt["solid"] = classify_point(pt.get("d_self"), pt.get("q"), pt.get("phi"), st["N"])["solid"]
        points.append(pt)
    out = {"run": run_dir.name, "settings": st, "points": points, "cost": cost}
    ref = run_dir / "refine.json"
    if ref.exists():
        rep = json.loads(ref.read_text())
        out["refine"] = {k: rep.get(k) for k in ("status", "rounds", "lines", "tasks", "cell_steps",
                                                 "task_cell_steps", "grid_equivalent_tasks", "ratio",
                                                 "grid_at_target_tasks", "ratio_at_target", "history")}
    return out


def _num(x) -> float | None:
    """A float for JSON: None for NaN or infinity."""
    return float(x) if x is not None and math.isfinite(x) else None


# --------------------------------------------------------------------------------------------
# render: the lines and points of all runs
# --------------------------------------------------------------------------------------------
def _lines(runs: dict) -> list[dict]:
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


def _select(lines, kind, fixed=None, **settings) -> list[dict]:
    return [ln for ln in lines if ln["kind"] == kind and (fixed is None or abs(ln["fixed"] - fixed) < 1e-9)
            and all(abs(ln[k] - v) < 1e-12 for k, v in settings.items())]


def _best(lines, key) -> dict[Any, dict]:
    """Per value of ``key`` the line with the smallest error."""
    out: dict[Any, dict] = {}
    for ln in lines:
        if ln[key] not in out or ln["err"] < out[ln[key]]["err"]:
            out[ln[key]] = ln
    return dict(sorted(out.items()))


def _row(claim, paper, where, measured, z, verdict=None, note="") -> dict:
    """One claim or check; ``note``: a measured fact that helps to read a disagreement."""
    row = {"claim": claim, "paper": paper, "where": where, "measured": measured, "z": z,
           "verdict": verdict or _verdict(z)}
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


def _fit_verdict(z: float, red: float, dof: int, what: str) -> str:
    """The verdict of a value from a fit: "inconclusive" when the fit itself fails (p < 0.01),
    since an error scaled by √(χ²/dof) then only measures the misfit."""
    from scipy import stats

    if dof > 0 and math.isfinite(red) and stats.chi2.sf(red * dof, dof) < 0.01:
        return f"inconclusive: {what} does not fit (χ²/dof = {red:.3g}, p < 0.01)"
    return _verdict(z)


def _onset_rows(lines) -> list[dict]:
    solid = _select(lines, "J_flock", _SOLID_P0, dt=0.01, Dr=0.5)
    rows = [_row("flocking onset in the solid, J_c = D_r", "0.5", f"N={ln['N']}, p0={_SOLID_P0:g} ({ln['run']})",
                 f"{ln['value']:.3f} ± {ln['err']:.2g}", _z(ln["value"], ln["err"], 0.5))
            for ln in sorted(solid, key=lambda ln: ln["N"])]
    best = _best(solid, "N")
    if len(best) >= 3:
        Ns = np.array(list(best))
        (a, b), (ea, eb), red, dof = _wls(1.0 / Ns, [best[n]["value"] for n in Ns], [best[n]["err"] for n in Ns])
        rows.append(_row("J_c → D_r with size (fit J_c = J_∞ + b/N)", "0.5",
                         f"N = {', '.join(str(int(n)) for n in Ns)}; χ²/dof = {red:.2g}",
                         f"J_∞ = {a:.3f} ± {ea:.2g} (b = {b:.3g} ± {eb:.2g})", _z(a, ea, 0.5),
                         _fit_verdict(_z(a, ea, 0.5), red, dof, "J_c(N) = J_∞ + b/N")))
    return rows


def _dr_rows(lines) -> list[dict]:
    rows = []
    best = _best(_select(lines, "J_flock", _SOLID_P0, dt=0.01, N=400), "Dr")
    for Dr, ln in best.items():
        rows.append(_row("J_c ∝ D_r in the solid: J_c / D_r = 1", "1", f"N=400, p0={_SOLID_P0:g}, D_r={Dr:g} ({ln['run']})",
                         f"{ln['value'] / Dr:.3f} ± {ln['err'] / Dr:.2g}", _z(ln["value"] / Dr, ln["err"] / Dr, 1.0)))
    if len(best) >= 3:
        Drs = np.array(list(best))
        J = np.array([best[d]["value"] for d in Drs])
        (c, alpha), (_, ea), red, dof = _wls(np.log(Drs), np.log(J), np.array([best[d]["err"] for d in Drs]) / J)
        rows.append(_row("J_c ∝ D_r in the solid: exponent α of J_c ∝ D_r^α", "1",
                         f"N=400, p0={_SOLID_P0:g}, D_r = {', '.join(f'{d:g}' for d in Drs)}; χ²/dof = {red:.2g}",
                         f"α = {alpha:.3f} ± {ea:.2g}", _z(alpha, ea, 1.0),
                         _fit_verdict(_z(alpha, ea, 1.0), red, dof, "a power law J_c ∝ D_r^α")))
    liq = _best(_select(lines, "J_flock", _LIQUID_P0, dt=0.01, N=400), "Dr")
    for Dr in sorted(set(best) & set(liq)):
        a, b = best[Dr], liq[Dr]
        d, e = b["value"] - a["value"], math.hypot(a["err"], b["err"])
        z = _z(d, e, 0.0)
        rows.append(_row("later onset in the liquid: J_c(liquid) > J_c(solid)", "J_c(3.7) − J_c(3.1) > 0",
                         f"N=400, D_r={Dr:g}: J_c = {a['value']:.3f} (p0={_SOLID_P0:g}), {b['value']:.3f} (p0={_LIQUID_P0:g})",
                         f"{d:+.3f} ± {e:.2g}", z, "agrees" if z > 3 else "disagrees"))
    return rows


def _main_run(runs: dict, lines: list) -> dict | None:
    """The run with the most p_c lines at N = 400, D_r = 0.5, dt = 0.01 (jobs/paper/lines_N400.toml)."""
    counts = defaultdict(int)
    for ln in _select(lines, "p_c", N=400, Dr=0.5, dt=0.01):
        counts[ln["run"]] += 1
    return runs[max(counts, key=counts.get)] if counts else None


def _q_at_crossing(run, ln):
    """q of the run's points on the p_c line ``ln`` (fixed J) at its crossing, or None."""
    pts = sorted((p for p in run["points"] if abs(p["J"] - ln["fixed"]) < 1e-9 and p.get("q") is not None),
                 key=lambda p: p["p0"])
    return value_at_crossing([p["p0"] for p in pts], [p["q"] for p in pts],
                             [p.get("q_err") or 0.0 for p in pts], ln["value"], ln["err"])


def _main_rows(main: dict | None, lines) -> tuple[list[dict], list[dict]]:
    """Claims 3, 4, 5 from the main N = 400 run; also its p_c and J_flock lines (for the theory)."""
    if main is None:
        return [], []
    mine = [ln for ln in lines if ln["run"] == main["run"]]
    pc = sorted((ln for ln in mine if ln["kind"] == "p_c"), key=lambda ln: ln["fixed"])
    rows = []
    N = main["settings"]["N"]
    if len(pc) >= 2:
        a, b = pc[0], pc[-1]
        z = _z(b["value"] - a["value"], math.hypot(a["err"], b["err"]), 0.0)
        rows.append(_row("alignment promotes solidification: p_c(J) rises", f"p_c(J = {b['fixed']:g}) > p_c(J = {a['fixed']:g})",
                         f"N={N}, J = {a['fixed']:g} → {b['fixed']:g}",
                         f"p_c = {a['value']:.3f} ± {a['err']:.2g} → {b['value']:.3f} ± {b['err']:.2g}",
                         z, "agrees" if z > 3 else "disagrees"))
    if len(pc) >= 3:  # the paper: no effect for J << D_r, solidification for J >> D_r; a dip between?
        steps = [(b["value"] - a["value"], math.hypot(a["err"], b["err"]), a, b) for a, b in zip(pc, pc[1:])]
        d, e, a, b = min(steps, key=lambda t: _z(t[0], t[1], 0.0))
        z = _z(d, e, 0.0)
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
        z = _z(q, err, Q_STAR)
        rows.append(_row("q on the solid–liquid line", f"{Q_STAR}", f"N={N}, J={ln['fixed']:g} (p_c = {ln['value']:.3f})",
                         f"{q:.4f} ± {err:.2g}", z, _verdict(z) if abs(q - Q_STAR) > 0.01 else "agrees (within 0.01)"))
    if pc:
        Jmax = pc[-1]["fixed"]
        on = [p for p in main["points"] if abs(p["J"] - Jmax) < 1e-9 and p.get("phi") is not None]
        for label, sel, expect in (("solid", [p for p in on if p["solid"]], 1.0),
                                   ("liquid", [p for p in on if p["solid"] is False and p["p0"] < 4.0], 0.8)):
            if sel:
                p = max(sel, key=lambda p: p["phi"])
                z = _z(p["phi"], p["phi_err"], expect, 0.05)
                rows.append(_row(f"phi_max in the {label}", "→ 1" if expect == 1 else "≈ 0.8",
                                 f"N={N}, J={Jmax:g}: the largest φ of {len(sel)} {label} points (p0={p['p0']:g})",
                                 f"{p['phi']:.3f} ± {p['phi_err']:.2g}", z, _verdict(z) + " (±0.05 allowed)"))
    return rows, mine


def _gas_rows(runs) -> list[dict]:
    rows = []
    for name, r in sorted(runs.items()):
        for p in r["points"]:
            if p["p0"] >= 4.2 and p["J"] == 0 and p.get("q") is not None:
                z = _z(p["q"], p.get("q_err") or 0.0, Q_RANDOM, 0.002)
                rows.append(_row("gas-like above p0 ≈ 4.2: q → q_rand", f"{Q_RANDOM}",
                                 f"N={r['settings']['N']}, p0={p['p0']:g}, J=0 ({p['n_replicas']} replicas, {name})",
                                 f"{p['q']:.4f} ± {p['q_err']:.2g}", z,
                                 _verdict(z) if abs(p["q"] - Q_RANDOM) > 0.01 else "agrees (within 0.01)",
                                 note=f"Here q − p0 = {p['q'] - p['p0']:+.3f}."))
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


def _name(ln) -> str:
    return f"p_c(J={ln['fixed']:g})" if ln["kind"] == "p_c" else f"J_flock(p0={ln['fixed']:g})"


def _check_rows(lines) -> list[dict]:
    rows = []
    for a, b in _pairs(lines, "dt"):
        d, e = b["value"] - a["value"], math.hypot(a["err"], b["err"])
        z = _z(d, e, 0.0)
        rows.append(_row(f"time step: {_name(a)} at dt = {b['dt']:g} minus dt = {a['dt']:g}", "0 (dt → 0)",
                         f"N={a['N']}, D_r={a['Dr']:g} ({b['run']} − {a['run']})", f"{d:+.3f} ± {e:.2g}", z,
                         "within its uncertainty" if abs(z) <= 3 else "beyond its uncertainty"))
    for a, b in _pairs(lines, "seed"):
        d, e = a["value"] - b["value"], math.hypot(a["err"], b["err"])
        z = _z(d, e, 0.0)
        rows.append(_row(f"independent runs agree: {_name(a)}, seed {a['seed']} minus seed {b['seed']}", "0",
                         f"N={a['N']}, D_r={a['Dr']:g}, dt={a['dt']:g} ({a['run']} − {b['run']})",
                         f"{d:+.3f} ± {e:.2g}", z))
    return rows


def _theory_rows(main: dict | None, mine: list) -> list[dict]:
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


# --------------------------------------------------------------------------------------------
# render: cost, figures, report
# --------------------------------------------------------------------------------------------
def _hours(s: float) -> str:
    return f"{s / 3600:.2f} h" if s >= 3600 else f"{s / 60:.1f} min"


def _cost_lines(runs: dict, main: dict | None) -> list[str]:
    out = ["## Cost", "",
           "Cell-steps are counted from the task files; CPU is the sum of the tasks' own wall times "
           "(one thread each); span is the time from the first task's start to the last task's end "
           "(several runs shared the 2-core machine at once). The grid columns are the uniform grid "
           "over each line's bracket with the same precision (spacing err·√6, the replicas the line "
           "needed at its crossing at every point; docs/REFINE.md), at the error reached and at the "
           "line's target.", "",
           "| run | N | D_r | dt | lines | tasks | cell-steps | CPU | span | ranks | grid tasks (error reached) | ratio | grid tasks (target) | ratio |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    tot = defaultdict(float)
    for name, r in sorted(runs.items()):
        st, c, ref = r["settings"], r["cost"], r.get("refine") or {}
        g, gt = ref.get("grid_equivalent_tasks"), ref.get("grid_at_target_tasks")
        nt = ref.get("tasks") or c["tasks"]
        out.append(f"| {name} | {st['N']} | {st['Dr']:g} | {st['dt']:g} | {len(ref.get('lines', []))} | {c['tasks']} | "
                   f"{c['cell_steps']:.3g} | {_hours(c['task_cpu_s'])} | {_hours(c['span_s'])} | {c['ranks']} | "
                   + (f"{g:.0f} | {g / nt:.3g} | {gt:.0f} | {gt / nt:.3g} |" if g and gt else "| | | |"))
        if g and gt:
            tot["cells"] += ref["cell_steps"]
            tot["grid"] += g * ref["task_cell_steps"]
            tot["grid_t"] += gt * ref["task_cell_steps"]
        tot["cpu"] += c["task_cpu_s"]
    out.append("")
    if tot["cells"]:
        out.append(f"All refinements together: {tot['cells']:.3g} cell-steps against {tot['grid']:.3g} for the grids "
                   f"of the same precision (ratio {tot['grid'] / tot['cells']:.3g}) and {tot['grid_t']:.3g} for grids "
                   f"that stop at the targets (ratio {tot['grid_t'] / tot['cells']:.3g}); {_hours(tot['cpu'])} CPU in all.")
    if main and main.get("refine"):
        ref = main["refine"]
        reps = sorted(ln["grid_equivalent"]["replicas"] for ln in ref["lines"] if ln.get("grid_equivalent", {}).get("replicas"))
        r_min, r_med = (reps[0], reps[len(reps) // 2]) if reps else (1, 1)
        nJ, np0 = _PAPER_GRID
        out += ["", f"**Against the paper's {nJ} × {np0} grid** (Fig. 3a; p0 spacing 1.2/{np0 - 1} = {1.2 / (np0 - 1):.3f}, "
                f"an interpolation error of {1.2 / (np0 - 1) / math.sqrt(12):.3f} in p_c, about the target of {main['run']}), "
                f"whose every point needs the replicas of a crossing: {nJ * np0} points × {r_med} replicas (the median "
                f"the crossings of {main['run']} needed) = {nJ * np0 * r_med} tasks of the same length, or × {r_min} "
                f"(the fewest any of its crossings needed) = {nJ * np0 * r_min}, against the {ref['tasks']} distinct "
                f"tasks of {main['run']}: **{nJ * np0 * r_med / ref['tasks']:.3g}× cheaper** "
                f"({nJ * np0 * r_min / ref['tasks']:.3g}× with the fewest replicas)."]
    return out + [""]


def _figures(runs: dict, lines: list, main: dict | None, fig_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    names = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(fig_dir / name, dpi=110, metadata={"Software": None})
        plt.close(fig)
        names.append(name)

    if main is not None:
        mine = [ln for ln in lines if ln["run"] == main["run"]]
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        pc = sorted((ln for ln in mine if ln["kind"] == "p_c"), key=lambda ln: ln["fixed"])
        jf = sorted((ln for ln in mine if ln["kind"] == "J_flock"), key=lambda ln: ln["fixed"])
        ax.errorbar([ln["value"] for ln in pc], [ln["fixed"] for ln in pc], xerr=[ln["err"] for ln in pc],
                    fmt="o-", ms=4, capsize=2, label="solid–liquid p_c(J)")
        ax.errorbar([ln["fixed"] for ln in jf], [ln["value"] for ln in jf], yerr=[ln["err"] for ln in jf],
                    fmt="s-", ms=4, capsize=2, label="flocking J_flock(p0)")
        ax.set_xlabel("p0")
        ax.set_ylabel("J")
        ax.set_title(f"phase lines, N = {main['settings']['N']} ({main['run']})")
        ax.legend(fontsize=8)
        save(fig, "phase_lines.png")
    onset = _best(_select(lines, "J_flock", _SOLID_P0, dt=0.01, Dr=0.5), "N")
    if onset:
        fig, ax = plt.subplots(figsize=(4.8, 3.6))
        ax.errorbar(list(onset), [ln["value"] for ln in onset.values()], yerr=[ln["err"] for ln in onset.values()],
                    fmt="o", capsize=3)
        ax.axhline(0.5, ls="--", c="k", lw=1, label="D_r")
        ax.set_xscale("log")
        ax.set_xlabel("N")
        ax.set_ylabel(f"J_flock(p0 = {_SOLID_P0:g})")
        ax.legend(fontsize=8)
        save(fig, "onset_vs_N.png")
    dr = {p0: _best(_select(lines, "J_flock", p0, dt=0.01, N=400), "Dr") for p0 in (_SOLID_P0, _LIQUID_P0)}
    if any(len(v) >= 2 for v in dr.values()):
        fig, ax = plt.subplots(figsize=(4.8, 3.6))
        for p0, best in dr.items():
            ax.errorbar(list(best), [ln["value"] for ln in best.values()], yerr=[ln["err"] for ln in best.values()],
                        fmt="o-", capsize=3, label=f"p0 = {p0:g}")
        xs = np.linspace(0, 1.05, 2)
        ax.plot(xs, xs, "k--", lw=1, label="J = D_r")
        ax.set_xlabel("D_r")
        ax.set_ylabel("J_flock")
        ax.legend(fontsize=8)
        save(fig, "Jflock_vs_Dr.png")
    hist = [(name, r) for name, r in sorted(runs.items()) if (r.get("refine") or {}).get("history")]
    if hist:
        fig, ax = plt.subplots(figsize=(5.5, 4.0))
        for name, r in hist:
            ref = r["refine"]
            x = [h["tasks"] * ref["task_cell_steps"] for h in ref["history"]]
            for i, ln in enumerate(ref["lines"]):
                err = [h["lines"][i][1] for h in ref["history"]]
                rel = [e / ln["target"] if e is not None and math.isfinite(e) else np.nan for e in err]
                ax.plot(x, rel, "-", lw=0.8, alpha=0.7)
        ax.axhline(1.0, c="k", ls="--", lw=1, label="target")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("cell-steps of the refinement so far")
        ax.set_ylabel("line error / target")
        ax.set_title("error against cost, every line of every run")
        ax.legend(fontsize=8)
        save(fig, "error_vs_cost.png")
    return names


def _line_table(lines) -> list[str]:
    out = ["## The located lines", "", "| run | N | D_r | dt | line | value ± error | stopped at | tasks |",
           "|---|---|---|---|---|---|---|---|"]
    for ln in sorted(lines, key=lambda ln: (ln["run"], ln["kind"] != "p_c", ln["fixed"])):
        out.append(f"| {ln['run']} | {ln['N']} | {ln['Dr']:g} | {ln['dt']:g} | {_name(ln)} | "
                   f"{ln['value']:.4f} ± {ln['err']:.2g} | {ln['status']} | {ln['tasks']} |")
    return out + [""]


def _disagreement_lines(rows: list[dict]) -> list[str]:
    bad = [r for r in rows if r["verdict"].startswith(("disagrees", "inconclusive")) or r["verdict"] == "beyond its uncertainty"]
    n_inc = sum(1 for r in bad if r["verdict"].startswith("inconclusive"))
    out = [f"{len(bad) - n_inc} of {len(rows)} checks disagree beyond 3σ; {n_inc} are inconclusive (their fit fails). Point errors: each replica's own time-series "
           "error (integrated autocorrelation time), combined over replicas by analysis.stats.combine_replicas "
           f"(the replica scatter × Student t from {MIN_SCATTER_REPLICAS} replicas on); line errors: those point errors propagated by "
           "resampling, plus the interpolation error between points, in quadrature (docs/ANALYSIS.md).", ""]
    why = {"flocking onset": "finite size: J_c(N) still moves with N (see the size fit), and the paper's "
                             "J_c = D_r is a statement about large N;",
           "J_c →": "the 1/N form of the size fit is an assumption; with few sizes the extrapolation is only as "
                    "good as that form;",
           "J_c ∝": "the paper's J_flock = D_r equates the alignment time 1/J with the rotational time 1/D_r, "
                    "an order-of-magnitude argument, and it lists no D_r but 0.5; the size dependence measured "
                    "at D_r = 0.5 (rows above) is smaller than this departure;",
           "p_c(J) does not fall": "near J ≈ D_r, where the tissue starts to flock, alignment may help "
                                   "rearrangements before it suppresses them; the paper's argument covers "
                                   "J ≪ D_r and J ≫ D_r only;",
           "later onset": "close to p_c the liquid p0 may be solid at the J of the onset (p_c rises with J);",
           "q on": "the paper's 3.813 is the J = 0 rigidity point at v0 → 0 (Bi et al. 2016); at v0 = 1 the "
                   "crossing of D_self = 10⁻³ is not the same criterion;",
           "phi_max": "φ_max depends on N and on the production length at the largest J;",
           "gas-like": "q_rand = 4.186 is the shape index of a Poisson-Voronoi tessellation; in this model the "
                       "cells of a fluid tissue follow their preferred shape index (q close to p0) instead of "
                       "levelling off at q_rand, as the reduced reproduction also found;",
           "cage stiffness": "k absorbs the error of the linearised tethered-cell model (docs/THEORY.md);",
           "time step": "the Euler scheme's bias in the liquid at dt = 0.01 (docs/ACCURACY.md);",
           "independent": "a failed agreement between seeds means an error bar is too small;"}
    for r in bad:
        reason = next((v for k, v in why.items() if r["claim"].startswith(k)), "").rstrip(";")
        reason = f"Why it might be: {reason}." if reason else ""
        out.append(f"- **{r['claim']}** ({r['where']}): measured {r['measured']} against {r['paper']}, "
                   f"z = {r['z']:+.1f}. {r.get('note', '')} {reason}".replace("  ", " ").rstrip())
    return out + [""]


def _drift_lines(runs: dict) -> list[str]:
    """φ at J = 0 in the solid (p0 = 3.1) against the random level √(π/4N), per N and D_r."""
    from .vicsek import phi_random

    got = []
    for name, r in sorted(runs.items()):
        st = r["settings"]
        for p in r["points"]:
            if p["J"] == 0 and abs(p["p0"] - _SOLID_P0) < 1e-9 and p.get("phi") is not None:
                got.append((st["N"], st["Dr"], st["dt"], p["phi"], p["phi_err"], name))
    if not got:
        return []
    parts = [f"φ = {phi:.3f} ± {e:.2g} at N = {N}, D_r = {Dr:g}, dt = {dt:g} ({name}; √(π/4N) = "
             f"{float(phi_random(N)):.3f})" for N, Dr, dt, phi, e, name in sorted(got)]
    return [f"- **The solid is not isotropic at J = 0.** In the solid (p0 = {_SOLID_P0:g}, J = 0): "
            + "; ".join(parts) + ". The forces sum to zero, so the centre-of-mass velocity v0⟨n⟩ "
            "survives while each cell's own motion is caged, and the velocity directions share it: "
            "χ_φ is already large at J = 0, so a χ_φ peak near J = 0 needs a fine round 0 "
            "(flock_initial_points), and the peak may be pulled towards J = 0 where D_r is small.", ""]


def render(out_dir) -> Path:
    """REPORT.md, claims.json, theory/theory_report.md and the figures of ``out_dir`` from
    ``out_dir/reduced/*.json``."""
    from .comparison import write_report as write_theory

    out_dir = Path(out_dir)
    runs = {p.stem: json.loads(p.read_text()) for p in sorted((out_dir / "reduced").glob("*.json"))}
    if not runs:
        raise SystemExit(f"error: {out_dir / 'reduced'} holds no reduced runs (*.json)")
    lines = _lines(runs)
    main = _main_run(runs, lines)
    rows = _onset_rows(lines) + _dr_rows(lines)
    main_rows, mine = _main_rows(main, lines)
    rows += main_rows + _gas_rows(runs)
    theory = write_theory(_theory_rows(main, mine), out_dir / "theory",
                          **({"Dr": main["settings"]["Dr"]} if main else {}))
    k_row = _k_claim(theory)
    if k_row and main:
        k_row["where"] = f"N={main['settings']['N']} ({main['run']}); " + k_row["where"]
        fit = theory["fits"].get("k_from_pc")
        if fit is not None:
            k_row["verdict"] = _fit_verdict(k_row["z"], fit.chi2_dof, fit.dof, "the derived line p_c(J) = p0* − v0²D_r/(μ²kJ)")
        rows.append(k_row)
    checks = _check_rows(lines)
    figs = _figures(runs, lines, main, out_dir / "figures")
    md = ["# Giavazzi et al. 2018 at the paper's scale", "",
          "Rendered by `python -m spvmpi.analysis.paper_scale render docs/reproduction/paper` from the reduced "
          "data in `reduced/`, made by `python -m spvmpi.analysis.paper_scale reduce RUN ... --out "
          "docs/reproduction/paper` from the runs of the job files in `jobs/paper/` named in the tables "
          "(`spvmpi run jobs/paper/<run>.toml`). z is (measured − paper)/(combined uncertainty); verdicts "
          "use |z| ≤ 3. Units: length √A0, time 1/(μ K_A A0).", ""]
    md += _cost_lines(runs, main)
    md += ["## The paper's claims", "", "| claim | paper | where | measured | z | verdict |", "|---|---|---|---|---|---|"]
    md += [f"| {r['claim']} | {r['paper']} | {r['where']} | {r['measured']} | {r['z']:+.1f} | {r['verdict']} |" for r in rows]
    md += ["", "## Checks of the method", "",
           "The time step's effect on the lines, and lines located twice by independent runs (other seeds).", "",
           "| check | expected | where | measured | z | verdict |", "|---|---|---|---|---|---|"]
    md += [f"| {r['claim']} | {r['paper']} | {r['where']} | {r['measured']} | {r['z']:+.1f} | {r['verdict']} |" for r in checks]
    md += ["", "## Where simulation and paper disagree, and why that might be", ""]
    md += _disagreement_lines(rows + checks)
    md += _drift_lines(runs)
    md += _line_table(lines)
    md += ["## Theory against the N = 400 lines", "",
           "The full table is in [theory/theory_report.md](theory/theory_report.md). "
           f"Disagreements it lists: {len(theory['disagreements'])}.", ""]
    md += [f"- {d}" for d in theory["disagreements"]]
    md += ["", "## Figures", ""] + [f"![{Path(n).stem}](figures/{n})\n" for n in figs]
    report = out_dir / "REPORT.md"
    report.write_text("\n".join(md) + "\n")
    doc: dict[str, Any] = {"claims": rows, "checks": checks}
    if "k" in theory["fits"]:
        doc["k_fit"] = {"k": theory["fits"]["k"][0], "k_err": theory["fits"]["k"][1], "paper": list(K_PAPER)}
    (out_dir / "claims.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.analysis.paper_scale", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reduce", help="run folders -> OUT/reduced/<run>.json, then render")
    r.add_argument("runs", nargs="+")
    r.add_argument("--out", default="docs/reproduction/paper")
    g = sub.add_parser("render", help="OUT/reduced -> OUT/REPORT.md, claims.json, figures")
    g.add_argument("out")
    args = ap.parse_args(argv)
    if args.cmd == "reduce":
        red = Path(args.out) / "reduced"
        red.mkdir(parents=True, exist_ok=True)
        for run in args.runs:
            data = reduce_run(run)
            (red / f"{data['run']}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
            print(f"reduced {run} -> {red / (data['run'] + '.json')} ({data['cost']['tasks']} tasks)")
    print(f"report -> {render(args.out)}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
