"""The paper's claims at the paper's scale, from the adaptive runs of ``jobs/paper/`` (issue 15).

Two steps, so that the committed report can always be regenerated from committed data::

    python -m spvmpi.analysis.paper_scale reduce RUN [RUN ...] --out docs/reproduction/paper
    python -m spvmpi.analysis.paper_scale render docs/reproduction/paper

``reduce`` reads each run folder (a refine run of :mod:`spvmpi.refine.run` or a plain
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
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from spvmpi._argtypes import print_error
from spvmpi._format import document_json

from .paper_claims import (  # noqa: F401 - the claim rows, re-exported
    LIQUID_P0, SOLID_P0, check_rows, dr_rows, fit_verdict, gas_rows, line_name, lines_of, main_run,
    main_run_rows, onset_rows, theory_rows,
)
from .paper_figures import write_figures
from .paper_reduce import QUANTITIES, reduce_run  # noqa: F401 - re-exported
from .reproduction import K_PAPER, k_claim
from .stats import MIN_SCATTER_REPLICAS

_PAPER_GRID = (22, 32)  # J x p0 points of the paper's Fig. 3a (SI, "Model simulation details")


def _zs(z) -> str:
    """A z-score for a table: "—" where a row has none (a difference against a tolerance, or a
    fit that is rejected)."""
    return f"{z:+.1f}" if isinstance(z, (int, float)) and math.isfinite(z) else "—"


def _hours(s: float) -> str:
    return f"{s / 3600:.2f} h" if s >= 3600 else f"{s / 60:.1f} min"


def _cost_lines(runs: dict, main: dict | None) -> list[str]:
    shared = " (several runs shared the 2-core machine at once)" if len(runs) > 1 else ""
    out = ["## Cost", "",
           "Cell-steps are counted from the task files; CPU is the sum of the tasks' own wall times "
           "(one thread each); span is the time from the first task's start to the last task's end"
           f"{shared}. The grid columns are the uniform grid "
           "over each line's bracket with the same precision (spacing err·√6, the replicas the line "
           "needed at its crossing at every point; docs/REFINE.md), at the error reached and at the "
           "line's target.", "",
           "| run | N | D_r | dt | lines | tasks | cell-steps | CPU | span | ranks |"
           " grid tasks (error reached) | ratio | grid tasks (target) | ratio |",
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
    if main and main.get("refine") and main["settings"]["N"] >= PAPER_N:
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


def _line_table(lines) -> list[str]:
    if not lines:
        return []
    out = ["## The located lines", "", "| run | N | D_r | dt | line | value ± error | stopped at | tasks |",
           "|---|---|---|---|---|---|---|---|"]
    for ln in sorted(lines, key=lambda ln: (ln["run"], ln["kind"] != "p_c", ln["fixed"])):
        out.append(f"| {ln['run']} | {ln['N']} | {ln['Dr']:g} | {ln['dt']:g} | {line_name(ln)} | "
                   f"{ln['value']:.4f} ± {ln['err']:.2g} | {ln['status']} | {ln['tasks']} |")
    return out + [""]


def _disagreement_lines(rows: list[dict]) -> list[str]:
    bad = [r for r in rows if r["verdict"].startswith(("disagrees", "inconclusive", "rejected", "differs"))
           or r["verdict"] == "beyond its uncertainty"]
    n_inc = sum(1 for r in bad if r["verdict"].startswith(("inconclusive", "rejected")))
    out = [f"{len(bad) - n_inc} of {len(rows)} checks disagree (beyond 3σ, or beyond their stated tolerance); "
           f"{n_inc} are rejected or inconclusive (their fit fails)."
           " Point errors: each replica's own time-series "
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
        zpart = f", z = {_zs(r['z'])}" if _zs(r["z"]) != "—" else ""
        out.append(f"- **{r['claim']}** ({r['where']}): measured {r['measured']} against {r['paper']}"
                   f"{zpart}. {r.get('note', '')} {reason}".replace("  ", " ").rstrip())
    return out + [""]


def _drift_lines(runs: dict) -> list[str]:
    """φ at J = 0 in the solid (p0 = 3.1) against the random level √(π/4N), per N and D_r."""
    from .vicsek import phi_random

    got = []
    for name, r in sorted(runs.items()):
        st = r["settings"]
        for p in r["points"]:
            if p["J"] == 0 and abs(p["p0"] - SOLID_P0) < 1e-9 and p.get("phi") is not None:
                got.append((st["N"], st["Dr"], st["dt"], p["phi"], p["phi_err"], name))
    if not got:
        return []
    parts = [f"φ = {phi:.3f} ± {e:.2g} at N = {N}, D_r = {Dr:g}, dt = {dt:g} ({name}; √(π/4N) = "
             f"{float(phi_random(N)):.3f})" for N, Dr, dt, phi, e, name in sorted(got)]
    return [f"- **The solid is not isotropic at J = 0.** In the solid (p0 = {SOLID_P0:g}, J = 0): "
            + "; ".join(parts) + ". The forces sum to zero, so the centre-of-mass velocity v0⟨n⟩ "
            "survives while each cell's own motion is caged, and the velocity directions share it: "
            "χ_φ is already large at J = 0, so a χ_φ peak near J = 0 needs a fine round 0 "
            "(flock_initial_points), and the peak may be pulled towards J = 0 where D_r is small.", ""]


#: the paper's system size for its phase diagram (SI, "Model simulation details")
PAPER_N = 400

#: how the committed report is made (the default provenance of :func:`render`)
DOCS_PROVENANCE = (
    "Rendered by `python -m spvmpi.analysis.paper_scale render docs/reproduction/paper` from the reduced "
    "data in `reduced/`, made by `python -m spvmpi.analysis.paper_scale reduce RUN ... --out "
    "docs/reproduction/paper` from the runs of the job files in `jobs/paper/` named in the tables "
    "(`spvmpi run jobs/paper/<run>.toml`).")


def _heading(runs: dict, main: dict | None) -> str:
    """The title, from what the runs hold: the paper's scale only when the main run is at the
    paper's N."""
    if main is not None and main["settings"]["N"] >= PAPER_N:
        return "# Giavazzi et al. 2018 at the paper's scale"
    Ns = sorted({r["settings"]["N"] for r in runs.values()})
    return (f"# Adaptive phase lines of {', '.join(sorted(runs))} (N = {', '.join(map(str, Ns))}, "
            f"below the paper's N = {PAPER_N})")


