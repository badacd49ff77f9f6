"""Point errors at real state points (issue 23): are the stated errors of φ, χ_φ and D_self the
scatter they claim?

``python -m spvmpi.studies.point_errors --out docs/point_errors [--segments 8 --runs 12 --steps 512000]``
writes ``point_errors.json`` and ``point_errors.md`` (rendered from the JSON by :func:`render`):

1. **Replica scatter against the within-replica errors**, from the committed reduced data of
   the reduced reproduction (docs/reproduction/reduced/phase.json: 110 points of 2 replicas;
   finite_size.json: 36 points of 3), every point with ≥ 2 replicas: with fewer than
   :data:`~spvmpi.analysis.stats.MIN_SCATTER_REPLICAS` replicas the point error is the
   within-replica errors propagated, err = √(Σσ_i²)/n, so with equal σ_i each replica's error
   is σ = err·√n, and χ² = Σ_points Σ_i (x_i − x̄)²/σ² has Σ(n − 1) degrees of freedom if the
   errors are right. Reported: χ²/dof with its 1σ band √(2/dof), per observable and file. (The
   files do not keep the σ_i themselves; equal σ_i is the approximation, and the paper-scale
   reduced data keep no per-replica values at all, so their ≥ 4-replica points cannot be used.)
2. **Segment protocol**: long engine runs at one small liquid point (N = 16, p0 = 3.9,
   J = 0.5, as tests/physics/test_analysis_calibration.py) are cut into independent segments
   (a gap of one segment's 1/8 dropped between them, ≫ the correlation times), each analysed
   alone by the pipeline's own compute functions (:mod:`spvmpi.analysis.measure`: ``phi``,
   ``chi_phi``, ``d_self``), with two-time curves up to lags of :data:`LAG_FRACTION` of the
   segment, so that D_self's origin jackknife has 16 blocks
   (:func:`spvmpi.analysis.motion.d_self_origin_jackknife`). Every segment of every run is an
   independent draw at the same state point, so the pulls are taken about the grand mean of
   all M segments, (x_s − x̄)/σ_s·√(M/(M − 1)); they should have rms 1 (its sd ≈ 1/√(2M)), or
   √(ν/(ν − 2)) for errors with ν degrees of freedom.

   Diagnosis of the former rms pulls 1.21 (φ), 1.58 (χ_φ), 1.30 (D_self) with 8 segments of
   7000 steps: at this point τ_int(φ) ≈ 30 samples and τ_int((φ − ⟨φ⟩)²) ≈ 14 (measured on two
   runs of 4·10⁵ steps), so a segment of 1750 samples is ~60 τ_int: the windowed τ̂_int is then
   uncertain by √(2(2W + 1)/n) ≈ 60 % (Madras & Sokal 1988), an error with ν ≈ 6 degrees of
   freedom, not the n_eff − 1 ≈ 40 stated, and t₆ pulls have rms 1.22; χ_φ's jackknife had 8
   blocks (7 dof, t₇ rms 1.18) of ~7 τ_int, too short to be independent; D_self had 2 origin
   blocks (1 dof, no finite rms). The estimators now state ν = n/(2W + 1)
   (:func:`spvmpi.analysis.stats.gamma_error`) and the segments are long enough (64000 steps)
   for errors with ν ≳ 15.

Units: φ, χ_φ, D_self dimensionless; steps of dt = 0.01 (time 1/(μ K_A A0)).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["replica_chi2", "segment_pulls", "pull_summary", "render", "main", "REDUCED", "LAG_FRACTION"]

REDUCED = ("docs/reproduction/reduced/phase.json", "docs/reproduction/reduced/finite_size.json")
#: two-time curves of a segment reach lags of this fraction of its span (module docstring, 2)
LAG_FRACTION = 1.0 / 32.0
OBS = ("phi", "chi", "d_self")


def replica_chi2(paths: Sequence[str] = REDUCED, root: Path | None = None) -> list[dict[str, Any]]:
    """Pooled χ² of the replica scatter against the within-replica errors (module docstring, 1);
    ``paths`` relative to ``root``, the repository checkout (default: the current directory, where
    the command runs)."""
    root = Path.cwd() if root is None else root
    rows = []
    for rel in paths:
        pts = json.loads((Path(root) / rel).read_text())["points"]
        for k in OBS:
            chi2, dof, n_pts = 0.0, 0, 0
            for p in pts:
                vals = [v for v in (p.get("replicas") or {}).get(k, []) if v is not None]
                err, method = p.get(k + "_err"), str(p.get(k + "_method", ""))
                if len(vals) < 2 or not err or not method.startswith("within"):
                    continue
                v = np.asarray(vals, dtype=np.float64)
                sigma = err * math.sqrt(v.size)
                chi2 += float(np.sum((v - v.mean()) ** 2) / sigma**2)
                dof += v.size - 1
                n_pts += 1
            if dof:
                rows.append({"file": rel, "observable": k, "points": n_pts, "dof": dof, "chi2": chi2,
                             "chi2_dof": chi2 / dof, "band": math.sqrt(2.0 / dof)})
    return rows


JOB = """
name = "segments"
n_cells = [16]
p0 = [3.9]
J = [0.5]
replicas = {runs}
seed = 2023
dt = 0.01
equilibration_steps = 1000
production_steps = {steps}
series_every = 4
observables = ["phi", "chi_phi", "msd", "d_self"]
output = "{out}"

