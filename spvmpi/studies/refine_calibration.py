"""End-to-end calibration of the adaptive lines (issue 23): synthetic refine runs with known answers.

``python -m spvmpi.studies.refine_calibration --out docs/refine [--runs 250]`` drives the real
refine planner and locator (:func:`spvmpi.refine.run.refine_rounds` with
:func:`spvmpi.refine.plan.measure_line` and :func:`spvmpi.refine.plan.next_points`;
replicas combined by :func:`spvmpi.analysis.stats.combine_replicas`) on synthetic point values
whose line is known exactly, and reports per case the coverage of ±err (the fraction of runs
whose true value lies within the stated error; 68.3 % for a calibrated error), the bias
⟨value − truth⟩ against the mean stated error, and the stop states.

Cases (each run draws its true line position uniformly, so that the grids fall anywhere on it):

* **crossing**: D_self(p0) = 10^(−3 + 3 tanh(2.5 (p0 − p_c))) (curved in log D, like a measured
  solid-liquid crossing), p_c ∈ [3.6, 3.9], bracket [3.0, 4.2], target 0.01;
* **peak**: χ(J) = A [exp(−u²(1 + s tanh u)/2) + b], u = (J − J_c)/w, w = 0.06, s = 0.85,
  b = 0.02: a skewed peak that rises over ~0.15 and falls within ~0.045 of its maximum at
  exactly J_c, as the measured N = 900 profile of docs/reproduction/paper/reduced/
  onset_solid_N900.json does; J_c ∈ [0.4, 0.7], bracket [0, 1.5], target 0.01.

Noise: each replica's value is the true value times a lognormal factor exp(σ z − σ²/2)
(σ = 0.3 for D_self, 0.15 for χ); its stated error is σ·value·exp(0.3 z′), an error itself
uncertain by ~30 %. Replica i of point x is drawn from a generator seeded by (seed, run, x, i),
so raising the replicas of a point adds fresh replicas and keeps the old ones. Grids: "coarse"
(3 round-0 points for a crossing, 5 for a peak) and "fine" (9 and 21). Rules: 1 (issue 15's,
those of main before issue 23) and 2 (issue 23's; docs/REFINE.md).

Output: ``calibration.json`` (settings, per case the summary and every run's value, error and
status) and ``calibration.md`` (the table, rendered from the JSON by :func:`render`).
Units: p0 dimensionless, J in μ K_A A0.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from spvmpi.analysis.stats import Estimate, combine_replicas
from spvmpi.ensemble import jobspec
from spvmpi.refine import plan as refine, run as refine_run

__all__ = ["CASES", "SHAPES", "crossing_truth", "peak_truth", "straight_truth", "lorentz_truth", "line_kind",
           "one_run", "study", "render", "by_state", "main"]

#: the synthetic lines: the line kind they test, their truth, the range their true position is
#: drawn from, and the stream of the generator that draws it
SHAPES = {
    "p_c": ("p_c", "crossing_truth", (3.6, 3.9), 0),
    "J_flock": ("J_flock", "peak_truth", (0.4, 0.7), 1),
    "p_c_straight": ("p_c", "straight_truth", (3.6, 3.9), 2),
    "J_lorentz": ("J_flock", "lorentz_truth", (0.4, 0.7), 3),
}
SIGMA = {"p_c": 0.3, "J_flock": 0.15}  # lognormal sd of one replica's value, per line kind
ERR_SPREAD = 0.3                       # the stated error is uncertain by this (lognormal sd)
TARGET = 0.01
GRIDS = {"coarse": {"p_c": 3, "J_flock": 5}, "fine": {"p_c": 9, "J_flock": 21}}
#: the shapes the rules were designed on (every rules version) and the held-out shapes (the
#: newest rules only: their test on shapes they were not designed on)
CASES = ([(kind, grid, rules) for kind in ("p_c", "J_flock") for grid in GRIDS for rules in refine.RULES]
         + [(kind, grid, refine.RULES[-1]) for kind in ("p_c_straight", "J_lorentz") for grid in GRIDS])
PEAK_W, PEAK_S, PEAK_B = 0.06, 0.85, 0.02
LORENTZ_W = 0.08


def line_kind(kind: str) -> str:
    """The refine line ("p_c" or "J_flock") a synthetic shape of :data:`SHAPES` tests."""
    return SHAPES[kind][0]


def crossing_truth(p0, p_c):
    """D_self(p0) of the crossing case (dimensionless); D_self(p_c) = 10⁻³ exactly."""
    return 10.0 ** (-3.0 + 3.0 * np.tanh(2.5 * (np.asarray(p0, dtype=np.float64) - p_c)))


def peak_truth(J, J_c):
    """χ(J) of the peak case (A = 10); its maximum is at J_c exactly (u²(1 + s tanh u) > 0 for
    u ≠ 0 when |s| < 1)."""
    u = (np.asarray(J, dtype=np.float64) - J_c) / PEAK_W
    return 10.0 * (np.exp(-u * u * (1.0 + PEAK_S * np.tanh(u)) / 2.0) + PEAK_B)


def straight_truth(p0, p_c):
    """D_self(p0) of the held-out crossing: straight in log D, 10^(−3 + 2 (p0 − p_c))."""
    return 10.0 ** (-3.0 + 2.0 * (np.asarray(p0, dtype=np.float64) - p_c))


def lorentz_truth(J, J_c):
    """χ(J) of the held-out peak: a symmetric Lorentzian 10 [1/(1 + u²) + b], u = (J − J_c)/0.08."""
    u = (np.asarray(J, dtype=np.float64) - J_c) / LORENTZ_W
    return 10.0 * (1.0 / (1.0 + u * u) + PEAK_B)


def _spec():
    return jobspec.parse({"n_cells": 16, "p0": 3.1, "J": 0.0, "seed": 1, "production_steps": 100,
                          "output": "unused"})


def _rs(kind: str, grid: str, rules: int) -> refine.RefineSpec:
    kind = line_kind(kind)
    n0 = GRIDS[grid][kind]
    common = dict(target=TARGET, budget=1e15, replicas=1, crossing_replicas=4, max_replicas=32,
                  max_rounds=40, rules=rules)
    if kind == "p_c":
        return refine.RefineSpec(J=(0.0,), p0=(3.0, 4.2), initial_points=n0, resolution=1e-4, **common)
    return refine.RefineSpec(J=(), p0=(0.0, 0.0), flock_p0=(3.1,), flock_J=(0.0, 1.5), flock_target=TARGET,
                             flock_resolution=1e-3, initial_points=n0, flock_initial_points=n0, **common)


def _replica(kind: str, truth_fn, x: float, i: int, seed: int, run: int) -> Estimate:
    rng = np.random.default_rng([seed, run, int(round(x * 1e6)), i])
    z, z2 = rng.standard_normal(2)
    s = SIGMA[line_kind(kind)]
    true = float(truth_fn(x))
    v = true * math.exp(s * z - 0.5 * s * s)
    return Estimate(v, s * v * math.exp(ERR_SPREAD * z2), math.nan, "synthetic")


def one_run(kind: str, grid: str, rules: int, run: int, seed: int = 23) -> dict[str, Any]:
    """One synthetic refinement: its true line position, the located value, error, status,
    rounds and distinct tasks."""
    _, truth_name, (lo, hi), stream = SHAPES[kind]
    rng = np.random.default_rng([seed, run, stream])
    truth = float(rng.uniform(lo, hi))
    shape = globals()[truth_name]
    fn = lambda x: shape(x, truth)  # noqa: E731

    def measure(lines):
        out = []
        for ln in lines:
            vals = {}
            for x, r in ln.points.items():
                e = combine_replicas([_replica(kind, fn, x, i, seed, run) for i in range(r)])
                vals[x] = (e.value, e.err)
            out.append(refine.measure_line(ln, vals))
        return out

    try:
        rep = refine_run.refine_rounds(_spec(), _rs(kind, grid, rules), lambda lines: "complete", measure)
    except jobspec.JobSpecError:  # round 0 did not bracket the line (noise at an edge)
        return {"truth": truth, "value": math.nan, "err": math.nan, "status": "no bracket", "tasks": 0, "rounds": 1}
    (row,) = rep["lines"]
    return {"truth": truth, "value": row.get("value", math.nan), "err": row.get("err", math.nan),
            "status": row["status"], "tasks": rep["tasks"], "rounds": rep["rounds"]}


def summarise(runs: Sequence[dict]) -> dict[str, Any]:
    """Coverage of ±err (with its binomial sd), bias ⟨value − truth⟩ (with its standard error)
    against the mean stated error, the rms pull, the stop states and the mean cost."""
    ok = [r for r in runs if math.isfinite(r["value"]) and math.isfinite(r["err"]) and r["err"] > 0]
    n = len(ok)
    d = np.array([r["value"] - r["truth"] for r in ok])
    e = np.array([r["err"] for r in ok])
    cov = float(np.mean(np.abs(d) <= e)) if n else math.nan
    states: dict[str, int] = {}
    for r in runs:
        states[r["status"]] = states.get(r["status"], 0) + 1
    return {"runs": len(runs), "located": n, "coverage": cov,
            "coverage_sd": math.sqrt(cov * (1 - cov) / n) if n else math.nan,
            "bias": float(d.mean()) if n else math.nan,
            "bias_err": float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan,
            "mean_err": float(e.mean()) if n else math.nan,
            "rms_pull": float(np.sqrt(np.mean((d / e) ** 2))) if n else math.nan,
            "mean_tasks": float(np.mean([r["tasks"] for r in runs])) if runs else math.nan,
            "states": dict(sorted(states.items()))}


def runs_of(kind: str, rules: int, n_runs: int) -> int:
    """Runs of a case: ``n_runs`` for the two designed shapes under rules 2 and the newest
    (the before and after), a tenth of it (at least 2) for rules 1 and the held-out shapes."""
    main = kind in ("p_c", "J_flock") and rules in (2, refine.RULES[-1])
    return n_runs if main else max(2, n_runs // 10)


def _case(args) -> dict[str, Any]:
    kind, grid, rules, n_runs, seed, cache = args
    path = Path(cache) / f"{kind}_{grid}_{rules}_{n_runs}_{seed}.json" if cache else None
    if path is not None and path.exists():
        return json.loads(path.read_text()) | {"cpu_s": 0.0}
    t0 = time.process_time()
    runs = [one_run(kind, grid, rules, i, seed) for i in range(n_runs)]
    out = {"kind": kind, "grid": grid, "rules": rules, "summary": summarise(runs), "runs": runs}
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(out))
        tmp.replace(path)
    return json.loads(json.dumps(out)) | {"cpu_s": time.process_time() - t0}


def study(n_runs: int, seed: int = 23, log=lambda s: None, workers: int = 1, cache=None) -> dict[str, Any]:
    """Every case of :data:`CASES` with :func:`runs_of` runs each, on ``workers`` processes
    (each run depends only on its case, index and seed, so the result does not depend on them);
    ``cache``: a folder keeping each finished case (a rerun after a kill reuses them)."""
    out = {"command": f"python -m spvmpi.studies.refine_calibration --out docs/refine --runs {n_runs}",
           "seed": seed, "runs_per_case": n_runs, "target": TARGET, "sigma": SIGMA,
           "err_spread": ERR_SPREAD, "grids": GRIDS, "cases": []}
    jobs = [(kind, grid, rules, runs_of(kind, rules, n_runs), seed, cache) for kind, grid, rules in CASES]
    # the before-and-after rows first (the costliest), the rest after; reported in CASES order
    order = sorted(range(len(jobs)), key=lambda i: (jobs[i][3] < n_runs, i))
    if workers > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            done = dict(zip(order, pool.imap(_case, [jobs[i] for i in order])))
    else:
        done = {i: _case(jobs[i]) for i in order}
    results = [done[i] for i in range(len(jobs))]
    for c in results:
        s = c["summary"]
        log(f"{c['kind']} {c['grid']} rules {c['rules']}: coverage {s['coverage']:.3f}, bias {s['bias']:+.4f} "
            f"(mean err {s['mean_err']:.4f}), {c.pop('cpu_s'):.1f} s CPU")
        out["cases"].append(c)
    return out


def _verdict(s: dict) -> str:
    cov_ok = abs(s["coverage"] - 0.683) <= 0.03
    bias_ok = abs(s["bias"]) < s["mean_err"] / 3.0
    return ("calibrated" if cov_ok and bias_ok else
            "; ".join(w for w, bad in (("coverage off", not cov_ok), ("biased", not bias_ok)) if bad))


def render(data: dict) -> str:
    """The Markdown report of a study's JSON."""
    lines = [
        "# Calibration of the adaptive lines on synthetic data with known answers",
        "",
        f"Generated by `{data['command']}` (the JSON beside this file holds every run). "
        "Each run is a whole refinement, driven by the real planner and locator "
        "(`spvmpi.refine.run.refine_rounds`), on synthetic points with a known line "
        "(module docstring of `spvmpi.studies.refine_calibration`): a curved D_self(p0) crossing "
        "and a skewed χ(J) peak shaped like the measured N = 900 profile (the shapes the rules were designed on), "
        "and two held-out shapes the rules were not designed on (p_c_straight: a crossing straight in log D_self; "
        "J_lorentz: a symmetric Lorentzian peak), lognormal noise "
        f"(σ = {data['sigma']['p_c']} for D_self, {data['sigma']['J_flock']} for χ per replica), stated "
        f"errors uncertain by {data['err_spread']:.0%}, target {data['target']}. "
        "Rules 1 are issue 15's (main before issue 23), rules 2 and 3 issue 23's (docs/REFINE.md: rules 3 "
        "fit a window over the whole peak top or crossing region and resample the whole location). "
        "Rules 1 and the held-out shapes have a tenth of the runs of the others. "
        "Calibrated means coverage of ±err within 68.3 ± 3 % and |bias| < mean err/3.",
        "",
        "| line | start grid | rules | runs (located) | coverage of ±err | bias ± se | mean err | rms pull | mean tasks | stops | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in data["cases"]:
        s = c["summary"]
        stops = ", ".join(f"{k} {v}" for k, v in s["states"].items())
        lines.append(f"| {c['kind']} | {c['grid']} ({data['grids'][c['grid']][line_kind(c['kind'])]} points) | {c['rules']} | "
                     f"{s['runs']} ({s['located']}) | {100 * s['coverage']:.1f} ± {100 * s['coverage_sd']:.1f} % | "
                     f"{s['bias']:+.4f} ± {s['bias_err']:.4f} | {s['mean_err']:.4f} | {s['rms_pull']:.2f} | "
                     f"{s['mean_tasks']:.1f} | {stops} | {_verdict(s)} |")
    lines += ["", "## By stop state", "",
              "The same runs split by where each line stopped: a row's coverage can be near 68 % only because "
              "over-covering lines (err far above their rms deviation) and under-covering ones are mixed.", "",
              "| line | start grid | rules | stopped at | runs | coverage of ±err | rms pull | mean err | rms deviation | runs with \\|pull\\| > 3 |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for c in data["cases"]:
        for state, st in by_state(c["runs"]).items():
            lines.append(f"| {c['kind']} | {c['grid']} | {c['rules']} | {state} | {st['n']} | "
                         f"{100 * st['coverage']:.1f} % | {st['rms_pull']:.2f} | {st['mean_err']:.4f} | "
                         f"{st['rms_dev']:.4f} | {st['tail']} |")
    return "\n".join(lines) + "\n"


def by_state(runs: Sequence[dict]) -> dict[str, dict[str, float]]:
    """Per stop state of the located runs: their number, coverage of ±err, rms pull, mean
    stated error, rms deviation from the truth and the runs with |pull| > 3."""
    out: dict[str, dict[str, float]] = {}
    ok = [r for r in runs if math.isfinite(r["value"]) and math.isfinite(r["err"]) and r["err"] > 0]
    for state in sorted({r["status"] for r in ok}):
        sel = [r for r in ok if r["status"] == state]
        d = np.array([r["value"] - r["truth"] for r in sel])
        e = np.array([r["err"] for r in sel])
        out[state] = {"n": len(sel), "coverage": float(np.mean(np.abs(d) <= e)),
                      "rms_pull": float(np.sqrt(np.mean((d / e) ** 2))), "mean_err": float(e.mean()),
                      "rms_dev": float(np.sqrt(np.mean(d * d))), "tail": int(np.sum(np.abs(d / e) > 3))}
    return out


def write(data: dict, out_dir) -> tuple[Path, Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    j, m = out / "calibration.json", out / "calibration.md"
    j.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    m.write_text(render(data))
    return j, m


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.studies.refine_calibration",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="folder for calibration.json and calibration.md")
    ap.add_argument("--runs", type=int, default=1000, help="runs per case (default 1000)")
    ap.add_argument("--seed", type=int, default=23)
    ap.add_argument("--workers", type=int, default=1, help="processes (the result does not depend on it)")
    ap.add_argument("--cache", default=None, help="folder keeping each finished case (reused when rerun)")
    a = ap.parse_args(argv)
    if a.runs < 2:
        print(f"{ap.prog}: error: --runs must be an integer >= 2, got {a.runs}", file=sys.stderr)
        return 2
    if a.workers < 1:
        print(f"{ap.prog}: error: --workers must be an integer >= 1, got {a.workers}", file=sys.stderr)
        return 2
    data = study(a.runs, a.seed, log=lambda s: print(s, file=sys.stderr, flush=True), workers=a.workers,
                 cache=a.cache)
    for p in write(data, a.out):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
