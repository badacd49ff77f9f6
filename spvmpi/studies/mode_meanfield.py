"""The caged-velocity statistics of the relaxed tissues from their mode sums (variance and
correlation times, theory.caged_modes) and the mean-field onset built on them, at every point of
the network study; writes docs/theory_data/caged_modes.json.

Input: the spectra that spvmpi.studies.network_onset stores beside its task files
(WORK/net_p{p0}_N{N}_s{seed}_eig.npy: the non-translation eigenvalues of each relaxed
configuration's Hessian). Per (p0, D_r, N): sigma_w^2, tau_w2, tau_dir and the zero crossing
t_zero of C_w(t) per configuration (mean and standard error over the configurations); the
mean-field J_c (theory.caged_modes.response / onset_from_response; at the (p0, D_r, N) of MF_AT) on
the spectrum pooled over
the configurations of that N in BINS bins of equal mode count, bracketing v0 chi(J) = 1 by
steps of a factor STEP in J from START D_r (the response at each J from CELLS tagged cells, antithetic +-V,
Euler dt = 0.01 as the network). N enters only through the spectrum (its low-frequency end).
Run:  python -m spvmpi.studies.mode_meanfield --work WORK --out docs/theory_data/caged_modes.json
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from spvmpi.studies import network_onset as net
from spvmpi.theory import caged_modes as cm

#: bracket search in J/D_r: start, factor per step, at most this many evaluations
START, STEP, MAX_EVALS = 0.8, 1.25, 8
BINS, CELLS, V, T_EQUIL, T_PROD, DT = 8, 300, 0.04, 20.0, 60.0, 0.01
#: spectra the mean field is evaluated on: the largest N at every point, and N = 400 at the
#: central point (the N dependence through the spectrum's low-frequency end)
MF_AT = {(p0, Dr, 900) for p0, Dr in net.POINTS} | {(3.1, 0.5, 400)}


def spectra(work: str, p0: float, n_cells: int) -> list[np.ndarray]:
    out = []
    for s in range(1, 64):
        path = os.path.join(work, f"net_p{p0:g}_N{n_cells}_s{s}_eig.npy")
        if os.path.exists(path) and os.path.exists(path.replace("_eig.npy", ".json")):
            out.append(np.load(path))
    return out


def _mean_se(x) -> list:
    x = np.asarray(x, dtype=float)
    return [float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan]


def mean_field(lams: list[np.ndarray], n_cells: int, Dr: float, seed: int) -> dict:
    """Bracket v0 chi(J) = 1 by steps of a factor STEP in J from START * D_r (up while chi < 1,
    down while chi > 1); J_c by interpolation between the bracketing pair."""
    rates, weights = cm.spectral_bins(np.concatenate(lams), 1.0, BINS)
    done: dict[float, tuple] = {}
    f = START
    for k in range(MAX_EVALS):
        J = round(f * Dr, 4)
        done[J] = cm.response(rates, weights, J, seed + k, Dr=Dr, V=V, dt=DT, t_equil=T_EQUIL,
                              t_prod=T_PROD, n_cells=CELLS)
        Js = sorted(done)
        ys = [done[j][0] for j in Js]
        if any(a < 1.0 <= b for a, b in zip(ys, ys[1:])):
            break
        f = f * STEP if done[J][0] < 1.0 else f / STEP
    Js = sorted(done)
    chi, err = [done[j][0] for j in Js], [done[j][1] for j in Js]
    Jc, Jc_err = cm.onset_from_response(Js, chi, err)
    s2_binned = float(np.sum(weights * Dr / (Dr + rates)))  # v0 = 1
    return {"J": Js, "chi": chi, "chi_err": err, "J_c": None if math.isnan(Jc) else Jc,
            "J_c_err": None if math.isnan(Jc_err) else Jc_err, "bins": BINS,
            "sigma_w2_binned": s2_binned * (1 - 1.0 / n_cells)}


def study(work: str, sizes=net.SIZES, mf_at=frozenset(MF_AT)) -> dict:
    t0 = time.process_time()
    rows = []
    for k, (p0, Dr) in enumerate(net.POINTS):
        for n in sizes:
            lams = spectra(work, p0, n)
            if not lams:
                continue
            ct = [cm.correlation_times(lam, n, 1.0, Dr, 1.0) for lam in lams]
            row = {"p0": p0, "Dr": Dr, "N": n, "configs": len(lams),
                   **{key: _mean_se([c[key] for c in ct]) for key in ct[0]}}
            if (p0, Dr, n) in mf_at:
                row["mean_field"] = mean_field(lams, n, Dr, 1000 * k + n)
            rows.append(row)
            print(row, flush=True)
    return {"provenance": {"command": "python -m spvmpi.studies.mode_meanfield --work WORK "
                                      "--out docs/theory_data/caged_modes.json",
                           "spectra": "spvmpi.studies.network_onset task spectra",
                           "bins": BINS, "cells": CELLS, "V": V, "t_equil": T_EQUIL,
                           "t_prod": T_PROD, "dt": DT, "search": [START, STEP, MAX_EVALS],
                           "cpu_s": round(time.process_time() - t0, 1),
                           "date": time.strftime("%Y-%m-%d", time.gmtime())}, "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.studies.mode_meanfield")
    ap.add_argument("--work", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    net.write_document(args.out, study(args.work))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
