"""The self-consistent flock (theory.selfconsistent) at the cage stiffness of the many-cell
spectrum (theory.normal_modes, no fit) against SPV simulations of the flocking solid; writes a
small JSON data file with its provenance.

For each p0: the relaxed N = 100 configuration of normal_modes_study (Poisson seed 1), its
mu k_eff; the FP prediction of vbar/v0 = <cos theta>, phi = <cos phi_v> and the mean-field onset
J (theory.selfconsistent.J_onset), or "no flocking root"; then `replicas` SPV runs per J
(v0 = 1, Dr = 0.5, dt = 0.01, polarities uniform from each seed, t_burn = 100, t_prod = 200)
with the Vicsek order parameter phi (engine series) averaged over the production.
Run: python -m spvmpi.studies.flock_study --out docs/theory_data/flock.json
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from spvmpi.engine.params import ModelParams
from spvmpi.engine.tissue import Tissue
from spvmpi.studies import normal_modes as nm
from spvmpi.studies.normal_modes_study import with_provenance, write_json
from spvmpi.theory import selfconsistent as sc

GRID = sc.Grid(24, 32)


def _prediction(mu_k: float, J: float) -> dict:
    try:
        fl = sc.solve(1.0, 0.5, mu_k, J, grid=GRID)
        return {"order": fl.order, "phi": fl.phi, "grid_error": fl.grid_error}
    except sc.NoFlockingSolution as exc:
        return {"order": None, "phi": None, "none": str(exc)}


def _phi_run(tissue: Tissue, p0: float, J: float, seed: int, dt=0.01, t_burn=100.0,
             t_prod=200.0) -> float:
    run = Tissue(tissue.positions, tissue.box_size, seed=seed)
    params = ModelParams(p0=p0, J=J, v0=1.0, Dr=0.5)
    rng = np.random.default_rng(seed)
    run.advance(params, int(t_burn / dt), dt=dt, rng=rng)
    out = run.advance(params, int(t_prod / dt), dt=dt, rng=rng, series_every=10, series=("phi",))
    return float(np.mean(out["phi"]))


def study(p0s=(3.0, 3.1, 3.2), Js=(0.5, 1.0, 2.0, 4.0), replicas: int = 4, n_cells: int = 100):
    t0 = time.time()
    recs = []
    for p0 in p0s:
        tissue = Tissue.random(n_cells, seed=1)
        nm.relax(tissue, ModelParams(p0=p0))
        mu_k = nm.predict(tissue, ModelParams(p0=p0, v0=1.0, Dr=0.5)).mu_k_eff
        try:
            onset = sc.J_onset(1.0, 0.5, mu_k, grid=GRID)
        except sc.NoFlockingSolution:
            onset = None
        rows = []
        for J in Js:
            phis = [_phi_run(tissue, p0, J, s) for s in range(1, replicas + 1)]
            rows.append({"J": J, "phi_measured": float(np.mean(phis)),
                         "phi_err": float(np.std(phis, ddof=1) / np.sqrt(replicas)),
                         **{f"pred_{k}": v for k, v in _prediction(mu_k, J).items()}})
        recs.append({"N": n_cells, "p0": p0, "v0": 1.0, "Dr": 0.5, "replicas": replicas,
                     "mu_k_eff": mu_k, "J_onset_predicted": onset, "rows": rows})
    return with_provenance("python -m spvmpi.studies.flock_study", t0, recs, p0=list(p0s),
                           J=list(Js), replicas=replicas)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.studies.flock_study")
    ap.add_argument("--out", required=True)
    ap.add_argument("--replicas", type=int, default=4)
    args = ap.parse_args(argv)
    write_json(study(replicas=args.replicas), args.out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
