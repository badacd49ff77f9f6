"""The harmonic network's own flocking onset J_c(oo) by finite-size scaling, at every (p0, D_r)
point the paper-scale runs measure; writes docs/theory_data/network_onset.json.

Model: theory.harmonic_network (du/dt = v0 n - mu H u with the paper's nonlinear alignment rule,
eq. 3, on each polarity; H the Hessian of the SPV energy, eq. 1, at a relaxed configuration;
the engine's Euler scheme at dt = 0.01, as the SPV runs). No Voronoi, no T1 events.

Design (one task = one relaxed configuration at one p0 and N):
- configuration `seed` (Poisson, Tissue.random) relaxed at p0 and its Hessian
  (spvmpi.studies.onset.configuration: relaxed_tissue.relaxed + local_hessian, kept in `cache`);
  a seed whose gradient descent has not converged within RELAX_STEPS (or that is not a rigid
  solid) is replaced by seed + REPLACE, then + 2 REPLACE, ... (recorded as skipped_seeds);
- for each D_r at that p0, the whole J grid of the point as K chains advanced together
  (harmonic_network.run_chains; noise seed `task_seed`), t_equil then t_prod, samples every 0.5;
- per chain: the Binder cumulant U = 2 - <m^4>/<m^2>^2 of the polar order m = |sum n_i|/N
  with its block-jackknife error over 10 time blocks (the numerical error), <m>, chi_phi =
  N var(phi) and <phi>.
The reduction (`reduce_results`): per (point, N, J) the mean over configurations and its
standard error from their scatter (which holds the configuration-to-configuration spread AND the
numerical error), and separately the numerical error alone (root mean jackknife variance / sqrt
C) and the configuration spread sqrt(max(0, var_between - mean jackknife variance)). Then
spvmpi.analysis.fss.onset on the four sizes (every pair's U crossing, J_c(oo) from the drift
x_x = J_c + a Nbar^(-1/2), err_stat from joint resampling, err_sys from theta doubled and the
smallest size left out), once with the total errors and once with the numerical errors alone;
the chi_phi peak per N (fss.susceptibility_peak) for the like-for-like comparison with the SPV's
chi_phi peaks at the same N.
Every result file is written atomically per task into `work`, so an interrupted study resumes;
the same task gives bit-identical numbers whatever the number of processes or the order.
Run (two processes at nice 10):
    python -m spvmpi.studies.network_onset --work /tmp/netonset --cache /tmp/hcache \
        --out docs/theory_data/network_onset.json --procs 2
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

#: the onsets the paper-scale runs measure: (p0, D_r)
POINTS = ((2.9, 0.5), (3.0, 0.5), (3.1, 0.5), (3.1, 0.25), (3.1, 1.0))
#: grid centre per point: near the U crossing and chi_phi peaks of the first network scans
#: (docs/theory_data/onset_study.json, N = 100 and 400)
CENTRE = {(2.9, 0.5): 0.45, (3.0, 0.5): 0.48, (3.1, 0.5): 0.50, (3.1, 0.25): 0.18,
          (3.1, 1.0): 1.6}
FACTORS = (0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.35)
SIZES = (100, 256, 400, 900)
#: relaxed configurations per N (three everywhere: what the CPU allowed at N = 900, and equal
#: dof at every size)
CONFIGS = {100: 3, 256: 3, 400: 3, 900: 3}
T_EQUIL, T_PROD, DT, SAMPLE_DT, JK_BLOCKS = 30.0, 150.0, 0.01, 0.5, 10
#: gradient-descent steps allowed per relaxation (converged ones take ~4e3); a configuration
#: that does not relax is replaced by the next candidate seed, seed + REPLACE, + 2 REPLACE, ...
RELAX_STEPS, REPLACE, CANDIDATES = 100_000, 1000, 4


def grid(p0: float, Dr: float) -> list[float]:
    """The J grid of a point (rounded to 4 decimals: stable identities)."""
    return [round(CENTRE[(p0, Dr)] * f, 4) for f in FACTORS]


def task_seed(p0: float, Dr: float, n_cells: int, seed: int) -> int:
    """Noise seed of one (point, N, configuration): a fixed function of the task alone."""
    k = POINTS.index((p0, Dr))
    return 10_000 * n_cells + 100 * k + seed


def tasks(sizes=SIZES, configs=CONFIGS) -> list[tuple[float, int, int]]:
    """(p0, N, configuration seed), round-robin over the seeds (every N and p0 gets its first
    configurations before any gets its last: an interrupted study is balanced)."""
    p0s = sorted({p for p, _ in POINTS})
    top = max(configs[n] for n in sizes)
    return [(p0, n, s) for s in range(1, top + 1) for n in sizes for p0 in p0s
            if s <= configs[n]]


def chain_stats(polar: np.ndarray, phi: np.ndarray, n_cells: int) -> dict:
    """Per chain: U of the polar order with its jackknife error over JK_BLOCKS blocks, <m>,
    chi_phi = N var(phi), <phi>."""
    from spvmpi.analysis import stats
    from spvmpi.theory import harmonic_network as hn
    U, U_err, _ = stats.block_jackknife(polar, hn.binder, n_blocks=JK_BLOCKS)
    return {"U": U, "U_err": U_err, "m": float(polar.mean()), "chi": float(n_cells * phi.var()),
            "phi": float(phi.mean())}


def _file(work: str, p0: float, n_cells: int, seed: int) -> str:
    return os.path.join(work, f"net_p{p0:g}_N{n_cells}_s{seed}.json")


def run_task(p0: float, n_cells: int, seed: int, work: str, cache: str | None,
             t_equil: float = T_EQUIL, t_prod: float = T_PROD) -> str:
    """One configuration: its Hessian and spectrum, then every D_r of the points at p0 (the whole
    J grid at once). Writes work/net_p{p0}_N{N}_s{seed}.json (and the spectrum .npy)."""
    from spvmpi.studies import onset as so
    from spvmpi.theory import harmonic_network as hn
    path = _file(work, p0, n_cells, seed)
    if os.path.exists(path):
        return path
    t0 = time.process_time()
    skipped = []
    for k in range(CANDIDATES):
        try:
            cfg = so.configuration(n_cells, p0, seed + k * REPLACE, cache, RELAX_STEPS)
            break
        except (RuntimeError, ValueError) as err:  # not relaxed, or not a rigid solid
            skipped.append({"seed": seed + k * REPLACE, "reason": str(err)})
    else:  # recorded, so that a rerun does not repeat it and the reduction names it
        write_document(path, {"p0": p0, "N": n_cells, "seed": seed, "failed": True,
                              "skipped_seeds": skipped, "runs": [],
                              "cpu_s": round(time.process_time() - t0, 1)})
        return path
    np.save(path[:-5] + "_eig.npy", cfg["eigenvalues"])
    out = {"p0": p0, "N": n_cells, "seed": seed, "config_seed": cfg["seed"],
           "skipped_seeds": skipped, "lambda_min": cfg["lambda_min"],
           "lambda_max": cfg["lambda_max"], "t_equil": t_equil, "t_prod": t_prod, "dt": DT,
           "runs": []}
    for q0, Dr in POINTS:
        if q0 != p0:
            continue
        Js = grid(p0, Dr)
        ts = task_seed(p0, Dr, n_cells, seed)
        r = hn.run_chains(cfg["csr"], n_cells, Js, ts, Dr=Dr, dt=DT, t_equil=t_equil,
                          t_prod=t_prod, sample_dt=SAMPLE_DT)
        out["runs"].append({"Dr": Dr, "seed": ts, "J": Js, "chains": [
            chain_stats(r["polar"][:, k], r["phi"][:, k], n_cells) for k in range(len(Js))]})
    out["cpu_s"] = round(time.process_time() - t0, 1)
    write_document(path, out)
    return path


def write_document(path: str, doc: dict) -> None:
    """`doc` as a committed JSON document (spvmpi._format.document_json), written atomically
    (spvmpi.io.atomic): an interrupted write leaves the previous file."""
    from spvmpi._format import document_json
    from spvmpi.io.atomic import atomic_write
    with atomic_write(path) as tmp:
        tmp.write_text(document_json(doc))


NICE = 10


def _worker(args) -> str:
    try:
        os.nice(max(0, NICE - os.nice(0)))
    except OSError:  # pragma: no cover
        pass
    return run_task(*args)


def load(work: str) -> list[dict]:
    out = []
    for name in sorted(os.listdir(work)):
        if name.startswith("net_") and name.endswith(".json"):
            with open(os.path.join(work, name)) as fh:
                out.append(json.load(fh))
    return out


def per_J(results: list[dict], p0: float, Dr: float, n_cells: int, key: str = "U") -> dict:
    """Mean over configurations per J of one (point, N), its standard error from their scatter
    (total), the numerical error alone and the configuration spread (module docstring)."""
    rows = [run for r in results if r["p0"] == p0 and r["N"] == n_cells for run in r["runs"]
            if run["Dr"] == Dr]
    if not rows:
        return {}
    v = np.array([[c[key] for c in run["chains"]] for run in rows])  # (C, nJ)
    C = v.shape[0]
    out = {"J": rows[0]["J"], "configs": C, "mean": v.mean(axis=0).tolist(),
           "se": (v.std(axis=0, ddof=1) / math.sqrt(C)).tolist() if C > 1 else [math.nan] * v.shape[1]}
    if key == "U":
        jk = np.array([[c["U_err"] for c in run["chains"]] for run in rows]) ** 2
        between = v.var(axis=0, ddof=1) if C > 1 else np.full(v.shape[1], np.nan)
        out["se_numerical"] = (np.sqrt(jk.mean(axis=0) / C)).tolist()
        out["config_spread"] = np.sqrt(np.maximum(0.0, between - jk.mean(axis=0))).tolist()
    return out


def point_fss(results: list[dict], p0: float, Dr: float, sizes=SIZES) -> dict:
    """J_c(oo) of one point from the U crossings of every pair of sizes (fss.onset), with the
    total and with the numerical errors alone, and the chi_phi peak per N."""
    from spvmpi.analysis import fss as F
    curves = {n: per_J(results, p0, Dr, n) for n in sizes}
    ns = [n for n in sizes if curves[n] and curves[n]["configs"] > 1]
    rec = {"p0": p0, "Dr": Dr, "sizes": ns, "U": {str(n): curves[n] for n in ns}, "chi": {},
           "chi_peak": {}}
    for n in ns:
        ch = per_J(results, p0, Dr, n, "chi")
        rec["chi"][str(n)] = ch
        pk = F.susceptibility_peak(ch["J"], ch["mean"], ch["se"], n_top=3)
        rec["chi_peak"][str(n)] = {"J": pk["x"], "error": pk["x_err"], "at_edge": pk["at_edge"],
                                   "height": pk["height"], "height_error": pk["height_err"]}
    if len(ns) >= 2:
        xs = [curves[n]["J"] for n in ns]
        us = [curves[n]["mean"] for n in ns]
        tot = F.onset(ns, xs, us, [curves[n]["se"] for n in ns])
        num = F.onset(ns, xs, us, [curves[n]["se_numerical"] for n in ns])
        rec["onset"] = {k: tot[k] for k in ("x_c", "err", "err_stat", "err_sys", "theta",
                                             "drift_a", "chi2_dof", "method")}
        rec["onset"]["pairs"] = [{k: p[k] for k in ("n1", "n2", "x", "err", "residual_z")}
                                 for p in tot["pairs"]]
        rec["onset_numerical_only"] = {k: num[k] for k in ("x_c", "err", "err_stat", "err_sys")}
    return rec


def reduce_results(work: str, sizes=SIZES) -> dict:
    results = load(work)
    cpu = sum(r.get("cpu_s", 0.0) for r in results)
    failed = [{"p0": r["p0"], "N": r["N"], "slot": r["seed"], "skipped_seeds": r["skipped_seeds"]}
              for r in results if r.get("failed")]
    replaced = [{"p0": r["p0"], "N": r["N"], "slot": r["seed"], "config_seed": r["config_seed"],
                 "skipped_seeds": r["skipped_seeds"]} for r in results if r.get("skipped_seeds")
                and not r.get("failed")]
    points = [point_fss(results, p0, Dr, sizes) for p0, Dr in POINTS]
    return {"provenance": {
        "command": "python -m spvmpi.studies.network_onset --work WORK --cache CACHE "
                   "--out docs/theory_data/network_onset.json --procs 2",
        "model": "theory.harmonic_network.run_chains (nonlinear alignment, Euler)",
        "sizes": list(sizes), "configs_planned": {str(k): v for k, v in CONFIGS.items()},
        "configs_used": {str(n): sorted({len([r for r in results if r["N"] == n and r["p0"] == p0
                                              and r["runs"]]) for p0, _ in POINTS})
                         for n in sizes},
        "t_equil": T_EQUIL, "t_prod": T_PROD, "dt": DT, "sample_dt": SAMPLE_DT,
        "jackknife_blocks": JK_BLOCKS, "grid_factors": list(FACTORS),
        "tasks": len(results), "cpu_s_tasks": round(cpu, 1),
        "slots_without_a_relaxed_configuration": failed, "replaced_configurations": replaced,
        "date": time.strftime("%Y-%m-%d", time.gmtime())}, "points": points}


#: the SPV runs at N = 400, p0 = 3.1 with a J = 0 point (docs/reproduction/paper/reduced)
SPV_ZERO = {0.25: "lines_N400_Dr0p25.json", 0.5: "lines_N400.json", 1.0: "lines_N400_Dr1p0.json"}


def zero_coupling(cache: str | None, reduced: str = "docs/reproduction/paper/reduced",
                  n_cells: int = 400, p0: float = 3.1, configs: int = 3, replicas: int = 4,
                  t_equil: float = 30.0, t_prod: float = 200.0) -> dict:
    """Like for like at J = 0 (no alignment: only the elasticity acts): the network's <phi> and
    chi_phi against the SPV's at the same N, p0, D_r and dt, for each D_r of SPV_ZERO. Network:
    `configs` relaxed configurations x `replicas` noise replicas (chains of run_chains at J = 0),
    mean and standard error over the configurations. A mismatch at J = 0 is a difference in the
    caged velocity statistics (the SPV's nonlinearity or T1 events), before any alignment."""
    from spvmpi.studies import onset as so
    from spvmpi.theory import harmonic_network as hn
    cfgs = [so.configuration(n_cells, p0, s, cache) for s in range(1, configs + 1)]
    rows = []
    for Dr, name in SPV_ZERO.items():
        with open(os.path.join(reduced, name)) as fh:
            d = json.load(fh)
        spv = [q for q in d["points"] if abs(q["p0"] - p0) < 1e-9 and q["J"] == 0.0]
        per = []
        for c in cfgs:
            r = hn.run_chains(c["csr"], n_cells, [0.0] * replicas, 7_000 + c["seed"], Dr=Dr,
                              dt=DT, t_equil=t_equil, t_prod=t_prod, sample_dt=SAMPLE_DT)
            per.append((float(r["phi"].mean()), float(n_cells * r["phi"].var(axis=0).mean())))
        phi, chi = np.array(per).T
        se = lambda x: float(x.std(ddof=1) / math.sqrt(x.size))  # noqa: E731
        row = {"Dr": Dr, "N": n_cells, "p0": p0, "network_phi": [float(phi.mean()), se(phi)],
               "network_chi": [float(chi.mean()), se(chi)], "configs": configs,
               "replicas": replicas, "spv_source": f"{reduced}/{name}"}
        if spv:
            row.update(spv_phi=[spv[0]["phi"], spv[0]["phi_err"]],
                       spv_chi=[spv[0]["chi"], spv[0]["chi_err"]], spv_q=[spv[0]["q"], spv[0]["q_err"]])
        rows.append(row)
        print(row, flush=True)
    return {"provenance": {"command": "python -m spvmpi.studies.network_onset --work WORK "
                           "--cache CACHE --zero docs/theory_data/network_zero.json",
                           "t_equil": t_equil, "t_prod": t_prod, "dt": DT,
                           "date": time.strftime("%Y-%m-%d", time.gmtime())}, "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.studies.network_onset")
    ap.add_argument("--work", required=True, help="folder of the per-task result files")
    ap.add_argument("--cache", help="folder keeping the Hessians between reruns")
    ap.add_argument("--out", help="write the reduced study here")
    ap.add_argument("--procs", type=int, default=2)
    ap.add_argument("--reduce-only", action="store_true")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--zero", metavar="PATH", help="write the J = 0 network-vs-SPV comparison")
    args = ap.parse_args(argv)
    if args.zero:
        write_document(args.zero, zero_coupling(args.cache))
        return 0
    if args.procs < 1 or args.procs > 2:
        ap.exit(2, f"error: --procs must be 1 or 2 (got {args.procs})\n")
    os.makedirs(args.work, exist_ok=True)
    if not args.reduce_only:
        todo = [(p0, n, s, args.work, args.cache) for p0, n, s in tasks(tuple(args.sizes))]
        if args.procs == 1:
            for t in todo:
                print(_worker(t), flush=True)
        else:
            import multiprocessing as mp
            with mp.get_context("spawn").Pool(args.procs) as pool:
                for path in pool.imap_unordered(_worker, todo):
                    print(path, flush=True)
    if args.out:
        write_document(args.out, reduce_results(args.work, tuple(args.sizes)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
