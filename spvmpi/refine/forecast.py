"""The refine dry run's task count: the job's own rules simulated on synthetic lines (issue 26).

The bisection count of :func:`spvmpi.refine.plan.estimate_tasks` is a lower bound: it assumes
the point noise never limits a line. On the committed jobs it was 1.3–3.6× below what ran,
because noisy lines raise their replicas (doubling up to ``max_replicas``) at the points that
fix them, several times over as the bracket moves, and some stop only at their resolution or at
``max_rounds``. :func:`forecast` instead runs the job's whole refinement,
:func:`spvmpi.refine.run.refine_rounds` with the real planner and locator
(:func:`spvmpi.refine.plan.next_points`, :func:`~spvmpi.refine.plan.measure_line`, replicas
combined by :func:`spvmpi.analysis.stats.combine_replicas`, the job's budget, rules and rounds),
on synthetic lines whose shape and per-replica noise come from a *noise model* fitted to the
committed measured refinements (:func:`fit_model`, stored in ``noise_model.json`` beside this
module):

* **p_c lines**: D_self(p0) = 10^(−3 + 3 tanh(k (p0 − p_c))), k the median steepness of the
  measured crossings (log10 D_self rises by 3k per unit p0 at D_self = 10⁻³); one replica's
  value is lognormal about it with σ_D(T) = σ_D,ref √(T_ref/T), T = production_steps·dt the
  production time (the error of a time average over T; the measured σ_D,ref is at T_ref);
* **J_flock lines**: χ_φ(J) the skewed peak of :func:`peak_profile` (as the measured N = 900
  profile), of full width at half maximum log FWHM = log c + b x + (d + g x) log(D_r/0.5) +
  e log(N/400), x = p0 − 3.1 (a least-squares fit of the measured widths: wider at larger D_r,
  more so in the liquid, wider in the liquid and at smaller N),
  one replica lognormal with σ_χ(N) = σ_χ,400·(N/400)^a.

Each of ``runs`` refinements draws every line's true position uniformly inside its bracket
(one round-0 spacing from either end) and fresh noise; the estimate is the mean number of
distinct tasks, with the 10–90 % range of the runs. Seeds are fixed, so the estimate of a job
is the same on every call. Units: p0 dimensionless, J in μ K_A A0, T in 1/(μ K_A A0).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from spvmpi.analysis.stats import Estimate, combine_replicas
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError
from spvmpi.refine.plan import Line, RefineSpec, make_lines, measure_line

__all__ = ["NoiseModel", "MODEL_FILE", "crossing_profile", "peak_profile", "fit_model", "load_model",
           "simulate", "forecast", "ran_tasks", "forecast_table", "main", "RUNS", "P0_REF", "N_REF", "DR_REF"]

#: the committed noise model (``python -m spvmpi.refine.forecast fit ...``, first key ``command``)
MODEL_FILE = Path(__file__).with_name("noise_model.json")
#: refinements simulated per estimate
RUNS = 12
P0_REF, N_REF, DR_REF = 3.1, 400, 0.5
_SKEW, _BASE = 0.85, 0.02        # the peak's skew and baseline (as the measured N = 900 profile)
_ERR_SPREAD = 0.3                # a replica's stated error is uncertain by this (lognormal sd)


def crossing_profile(p0, p_c: float, k: float):
    """D_self(p0) of a synthetic p_c line (dimensionless): 10^(−3 + 3 tanh(k (p0 − p_c)));
    D_self(p_c) = 10⁻³ exactly."""
    return 10.0 ** (-3.0 + 3.0 * np.tanh(k * (np.asarray(p0, dtype=np.float64) - p_c)))


def _half_width_unit() -> float:
    """FWHM of the peak shape at unit width w (the u-distance between its half maxima)."""
    u = np.linspace(-6.0, 6.0, 240001)
    y = np.exp(-u * u * (1.0 + _SKEW * np.tanh(u)) / 2.0) + _BASE
    above = u[y >= 0.5 * y.max()]
    return float(above.max() - above.min())


_FWHM_PER_W = _half_width_unit()


def peak_profile(J, J_c: float, fwhm: float):
    """χ_φ(J) of a synthetic J_flock line: 10 [exp(−u²(1 + s tanh u)/2) + b], u = (J − J_c)/w,
    s = 0.85, b = 0.02, w set by the full width at half maximum ``fwhm`` (J units); its maximum
    is at J_c exactly."""
    u = (np.asarray(J, dtype=np.float64) - J_c) / (fwhm / _FWHM_PER_W)
    return 10.0 * (np.exp(-u * u * (1.0 + _SKEW * np.tanh(u)) / 2.0) + _BASE)


@dataclass(frozen=True)
class NoiseModel:
    """Shape and one-replica noise of the synthetic lines (module docstring)."""

    T_ref: float             # production time of the fitted σ_D [1/(μ K_A A0)]
    sigma_d_self: float      # lognormal σ of one replica's D_self near 10⁻³, at T_ref
    k_crossing: float        # steepness k of the D_self crossing [1/p0]
    sigma_chi: float         # lognormal σ of one replica's χ_φ at its peak, at N = 400
    chi_N_exponent: float    # a in σ_χ ∝ (N/400)^a
    fwhm_ref: float          # c: the FWHM at p0 = 3.1, D_r = 0.5, N = 400 [J units]
    fwhm_p0_slope: float     # b: d log FWHM / d p0
    fwhm_Dr_exponent: float  # d: d log FWHM / d log D_r at p0 = 3.1
    fwhm_Dr_p0_slope: float  # g: its change per unit p0
    fwhm_N_exponent: float   # e: d log FWHM / d log N

    def sigma(self, kind: str, spec: JobSpec) -> float:
        if kind == "p_c":
            T = spec.production_steps * spec.dt
            return self.sigma_d_self * math.sqrt(self.T_ref / T)
        return self.sigma_chi * (spec.n_cells[0] / N_REF) ** self.chi_N_exponent

    def fwhm(self, spec: JobSpec, p0: float) -> float:
        Dr = float(spec.grid["Dr"][0]) if "Dr" in spec.grid else 0.5
        x = p0 - P0_REF
        return self.fwhm_ref * math.exp(self.fwhm_p0_slope * x
                                    + (self.fwhm_Dr_exponent + self.fwhm_Dr_p0_slope * x) * math.log(Dr / DR_REF)
                                    + self.fwhm_N_exponent * math.log(spec.n_cells[0] / N_REF))


# --------------------------------------------------------------------------------------------
# The noise model from committed refinements
# --------------------------------------------------------------------------------------------
def _fwhm_of(J: np.ndarray, chi: np.ndarray) -> float:
    """Full width at half maximum of a measured χ_φ(J) profile (linear between points; a side
    that never falls to half the maximum ends at the bracket's edge)."""
    k = int(np.argmax(chi))
    half = 0.5 * chi[k]
    lo, hi = J[0], J[-1]
    for i in range(k, 0, -1):
        if chi[i - 1] <= half:
            lo = J[i - 1] + (half - chi[i - 1]) * (J[i] - J[i - 1]) / (chi[i] - chi[i - 1])
            break
    for i in range(k, len(J) - 1):
        if chi[i + 1] <= half:
            hi = J[i] + (chi[i] - half) * (J[i + 1] - J[i]) / (chi[i] - chi[i + 1])
            break
    return float(hi - lo)


def fit_model(paths: Sequence[str]) -> dict[str, Any]:
    """The :class:`NoiseModel` fitted to committed reduced refinements (the ``points`` and
    ``refine`` of ``analysis.paper_scale reduce`` files), with every measurement it rests on:

    * σ_D: rms over every p_c line of ``d_self_err/d_self·√n`` at its points with
      3·10⁻⁴ ≤ D_self ≤ 3·10⁻³ (half a decade about the threshold) and n ≥ 2 replicas, each scaled to T_ref by √(T/T_ref);
    * k: median over p_c lines of Δlog10 D_self/Δp0 between the fixing pair, over 3;
    * σ_χ: per J_flock line the rms of ``chi_err/chi·√n`` at its fixing points, then
      log σ_χ = log σ_χ,400 + a log(N/400) by least squares;
    * FWHM: per J_flock line the measured width, then log FWHM = log c + b x + (d + g x)
      log(D_r/0.5) + e log(N/400), x = p0 − 3.1, by least squares."""
    sig_d, ks, rows_chi, rows_w = [], [], [], []
    T_ref = None
    for path in paths:
        data = json.loads(Path(path).read_text())
        s, pts = data["settings"], data["points"]
        T = float(s["production_steps"]) * float(s["dt"])
        T_ref = T if T_ref is None else T_ref
        N, Dr = float(s["N"]), float(s.get("Dr", 0.5))
        for ln in data["refine"]["lines"]:
            if ln["kind"] == "p_c":
                P = {p["p0"]: p for p in pts if p["J"] == ln["fixed"] and "d_self" in p}
                for p in P.values():
                    if p["n_replicas"] >= 2 and 3e-4 <= p["d_self"] <= 3e-3:
                        sig_d.append(p["d_self_err"] / p["d_self"] * math.sqrt(p["n_replicas"] * T / T_ref))
                a, b = ln["fixing"]
                ks.append(math.log10(P[b]["d_self"] / P[a]["d_self"]) / (b - a) / 3.0)
            else:
                line_pts = sorted((p for p in pts if p["p0"] == ln["fixed"] and "chi" in p), key=lambda p: p["J"])
                J = np.array([p["J"] for p in line_pts])
                chi = np.array([p["chi"] for p in line_pts])
                fix = [p for p in line_pts if p["J"] in ln["fixing"]]
                s_chi = math.sqrt(np.mean([(p["chi_err"] / p["chi"]) ** 2 * p["n_replicas"] for p in fix]))
                rows_chi.append((path, ln["line"], N, s_chi))
                rows_w.append((path, ln["line"], N, Dr, ln["fixed"], _fwhm_of(J, chi)))
    X = np.array([[1.0, math.log(r[2] / N_REF)] for r in rows_chi])
    (lc, a), *_ = np.linalg.lstsq(X, np.log([r[3] for r in rows_chi]), rcond=None)
    X = np.array([[1.0, r[4] - P0_REF, math.log(r[3] / DR_REF), (r[4] - P0_REF) * math.log(r[3] / DR_REF),
                   math.log(r[2] / N_REF)] for r in rows_w])
    (lw, b, d, g, e), *_ = np.linalg.lstsq(X, np.log([r[5] for r in rows_w]), rcond=None)
    model = NoiseModel(T_ref=float(T_ref), sigma_d_self=float(np.sqrt(np.mean(np.square(sig_d)))),
                       k_crossing=float(np.median(ks)), sigma_chi=float(math.exp(lc)), chi_N_exponent=float(a),
                       fwhm_ref=float(math.exp(lw)), fwhm_p0_slope=float(b), fwhm_Dr_exponent=float(d),
                       fwhm_Dr_p0_slope=float(g), fwhm_N_exponent=float(e))
    return {"model": asdict(model), "d_self_points": len(sig_d), "crossings": len(ks),
            "chi_lines": [{"file": f, "line": ln, "N": n, "sigma_chi": sc} for f, ln, n, sc in rows_chi],
            "widths": [{"file": f, "line": ln, "N": n, "Dr": dr, "p0": p0, "fwhm": w}
                       for f, ln, n, dr, p0, w in rows_w]}


def load_model(path: Path = MODEL_FILE) -> NoiseModel:
    """The committed :class:`NoiseModel`."""
    return NoiseModel(**json.loads(Path(path).read_text())["model"])


# --------------------------------------------------------------------------------------------
# Simulated refinements
# --------------------------------------------------------------------------------------------
def _truths(lines: Sequence[Line], rs: RefineSpec, rng: np.random.Generator) -> list[float]:
    out = []
    for ln in lines:
        lo, hi = ln.bracket
        h0 = (hi - lo) / (rs.initial(ln.kind) - 1)
        out.append(float(rng.uniform(lo + h0, hi - h0)) if hi - lo > 2 * h0 else 0.5 * (lo + hi))
    return out


def simulate(spec: JobSpec, rs: RefineSpec, model: NoiseModel, run: int, seed: int = 26) -> dict[str, Any]:
    """One synthetic refinement of the job (module docstring): its distinct tasks and rounds,
    or ``tasks`` None when round 0 did not bracket a line (noise at an edge)."""
    from spvmpi.refine.run import refine_rounds

    lines = make_lines(rs)
    truth = _truths(lines, rs, np.random.default_rng([seed, run]))
    sigma = {kind: model.sigma(kind, spec) for kind in ("p_c", "J_flock")}

    def profile(i: int, ln: Line, x: float) -> float:
        if ln.kind == "p_c":
            return float(crossing_profile(x, truth[i], model.k_crossing))
        return float(peak_profile(x, truth[i], model.fwhm(spec, ln.fixed)))

    done: dict[int, Any] = {}  # a stopped line's points no longer change: its last result stands

    def measure(lns: list[Line]):
        out = []
        for i, ln in enumerate(lns):
            if ln.status != "running" and i in done:
                out.append(done[i])
                continue
            s, vals = sigma[ln.kind], {}
            for x, r in ln.points.items():
                true, reps = profile(i, ln, x), []
                for k in range(r):  # replica k of point x: its own stream, kept when replicas grow
                    z, z2 = np.random.default_rng([seed, run, i, int(round(x * 1e6)), k]).standard_normal(2)
                    v = true * math.exp(s * z - 0.5 * s * s)
                    reps.append(Estimate(v, s * v * math.exp(_ERR_SPREAD * z2), math.nan, "synthetic"))
                e = combine_replicas(reps)
                vals[x] = (e.value, e.err)
            done[i] = measure_line(ln, vals)
            out.append(done[i])
        return out

    try:
        rep = refine_rounds(spec, rs, lambda lns: "complete", measure)
    except JobSpecError:
        return {"tasks": None, "rounds": 1}
    return {"tasks": int(rep["tasks"]), "rounds": int(rep["rounds"])}


def forecast(spec: JobSpec, rs: RefineSpec, runs: int = RUNS, model: NoiseModel | None = None,
             seed: int = 26) -> dict[str, Any]:
    """The expected distinct tasks of the refine job: the mean over ``runs`` simulated
    refinements (:func:`simulate`), their 10–90 % range and mean rounds; runs whose round 0
    did not bracket a line are left out and counted (``unbracketed``). The same arguments give
    the same numbers (fixed seeds; remembered within a process)."""
    model = model or load_model()
    key = (repr(spec), rs, runs, model, seed)
    if key not in _DONE:
        _DONE[key] = _forecast(spec, rs, runs, model, seed)
    return dict(_DONE[key])


_DONE: dict[tuple, dict[str, Any]] = {}


def _forecast(spec: JobSpec, rs: RefineSpec, runs: int, model: NoiseModel, seed: int) -> dict[str, Any]:
    sims = [simulate(spec, rs, model, i, seed) for i in range(runs)]
    ok = [s for s in sims if s["tasks"] is not None]
    if not ok:
        return {"tasks": math.nan, "low": math.nan, "high": math.nan, "rounds": math.nan,
                "runs": runs, "unbracketed": runs}
    t = np.array([s["tasks"] for s in ok], dtype=np.float64)
    return {"tasks": float(t.mean()), "low": float(np.percentile(t, 10)), "high": float(np.percentile(t, 90)),
            "rounds": float(np.mean([s["rounds"] for s in ok])), "runs": runs,
            "unbracketed": runs - len(ok)}


# --------------------------------------------------------------------------------------------
# Against what ran
# --------------------------------------------------------------------------------------------
def ran_tasks(report_path: str) -> dict[str, Any]:
    """The distinct tasks a committed refinement ran: ``refine.json`` (``tasks``) or a reduced
    file of ``analysis.paper_scale`` (``refine.tasks``; ``cost.tasks`` counts every task file
    of the folder, which may hold tasks of an earlier job on it)."""
    data = json.loads(Path(report_path).read_text())
    if "refine" in data:
        return {"tasks": int(data["refine"]["tasks"]), "folder_tasks": int(data["cost"]["tasks"])}
    return {"tasks": int(data["tasks"]), "folder_tasks": None}


def forecast_table(pairs: Sequence[tuple[str, str]], runs: int = RUNS) -> str:
    """Markdown: per (job file, committed report) the bisection lower bound, the simulated
    estimate (mean and 10–90 % range) and the tasks that ran, with their ratio."""
    from spvmpi.refine.plan import estimate_tasks
    from spvmpi.refine.run import load

    out = ["| job | what ran (committed report) | lower bound (bisection) | simulated estimate (10–90 %) "
           "| ran | ran / estimate |", "|---|---|---|---|---|---|"]
    for job, report in pairs:
        spec, rs = load(job)
        bound = sum(estimate_tasks(ln, rs)["adaptive"] for ln in make_lines(rs))
        fc, ran = forecast(spec, rs, runs), ran_tasks(report)
        folder = (f" ({ran['folder_tasks']} task files in the folder)"
                  if ran["folder_tasks"] not in (None, ran["tasks"]) else "")
        out.append(f"| `{job}` | `{report}` | {bound} | {fc['tasks']:.0f} ({fc['low']:.0f}–{fc['high']:.0f}) | "
                   f"{ran['tasks']}{folder} | {ran['tasks'] / fc['tasks']:.2f} |")
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m spvmpi.refine.forecast fit REDUCED.json... --out FILE``: fit and write the
    noise model (the command is recorded in it)."""
    ap = argparse.ArgumentParser(prog="python -m spvmpi.refine.forecast")
    sub = ap.add_subparsers(dest="what", required=True)
    f = sub.add_parser("fit", help="fit the noise model to committed reduced refinements")
    f.add_argument("reduced", nargs="+")
    f.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    try:
        fitted = fit_model(args.reduced)
    except (OSError, KeyError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    command = "python -m spvmpi.refine.forecast fit " + " ".join(args.reduced) + f" --out {args.out}"
    Path(args.out).write_text(json.dumps({"command": command, **fitted}, indent=1) + "\n")
    print(args.out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