def _table(title: str, intro: list[str], header: list[str], rows: list[dict]) -> list[str]:
    """A claims-style section, or nothing when it has no rows."""
    if not rows:
        return []
    return ["", title, "", *intro, *header] + [
        f"| {r['claim']} | {r['paper']} | {r['where']} | {r['measured']} | {_zs(r['z'])} | {r['verdict']} |"
        for r in rows]


def render_onsets(out_dir, n_boot: int = 400) -> list[str]:
    """``out_dir/onsets.json`` and the onset figures from the reduced onset lines in
    ``out_dir/reduced/onsets/`` and the plan ``out_dir/plan.json`` (the lines the job files plan,
    pending ones listed as such, and their cost: ``python -m spvmpi.refine.costs --plan``);
    returns the report's section (nothing when there is neither)."""
    from .onset_claims import onset_entry, onsets_document, report_lines, write_onset_figures
    from .onset_reduce import FORMAT as ONSET_FORMAT, OnsetInputError

    out_dir = Path(out_dir)
    reduced = {}
    for p in sorted((out_dir / "reduced" / ONSET_DIR).glob("*.json")):
        try:
            data = json.loads(p.read_text())
        except ValueError as e:
            raise OnsetInputError(f"{p} is not a reduced onset line (not JSON: {e})") from None
        if not isinstance(data, dict) or data.get("kind") != "onset line" or data.get("format") != ONSET_FORMAT:
            raise OnsetInputError(f"{p} is not a reduced onset line (kind 'onset line', format {ONSET_FORMAT}, "
                                  "written by `python -m spvmpi.analysis.paper_scale reduce RUN`)")
        reduced[p.stem] = data
    plan = _plan(out_dir)
    if not reduced and not plan:
        return []
    phases = {p["run"]: p["phase"] for p in plan.get("onset_lines", [])}
    doc = onsets_document([onset_entry(r, n_boot=n_boot, phase=phases.get(r["run"])) for r in reduced.values()],
                          plan.get("onset_lines", []))
    (out_dir / "onsets.json").write_text(document_json(doc))
    figs = write_onset_figures(reduced, doc, out_dir / "figures")
    done = set(reduced) | {p.stem for p in (out_dir / "reduced").glob("*.json")}
    return report_lines(doc, figs) + _plan_costs(plan, reduced, done)