[frames]
origin_every = 500
max_lag = {max_lag}
per_decade = 6
"""


class _Segment:
    """A piece of one task's series and frames, shaped like :class:`spvmpi.analysis.load.TaskHandle`
    so that :class:`spvmpi.analysis.measure.TaskData` analyses it as a task of its own."""

    def __init__(self, handle, lo: int, hi: int, series: dict, steps, positions):
        self.attrs = dict(handle.attrs)
        self.path, self.task_id = handle.path, f"{handle.task_id}[{lo}:{hi}]"
        s = series["step"]
        keep = (s >= lo) & (s < hi)
        self._series = {k: np.asarray(v)[keep] for k, v in series.items()}
        f = (steps >= lo) & (steps < hi)
        self._steps, self._pos = steps[f] - lo, positions[f]

    def series(self, names=None):
        return self._series

    def frame_steps(self):
        return self._steps

    def contents(self):
        return {"series": list(self._series), "frames": ["positions"]}

    def frames(self, which=("positions",)):
        return {"positions": self._pos}


def segment_pulls(runs: int = 12, steps: int = 512000, segments: int = 8, workdir=None) -> dict[str, Any]:
    """Run ``runs`` engine tasks of ``steps`` production steps, cut each into ``segments``
    segments, analyse each alone, and return the pulls' rms per observable (module docstring, 2)."""
    from spvmpi.analysis import measure
    from spvmpi.analysis.load import iter_tasks
    from spvmpi.ensemble.runner import run_job  # the ensemble, not the command line
    from spvmpi.analysis.task_analysis import AnalysisConfig

    seg_len = steps // segments
    gap = seg_len // 8
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        job = Path(tmp) / "job.toml"
        job.write_text(JOB.format(runs=runs, steps=steps, out=Path(tmp) / "run",
                                  max_lag=int((seg_len - gap) * LAG_FRACTION)))
        if run_job(str(job), use_mpi=False, progress=False)["status"] != "complete":
            raise RuntimeError("the segment runs failed")
        cfg = AnalysisConfig(make_figures=False, max_lag_fraction=LAG_FRACTION)
        est: dict[str, list] = {k: [] for k in OBS}
        per_run = []
        for h in iter_tasks(Path(tmp) / "run"):
            ser = h.series()
            st, pos = h.frame_steps(), h.frames(("positions",))["positions"]
            t0 = int(st[0])
            run_est: dict[str, list] = {k: [] for k in OBS}
            for s in range(segments):
                lo = t0 + s * seg_len + gap
                td = measure.TaskData(_Segment(h, lo, t0 + (s + 1) * seg_len, ser, st, pos), cfg)
                run_est["phi"].append(measure.phi(td)["phi"])
                run_est["chi"].append(measure.chi_phi(td)["chi"])
                run_est["d_self"].append(measure.d_self(td)["d_self"])
            for k in OBS:
                est[k] += run_est[k]
            per_run.append({k: [[e.value, e.err, e.dof] for e in run_est[k]] for k in OBS})
    out = {"runs": runs, "steps": steps, "segments": segments, "segment_steps": seg_len - gap,
           "lag_fraction": LAG_FRACTION, "observables": {}}
    out["observables"] = {k: pull_summary(est[k]) for k in OBS}
    out["per_run"] = per_run
    return out


