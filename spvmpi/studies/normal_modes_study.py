"""The normal-mode predictions (theory.normal_modes) against SPV simulations from the same
relaxed configurations: writes a small JSON data file with its provenance.

For each N and p0: a Poisson configuration (seed 1) relaxed by gradient descent (v0 = 0), its
Hessian and spectrum; then `replicas` independent runs (seeds 1..replicas) at each v0 with
Dr = 0.5, J = 0, dt = 0.01 (engine Euler scheme), t_burn = 20, t_prod = 400, frames every 0.5;
MSD in the centre-of-mass frame at the lags and the variance about the relaxed positions.
Error bars: standard error over replicas. Run:
    python -m spvmpi.studies.normal_modes_study --out docs/theory_data/normal_modes.json
"""
from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from spvmpi.engine.params import ModelParams
from spvmpi.engine.tissue import Tissue
from spvmpi.studies import normal_modes as nm
from spvmpi.theory.normal_modes import mode_sums

LAGS = (0.5, 2.0, 10.0, 50.0)


def one_configuration(n_cells: int, p0: float, v0s, replicas: int, t_prod: float = 400.0,
                      dt: float = 0.01) -> dict:
    tissue = Tissue.random(n_cells, seed=1)
    relax = nm.relax(tissue, ModelParams(p0=p0))
    pred = nm.predict(tissue, ModelParams(p0=p0, v0=1.0, Dr=0.5))
    rec = {"N": n_cells, "p0": p0, "J": 0.0, "Dr": 0.5, "dt": dt, "t_prod": t_prod,
           "replicas": replicas, "relax": relax, "hessian_accuracy": pred.hessian_accuracy,
           "zero_modes": list(pred.zero_modes), "lambda_min": float(pred.eigenvalues[2]),
           "lambda_max": float(pred.eigenvalues[-1]), "mu_k_eff": pred.mu_k_eff, "runs": []}
    for v0 in v0s:
        params = ModelParams(p0=p0, v0=v0, Dr=0.5)
        sums = mode_sums(pred.eigenvalues[2:], n_cells, v0, 0.5, 1.0, dt=dt)
        sims = [nm.simulate(tissue, params, seed=s, lags=LAGS, t_prod=t_prod, dt=dt)
                for s in range(1, replicas + 1)]
        msd = np.array([r["msd"] for r in sims])
        a2 = np.array([r["alpha2"] for r in sims])
        var = np.array([r["variance"] for r in sims])
        rec["runs"].append({
            "v0": v0, "lags": list(LAGS),
            "msd_predicted": (pred.msd(LAGS) * v0**2).tolist(),
            "msd_measured": msd.mean(axis=0).tolist(),
            "msd_err": (msd.std(axis=0, ddof=1) / np.sqrt(replicas)).tolist(),
            "variance_predicted": sums["variance"], "variance_euler": sums["variance_euler"],
            "plateau_predicted": sums["plateau"], "plateau_euler": sums["plateau_euler"],
            "variance_measured": float(var.mean()),
            "variance_err": float(var.std(ddof=1) / np.sqrt(replicas)),
            "alpha2_measured": a2.mean(axis=0).tolist(),
            "alpha2_err": (a2.std(axis=0, ddof=1) / np.sqrt(replicas)).tolist(),
            "flips_per_replica": float(np.mean([r["flips"] for r in sims]))})
    return rec


def study(sizes=(100,), p0s=(3.0, 3.1, 3.2), v0s=(0.1, 1.0), replicas: int = 16) -> dict:
    t0 = time.time()
    recs = [one_configuration(n, p0, v0s, replicas) for n in sizes for p0 in p0s]
    return with_provenance("python -m spvmpi.studies.normal_modes_study", t0, recs,
                           sizes=list(sizes), p0=list(p0s), v0=list(v0s), replicas=replicas)


def with_provenance(command: str, t0: float, records: list, **fields) -> dict:
    """{"provenance": command, fields, python version, wall time, date; "configurations"}."""
    prov = {"command": command, **fields, "python": platform.python_version(),
            "wall_s": round(time.time() - t0, 1), "date": time.strftime("%Y-%m-%d", time.gmtime())}
    return {"provenance": prov, "configurations": records}


def write_json(data: dict, path: str) -> None:
    """Write once the study has finished (a failed study leaves no file)."""
    with open(path, "w") as fh:
        json.dump(data, fh, indent=1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.studies.normal_modes_study")
    ap.add_argument("--out", required=True)
    ap.add_argument("--sizes", type=int, nargs="+", default=[100])
    ap.add_argument("--replicas", type=int, default=16)
    args = ap.parse_args(argv)
    write_json(study(sizes=tuple(args.sizes), replicas=args.replicas), args.out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