#: the status of a finite-N susceptibility peak in the report: data, never a verdict
FINITE_N = "finite-N peak: no verdict (the onset claims are judged from J_c(∞))"
#: the sub-folder of ``reduced/`` that holds the reduced onset lines
ONSET_DIR = "onsets"
#: the plan of the runs (onset lines and costs from their job files), beside the report
PLAN_FILE = "plan.json"


def _plan(out_dir: Path) -> dict:
    from .onset_reduce import OnsetInputError

    p = Path(out_dir) / PLAN_FILE
    if not p.exists():
        return {}
    try:
        plan = json.loads(p.read_text())
    except ValueError as e:
        raise OnsetInputError(f"{p} is not a plan document (not JSON: {e})") from None
    if not isinstance(plan, dict) or not {"onset_lines", "costs", "rate", "made_by"} <= set(plan):
        raise OnsetInputError(f"{p} is not a plan document (written by `python -m spvmpi.refine.costs --plan`)")
    return plan


def _plan_costs(plan: dict, reduced: dict, done: set) -> list[str]:
    """The cost table of the planned runs (the dry run's pricing, from the plan)."""
    from .onset_claims import cost_table

    if not plan.get("costs"):
        return []
    cells = sum(r["cost"]["cell_steps"] for r in reduced.values())
    cpu = sum(r["cost"]["task_cpu_s"] for r in reduced.values())
    measured = cells / cpu if cpu > 0 else None
    how = (f" The measured rate is that of the committed onset runs ({', '.join(sorted(reduced))}: "
           f"{cells:.3g} cell-steps over {cpu / 3600:.2f} h of their tasks' summed wall times, one thread "
           "each, on a shared machine), beside the dry run's default rate." if measured else "")
    return ["## Cost of the planned runs", "",
            f"Priced before they run by `{plan['made_by'].replace('OUT', 'docs/reproduction/paper/plan.json')}` "
            "(the dry run's pricing, spvmpi/refine/costs.py). An onset line is priced at round 0 (exact); its later "
            "rounds follow the data, so its budget is the ceiling. The span on k cores is the CPU over k, at least "
            "the longest chain no number of cores shortens (one task; for refine lines their rounds × a task). On a "
            "64-core Slurm node: `sbatch --ntasks-per-node=64 jobs/slurm/one_node.sbatch jobs/paper/<job>.toml`." + how,
            "", *cost_table(plan["costs"], plan["rate"], measured_rate=measured), "", *_waiting(plan, done)]


#: what each planned run settles (by job name prefix), for the list of claims still waiting
SETTLES = {"fss_": "an onset line (J_c(∞), above)",
           "melting_dip_": "the dip of p_c(J) near J ≈ D_r judged by both criteria, D_self and the neighbour-relative D_nn "
                           "(with the aging and fit-window checks)",
           "lines_N400_replica": "the replication pulls of the 15 lines of lines_N400 (new seeds, grids shifted by half a spacing)",
           "dt_grid_": "the time step's effect with independent streams on one J grid"}