def pull_summary(ests) -> dict[str, Any]:
    """Pulls of independent estimates of one quantity about their mean,
    (x_s − x̄)/σ_s·√(M/(M − 1)), and what calibrated errors predict: rms 1 ± 1/√(2M) for exact
    errors; an error with ν degrees of freedom gives t_ν pulls, rms √(ν/(ν − 2)) (none for
    ν ≤ 2) and P(|t_ν| ≤ 1) within ±1."""
    from scipy import stats as st

    v = np.array([e.value for e in ests], dtype=np.float64)
    e = np.array([e.err for e in ests], dtype=np.float64)
    nu = np.array([e.dof for e in ests], dtype=np.float64)
    ok = np.isfinite(v) & np.isfinite(e) & (e > 0)
    M = int(ok.sum())
    if M < 2:
        return {"pulls": M, "rms_pull": math.nan, "dof_median": math.nan, "expected_within_1": math.nan,
                "scatter_over_rms_err": math.nan, "corr_value_err": math.nan,
                "rms_sd": math.nan, "within_1": math.nan, "expected_rms": math.nan}
    p = (v[ok] - v[ok].mean()) / e[ok] * math.sqrt(M / (M - 1))
    nu = nu[ok]
    fin = np.isfinite(nu)
    p1 = np.where(fin, 2 * st.t.cdf(1.0, np.where(fin, nu, 1.0)) - 1, 0.682689)
    big = np.where(fin, nu, np.inf)
    exp_rms = float(np.sqrt(np.mean(np.where(big > 2, big / np.maximum(big - 2, 1e-300), np.inf))))
    # the scatter of the values against the rms stated error: 1 ± 1/√(2(M − 1)) for errors right
    # on average, whatever their correlation with the values (which moves the rms pull)
    ratio = float(v[ok].std(ddof=1) / math.sqrt(np.mean(e[ok] ** 2)))
    return {"pulls": M, "rms_pull": float(np.sqrt(np.mean(p**2))), "dof_median": float(np.median(nu)),
            "scatter_over_rms_err": ratio, "corr_value_err": float(np.corrcoef(v[ok], e[ok])[0, 1]),
            "expected_within_1": float(np.mean(p1)), "rms_sd": float(1.0 / math.sqrt(2.0 * M)),
            "within_1": float(np.mean(np.abs(p) <= 1)),
            "expected_rms": exp_rms if math.isfinite(exp_rms) else math.nan}


def render(data: dict) -> str:
    """The Markdown report of :func:`main`'s JSON."""
    L = ["# Point errors at real state points", "",
         f"Generated by `{data['command']}` (module docstring of `spvmpi.studies.point_errors`).", "",
         "## Replica scatter against the within-replica errors (committed reduced data)", "",
         "χ² = Σ_points Σ_i (x_i − x̄)²/σ², σ = err·√n (equal within-replica errors assumed; the files "
         "keep the replica values, not their errors). Calibrated errors give χ²/dof = 1 ± √(2/dof).", "",
         "| file | observable | points | dof | χ²/dof | 1σ band |", "|---|---|---|---|---|---|"]
    for r in data["replica_chi2"]:
        L.append(f"| {r['file']} | {r['observable']} | {r['points']} | {r['dof']} | {r['chi2_dof']:.2f} | ± {r['band']:.2f} |")
    s = data["segments"]
    L += ["", "## Segment protocol", "",
          f"{s['runs']} engine runs of N = 16, p0 = 3.9, J = 0.5 (dt = 0.01), {s['steps']} production steps each, cut "
          f"into {s['segments']} segments of {s['segment_steps']} steps (gaps dropped between them), each analysed "
          f"alone by the pipeline's compute functions (two-time curves up to {s['lag_fraction']:.4g} of the segment); "
          "pulls about the grand mean of all segments. Errors calibrated and known exactly give rms pull "
          "1 ± 1/√(2 n); an error with ν degrees of freedom gives t_ν pulls, rms √(ν/(ν − 2)) (none for ν ≤ 2; "
          "the mean over the pulls is shown), "
          "so the fraction within ±1 is compared with its expectation P(|t_ν| ≤ 1) (binomial sd shown). "
          "sd/rms err: the scatter of the segment values over their rms stated error, 1 ± 1/√(2(n − 1)) "
          "for errors right on average; corr: the correlation of the values with their errors (an error "
          "that grows with its value, as a variance's does, gives the low values small errors and "
          "raises the rms pull above both).", "",
          "| observable | pulls | rms pull | sd of rms | t_ν rms | median dof | within ±1 | expected within ±1 "
          "| sd/rms err | corr |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for k in (k for k in OBS if k in s["observables"]):
        o = s["observables"][k]
        sd = math.sqrt(o["expected_within_1"] * (1 - o["expected_within_1"]) / o["pulls"])
        L.append(f"| {k} | {o['pulls']} | {o['rms_pull']:.2f} | {o['rms_sd']:.2f} | {o['expected_rms']:.2f} | "
                 f"{o['dof_median']:.0f} | "
                 f"{100 * o['within_1']:.0f} % | {100 * o['expected_within_1']:.0f} ± {100 * sd:.0f} % | "
                 f"{o['scatter_over_rms_err']:.2f} | {o['corr_value_err']:+.2f} |")
    return "\n".join(L) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.studies.point_errors", description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--steps", type=int, default=512000)
    ap.add_argument("--segments", type=int, default=8)
    a = ap.parse_args(argv)
    for name, v, lo in (("--runs", a.runs, 1), ("--segments", a.segments, 2), ("--steps", a.steps, 1000 * a.segments)):
        if v < lo:
            print(f"{ap.prog}: error: {name} must be >= {lo}, got {v}", file=sys.stderr)
            return 2
    data = {"command": f"python -m spvmpi.studies.point_errors --out {a.out} --runs {a.runs} --steps {a.steps} "
                       f"--segments {a.segments}",
            "replica_chi2": replica_chi2(), "segments": segment_pulls(a.runs, a.steps, a.segments)}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "point_errors.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    (out / "point_errors.md").write_text(render(data))
    print(out / "point_errors.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