def _waiting(plan: dict, done: set) -> list[str]:
    """The planned runs without committed reduced data, and what each will settle."""
    out = []
    for c in plan["costs"]:
        if c["name"] not in done:
            what = next((v for k, v in SETTLES.items() if c["name"].startswith(k)), "")
            out.append(f"- `{c['name']}`: not yet measured (`spvmpi run {c['job']}` pending){': ' + what if what else ''}.")
    return ["Claims waiting for runs:", "", *out, ""] if out else []


def render(out_dir, provenance: str | None = None, n_boot: int = 400) -> Path:
    """REPORT.md, claims.json, onsets.json, theory/theory_report.md and the figures of ``out_dir``
    from ``out_dir/reduced/*.json`` (and ``reduced/onsets/*.json``, the onset lines); headings,
    provenance and sections follow what the runs hold (``provenance``: how this report was made,
    default :data:`DOCS_PROVENANCE`; ``n_boot``: resamplings of the onset analysis). With
    ``out_dir/plan.json`` the planned onset lines and runs are listed and priced too."""
    from .comparison import write_report as write_theory

    out_dir = Path(out_dir)
    runs = {p.stem: json.loads(p.read_text()) for p in sorted((out_dir / "reduced").glob("*.json"))}
    if not runs:
        onsets = render_onsets(out_dir, n_boot) if (out_dir / "reduced" / ONSET_DIR).is_dir() else []
        if not onsets:
            raise SystemExit(f"error: {out_dir / 'reduced'} holds no reduced runs (*.json, {ONSET_DIR}/*.json)")
        report = out_dir / "REPORT.md"  # onset lines alone: their section only
        report.write_text("\n".join(["# Onsets in the thermodynamic limit", "", provenance or DOCS_PROVENANCE, "",
                                     *onsets[2:]]) + "\n")
        return report
    lines = lines_of(runs)
    main = main_run(runs, lines)
    finite = [r | {"z": None, "verdict": FINITE_N} for r in onset_rows(lines) + dr_rows(lines)]
    rows, mine = main_run_rows(main, lines)
    rows += gas_rows(runs)
    theory = write_theory(theory_rows(main, mine), out_dir / "theory",
                          **({"Dr": main["settings"]["Dr"]} if main else {}))
    k_row = k_claim(theory)
    if k_row and main:
        k_row["where"] = f"N={main['settings']['N']} ({main['run']}); " + k_row["where"]
        fit = theory["fits"].get("k_from_pc")
        if fit is not None:
            k_row["verdict"] = fit_verdict(k_row["z"], fit.chi2_dof, fit.dof, "the derived line p_c(J) = p0* − v0²D_r/(μ²kJ)")
            if k_row["verdict"].startswith("inconclusive"):  # the form is rejected: no k, no z
                k_row |= {"measured": "no k: the form does not fit", "z": None,
                          "verdict": "rejected: the derived line p_c(J) = p0* − v0²D_r/(μ²kJ) does not fit the "
                                     f"measured p_c(J) (χ²/dof = {fit.chi2_dof:.3g}, p < 0.01)"}
        rows.append(k_row)
    checks = check_rows(lines)
    figs = write_figures(runs, lines, main, out_dir / "figures")
    md = [_heading(runs, main), "",
          (provenance or DOCS_PROVENANCE) + " z is (measured − paper)/(combined uncertainty); verdicts "
          "use |z| ≤ 3, or the Šidák threshold a worst-of-k row states. Units: length √A0, time 1/(μ K_A A0).", ""]
    md += _cost_lines(runs, main)
    md += render_onsets(out_dir, n_boot)
    md += _table("## The paper's claims", [], ["| claim | paper | where | measured | z | verdict |",
                                               "|---|---|---|---|---|---|"], rows)[1:]
    md += _table("## Finite-size χ_φ peaks (data, not verdicts)", [
        "The χ_φ peak of each size, read by the issue-15 lines, is a finite-N quantity: it drifts with N (and "
        "the χ_P peak drifts the other way), so it judges no claim about the onset. The onset claims are judged "
        "from J_c(∞) in \"Onsets in the thermodynamic limit\" above, or are not yet measured there.", ""],
        ["| quantity | paper | where | measured | z | status |", "|---|---|---|---|---|---|"], finite)
    md += _table("## Checks of the method", [
        "The time step's effect on the lines, and lines located twice by independent runs (other seeds).", ""],
        ["| check | expected | where | measured | z | verdict |", "|---|---|---|---|---|---|"], checks)
    if rows or checks:
        md += ["", "## Where simulation and paper disagree, and why that might be", ""]
        md += _disagreement_lines(rows + checks)
    else:
        md += [""]
    md += _drift_lines(runs)
    md += _line_table(lines)
    if main is not None:
        md += [f"## Theory against the N = {main['settings']['N']} lines of {main['run']}"
               if main["settings"]["N"] != PAPER_N else "## Theory against the N = 400 lines", "",
               "The full table is in [theory/theory_report.md](theory/theory_report.md). "
               f"Disagreements it lists: {len(theory['disagreements'])}.", ""]
        md += [f"- {d}" for d in theory["disagreements"]]
    if figs:
        md += ["", "## Figures", ""] + [f"![{Path(n).stem}](figures/{n})\n" for n in figs]
    report = out_dir / "REPORT.md"
    report.write_text("\n".join(md) + "\n")
    doc: dict[str, Any] = {"claims": rows, "finite_size_peaks": finite, "checks": checks}
    if "k" in theory["fits"]:
        doc["k_fit"] = {"k": theory["fits"]["k"][0], "k_err": theory["fits"]["k"][1], "paper": list(K_PAPER)}
    (out_dir / "claims.json").write_text(document_json(doc))
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.analysis.paper_scale", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reduce", help="run folders -> OUT/reduced/<run>.json, then render")
    r.add_argument("runs", nargs="+")
    r.add_argument("--out", default="docs/reproduction/paper")
    g = sub.add_parser("render", help="OUT/reduced -> OUT/REPORT.md, claims.json, figures")
    g.add_argument("out")
    for q in (r, g):
        q.add_argument("--provenance", default=None,
                       help="the report's sentence on how it was made (default: the committed report's)")
        q.add_argument("--n-boot", type=int, default=400, help="resamplings of the onset analysis (the committed report: 400)")
    args = ap.parse_args(argv)
    if args.cmd == "reduce":
        from .onset_reduce import OnsetInputError, is_onset_job, reduce_onset_run

        from spvmpi.ensemble import taskfile

        red = Path(args.out) / "reduced"
        try:
            targets = {p["run"]: p["target"] for p in _plan(Path(args.out)).get("onset_lines", [])}
        except OnsetInputError as e:
            print_error(str(e))
            return 2
        todo = []
        for run in args.runs:  # check every folder before writing anything
            job = taskfile.read_job_json(run) if Path(run).is_dir() else None
            if not job or "spec" not in job:
                print_error(f"{run} is not an spvmpi run folder (no readable job.json)")
                return 2
            todo.append((run, is_onset_job(job)))
        for run, is_onset in todo:
            try:
                data = reduce_onset_run(run, targets.get(Path(run).name)) if is_onset else reduce_run(run)
            except OnsetInputError as e:
                print_error(str(e))
                return 2
            dest = (red / ONSET_DIR if is_onset else red) / f"{data['run']}.json"
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
            what = f", {data['line']['state']}" if is_onset else ""
            print(f"reduced {run} -> {dest} ({data['cost']['tasks']} tasks{what})")
    from .onset_reduce import OnsetInputError

    try:
        print(f"report -> {render(args.out, args.provenance, args.n_boot)}")
    except OnsetInputError as e:
        print_error(str(e))
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
