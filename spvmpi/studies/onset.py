"""The flocking onset predicted from the tissue's own elasticity, three ways, at the (p0, D_r) points
of the paper-scale runs; writes docs/theory_data/onset_study.json (theory.onset_report reduces it to
 onset_predictions.json).

For each p0 and N: `configs` Poisson configurations (seeds 1..configs) relaxed at p0
(spvmpi.studies.relaxed_tissue), their Hessians (local_hessian) and spectra. Then, per D_r:
1. first correction to the rigid limit (theory.onset): J_c = 4 D_r sigma_w/(sqrt(pi) v0) with
   sigma_w^2 the mode sum of the caged velocity (harmonic_network.caged_speed_sum, continuous
   time), and J_c = 4 D_r/(v0 <1/|w|>) with <1/|w|> measured in the harmonic network at J = 0
   (harmonic_network.caged_velocity; the Gaussian assumption tested by it);
2. mean field: the self-consistent Fokker-Planck onset of one caged cell
   (theory.selfconsistent.J_onset) at the cage rate whose caged velocity variance is the mode
   sum, mu k_v = D_r (v0^2/sigma_w^2 - 1), and at the rate with the same MSD plateau,
   mu k_eff (theory.normal_modes.mu_k_effective): one cage cannot match both the variance and
   the correlation time of the mode sums; their spread is the error of that reduction;
3. harmonic network (theory.harmonic_network, engine's Euler scheme, dt = 0.01): for each J of
   a grid, one trajectory per configuration (seed = configuration seed), phi(t) sampled every
   0.5; per trajectory <phi>, chi = N var(phi) (analysis.vicsek.chi_phi) and the Binder
   cumulant U = 2 - <m^4>/<m^2>^2 of the polar order m = |sum_i n_i|/N (Gaussian, U = 0, for
   independent polarities; phi is not: the cells share v_cm even at J = 0, so its Binder
   cumulant is recorded as U_phi but not used). J_c(oo) from the crossing of U between the two
   sizes and the chi peak per N, both by spvmpi.analysis.fss (binder_crossing,
   susceptibility_peak) from the mean and standard error over configurations at each J (the
   error carries the configuration-to-configuration spread and the statistical error); with two
   sizes there is no extrapolation in N: J_c(oo) is the one pair's crossing.
Checks: the linear-alignment network at 4x stiffness (Kuramoto limit, K_c = 2 D_r), the nonlinear
network at 4x stiffness against the first correction (its rigid limit). The SPV onsets measured
(chi_phi peaks per N, docs/reproduction/paper/reduced) are set beside the predictions at the
same N with z = (measured - predicted)/combined error (theory.onset_report, which also writes
docs/theory_data/onset_predictions.json).
Run:  python -m spvmpi.studies.onset --out docs/theory_data/onset_study.json [--cache DIR]
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

from spvmpi.engine.params import ModelParams
from spvmpi.studies import relaxed_tissue as rt
from spvmpi.theory import harmonic_network as hn
from spvmpi.theory import normal_modes as nm
from spvmpi.theory import onset
from spvmpi.theory import selfconsistent as sc

#: the onsets the paper-scale runs measure: (p0, D_r)
POINTS = ((2.9, 0.5), (3.0, 0.5), (3.1, 0.5), (3.1, 0.25), (3.1, 1.0))
#: harmonic-network J grid in units of D_r (one grid for every point)
J_OVER_DR = (0.4, 0.6, 0.8, 1.0, 1.25, 1.6, 2.0)
#: linear-alignment (Kuramoto-limit) check grid, units of D_r (K_c = 2 D_r)
J_OVER_DR_KURAMOTO = (1.4, 1.7, 2.0, 2.3, 2.6)
#: nonlinear network at 4x stiffness (first correction ~ half the 1x value), units of D_r
J_OVER_DR_RIGID = (0.1, 0.2, 0.3, 0.45, 0.6, 0.8)
SPV_REDUCED = "docs/reproduction/paper/reduced"
Z_AGREE = 3.0
FP_GRID = sc.Grid(16, 24)


def configuration(n_cells: int, p0: float, seed: int, cache: str | None = None,
                  max_steps: int = 2_000_000) -> dict:
    """Relaxed tissue, its sparse Hessian and spectrum (the dense Hessian is kept in `cache`, a
    folder, if given: a rerun reuses it)."""
    path = cache and os.path.join(cache, f"H_N{n_cells}_p{p0:g}_s{seed}.npz")
    if path and os.path.exists(path):
        z = np.load(path)
        H, acc = z["H"], {k: float(z[k]) for k in ("asymmetry", "force_evaluations", "reach", "h")}
    else:
        tissue = rt.relaxed(n_cells, p0, seed, max_steps)
        H, acc = rt.local_hessian(tissue, ModelParams(p0=p0))
        if path:
            os.makedirs(cache, exist_ok=True)
            np.savez(path, H=H, **acc)
    lam = np.linalg.eigvalsh(H)
    if lam[2] <= 1e-8 * lam[-1]:
        raise ValueError(f"N = {n_cells}, p0 = {p0}, seed {seed}: not a rigid solid "
                         f"(third eigenvalue {lam[2]:.3g})")
    return {"csr": hn.sparse_hessian(H), "eigenvalues": lam[2:], "accuracy": acc,
            "lambda_min": float(lam[2]), "lambda_max": float(lam[-1]), "seed": seed}


def mode_statistics(cfg: dict, n_cells: int, Dr: float, v0: float = 1.0, mu: float = 1.0) -> dict:
    lam = cfg["eigenvalues"]
    s2 = hn.caged_speed_sum(lam, n_cells, v0, Dr, mu)
    sums = nm.mode_sums(lam, n_cells, v0, Dr, mu)
    return {"sigma_w2": s2, "sigma_w2_euler": hn.caged_speed_sum(lam, n_cells, v0, Dr, mu, 0.01),
            "mu_k_v": Dr * (v0**2 / s2 - 1.0),
            "mu_k_eff": nm.mu_k_effective(sums["plateau"], v0, Dr, mu),
            "J_c_first_gaussian": onset.jc_first_correction(math.sqrt(s2), v0, Dr)}


def _trajectory_stats(series: dict, n_cells: int) -> dict:
    """<phi>, chi = N var(phi), the Binder cumulant of the polar order |sum n_i|/N (U_polar: 0 for
    independent polarities, the Gaussian limit, 1 when ordered) and of phi (U_phi)."""
    phi, polar = series["phi"], series["polar"]
    return {"phi": float(phi.mean()), "chi": float(n_cells * phi.var()),
            "polar": float(polar.mean()), "U": hn.binder(polar), "U_phi": hn.binder(phi)}


def scan(cfgs: list, n_cells: int, Dr: float, Js, t_equil: float, t_prod: float,
         alignment: str = "nonlinear", stiffness: float = 1.0, dt: float = 0.01) -> list:
    """Per J: per-configuration (phi, chi, U) lists."""
    rows = []
    for J in Js:
        per = [_trajectory_stats(hn.run(c["csr"], n_cells, J, c["seed"], Dr=Dr, dt=dt,
                                        t_equil=t_equil, t_prod=t_prod, alignment=alignment,
                                        stiffness=stiffness), n_cells) for c in cfgs]
        rows.append({"J": float(J), **{k: [p[k] for p in per] for k in per[0]}})
    return rows


def _mean_se_per_J(rows: list, key: str) -> tuple:
    """Mean over configurations and its standard error, per J of a scan."""
    a = np.array([r[key] for r in rows], dtype=float)
    return a.mean(axis=1), a.std(axis=1, ddof=1) / math.sqrt(a.shape[1])


def fss(rows_small: list, rows_large: list, n_small: int, n_large: int) -> dict:
    """Binder crossing of the two sizes and the chi_phi peak of each (spvmpi.analysis.fss:
    binder_crossing, susceptibility_peak through the 3 points around the largest chi), from the
    configuration means and standard errors per J."""
    from spvmpi.analysis import fss as F
    Js = np.array([r["J"] for r in rows_small])
    c = F.binder_crossing(Js, *_mean_se_per_J(rows_small, "U"), Js, *_mean_se_per_J(rows_large, "U"),
                          n1=n_small, n2=n_large)
    out = {"J_cross": None if not np.isfinite(c.x) else float(c.x),
           "J_cross_err": float(c.err), "J_cross_err_stat": float(c.err_stat),
           "J_cross_err_model": float(c.err_model), "crossing_failed_draws": int(c.n_failed)}
    for key, rows in (("small", rows_small), ("large", rows_large)):
        pk = F.susceptibility_peak(Js, *_mean_se_per_J(rows, "chi"), n_top=3)
        out.update({f"chi_peak_{key}": pk["x"], f"chi_peak_{key}_err": pk["x_err"],
                    f"chi_peak_{key}_at_edge": pk["at_edge"]})
    return out


def spv_onsets(reduced_dir: str = SPV_REDUCED) -> list:
    """The measured chi_phi-peak onsets J_flock(p0) of the paper-scale runs (per run: N, D_r)."""
    out = []
    if not os.path.isdir(reduced_dir):
        return out
    for name in sorted(os.listdir(reduced_dir)):
        with open(os.path.join(reduced_dir, name)) as fh:
            d = json.load(fh)
        s = d.get("settings", {})
        for line in d.get("refine", {}).get("lines", []):
            if line.get("kind") == "J_flock" and line.get("value") is not None:
                out.append({"N": s["N"], "Dr": s["Dr"], "dt": s["dt"], "p0": line["fixed"],
                            "J_c": line["value"], "error": line["err"],
                            "source": f"{reduced_dir}/{name}"})
    return out


def _fp_onset(mu_k: float, Dr: float) -> float | None:
    try:
        return sc.J_onset(1.0, Dr, mu_k, grid=FP_GRID)
    except sc.NoFlockingSolution:
        return None


def _mean_se(x) -> tuple:
    x = np.asarray(x, dtype=float)
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan


def study(points=POINTS, sizes=(100, 400), configs: int = 3, t_equil: float = 30.0,
          t_prod: float = 150.0, checks: bool = True, check_sizes=(64, 144),
          progress: str | None = None, cache: str | None = None,
          check_configs: int | None = None) -> dict:
    t0 = time.time()
    p0s = sorted({p for p, _ in points})
    tissues = {(n, p0): [configuration(n, p0, s, cache) for s in range(1, configs + 1)]
               for n in sizes for p0 in p0s}
    records = []
    for p0, Dr in points:
        rec = {"p0": p0, "Dr": Dr, "sizes": {}}
        rows = {}
        for n in sizes:
            cfgs = tissues[(n, p0)]
            ms = [mode_statistics(c, n, Dr) for c in cfgs]
            cv = [hn.caged_velocity(c["csr"], n, c["seed"], Dr=Dr, t_equil=20.0, t_prod=100.0)
                  for c in cfgs]
            stats = {k: _mean_se([m[k] for m in ms]) for k in ms[0]}
            stats.update({f"hn_{k}": _mean_se([c[k] for c in cv]) for k in ("w2", "inv_w", "alpha2")})
            stats["J_c_first_measured"] = _mean_se(
                [onset.jc_from_inverse_speed(c["inv_w"], 1.0, Dr) for c in cv])
            stats["fp_onset_mu_k_v"] = _fp_onset(stats["mu_k_v"][0], Dr)
            stats["fp_onset_mu_k_eff"] = _fp_onset(stats["mu_k_eff"][0], Dr)
            stats["lambda_min"] = _mean_se([c["lambda_min"] for c in cfgs])
            stats["hessian_asymmetry_max"] = max(c["accuracy"]["asymmetry"] for c in cfgs)
            rows[n] = scan(cfgs, n, Dr, [j * Dr for j in J_OVER_DR], t_equil, t_prod)
            rec["sizes"][str(n)] = {"modes": stats, "scan": rows[n]}
        rec["fss"] = fss(rows[sizes[0]], rows[sizes[-1]], sizes[0], sizes[-1])
        records.append(rec)
        print(f"p0 = {p0}, Dr = {Dr}: {rec['fss']}", flush=True)
        _dump(progress, {"points": records})
    check = {}
    if checks:
        p0, Dr = 3.1, 0.5
        ctis = {n: [configuration(n, p0, s, cache) for s in range(1, (check_configs or configs) + 1)]
                for n in check_sizes}
        for name, alignment, grid in (("kuramoto", "linear", J_OVER_DR_KURAMOTO),
                                      ("rigid", "nonlinear", J_OVER_DR_RIGID)):
            rows = {n: scan(ctis[n], n, Dr, [j * Dr for j in grid], t_equil, t_prod,
                            alignment=alignment, stiffness=4.0, dt=0.005) for n in check_sizes}
            stiff = [mode_statistics({"eigenvalues": 4.0 * c["eigenvalues"]}, n, Dr)
                     for n in check_sizes[-1:] for c in ctis[n]]
            check[name] = {"p0": p0, "Dr": Dr, "stiffness": 4.0, "dt": 0.005,
                           "configs": check_configs or configs,
                           "sizes": list(check_sizes), "alignment": alignment,
                           "fss": fss(rows[check_sizes[0]], rows[check_sizes[-1]],
                                      check_sizes[0], check_sizes[-1]),
                           "J_c_first_gaussian": _mean_se([s["J_c_first_gaussian"] for s in stiff]),
                           "scan": {str(n): rows[n] for n in check_sizes}}
            print(name, check[name]["fss"], flush=True)
            _dump(progress, {"points": records, "checks": check})
    prov = {"command": "python -m spvmpi.studies.onset --out docs/theory_data/onset_study.json",
            "sizes": list(sizes), "configs": configs, "t_equil": t_equil, "t_prod": t_prod,
            "dt": 0.01, "sample_dt": 0.5, "J_over_Dr": list(J_OVER_DR), "v0": 1.0, "mu": 1.0,
            "wall_s": round(time.time() - t0, 1), "date": time.strftime("%Y-%m-%d", time.gmtime())}
    return {"provenance": prov, "points": records, "checks": check, "spv": spv_onsets()}


def pc_form_stiffness(lines_file: str = f"{SPV_REDUCED}/lines_N400.json", Js=(2.0, 4.0),
                      sizes=(100, 400), configs: int = 3) -> dict:
    """mu k_eff (MSD-plateau match, theory.normal_modes) and sigma_w of tissues relaxed at the
    measured p_c(J) of `lines_file` (the p0 at which the paper's form p_c(J) = p0* - T_eff^f
    must hold), per N: the input of the controlled test of that form (theory.onset_report)."""
    with open(lines_file) as fh:
        d = json.load(fh)
    Dr = d["settings"]["Dr"]
    lines = {ln["fixed"]: ln for ln in d["refine"]["lines"] if ln["kind"] == "p_c"}
    rows = []
    for J in Js:
        ln = lines[J]
        p0 = round(ln["value"], 3)
        for n in sizes:
            cfgs = [configuration(n, p0, s) for s in range(1, configs + 1)]
            ms = [mode_statistics(c, n, Dr) for c in cfgs]
            rows.append({"J": J, "p_c_measured": ln["value"], "p_c_err": ln["err"], "p0": p0,
                         "N": n, "Dr": Dr, "mu_k_eff": _mean_se([m["mu_k_eff"] for m in ms]),
                         "mu_k_v": _mean_se([m["mu_k_v"] for m in ms])})
            print(rows[-1], flush=True)
    return {"provenance": {"command": "python -m spvmpi.studies.onset --pc-form "
                           "docs/theory_data/pc_form.json", "lines": lines_file,
                           "configs": configs, "date": time.strftime("%Y-%m-%d", time.gmtime())},
            "rows": rows}


def network_alpha2(points=((100, 3.0), (100, 3.1), (100, 3.2)), seeds: int = 8,
                   lags=(10.0, 50.0), cache: str | None = None) -> dict:
    """The harmonic network at J = 0 on the relaxed configurations of
    spvmpi.studies.normal_modes_study (Poisson seed 1, Dr = 0.5, dt = 0.01, t_equil = 20, t_prod = 400,
    frames every 0.5): centre-of-mass-frame MSD and alpha2 at `lags`, mean and standard error
    over `seeds` noise seeds. alpha2 is independent of v0 in the linear model (every
    displacement scales with v0); v0 = 1."""
    rows = []
    for n, p0 in points:
        c = configuration(n, p0, 1, cache)
        runs = [hn.caged_velocity(c["csr"], n, s, Dr=0.5, t_equil=20.0, t_prod=400.0, lags=lags)
                for s in range(1, seeds + 1)]
        a2 = np.array([r["alpha2_lag"] for r in runs])
        msd = np.array([r["msd"] for r in runs])
        rows.append({"N": n, "p0": p0, "lags": list(lags), "seeds": seeds,
                     "alpha2": a2.mean(axis=0).tolist(),
                     "alpha2_err": (a2.std(axis=0, ddof=1) / math.sqrt(seeds)).tolist(),
                     "msd": msd.mean(axis=0).tolist(),
                     "msd_err": (msd.std(axis=0, ddof=1) / math.sqrt(seeds)).tolist()})
        print(rows[-1], flush=True)
    return {"provenance": {"command": "python -m spvmpi.studies.onset --alpha2 "
                           "docs/theory_data/network_alpha2.json",
                           "date": time.strftime("%Y-%m-%d", time.gmtime())}, "rows": rows}


def refit(data: dict) -> dict:
    """Recompute every "fss" block of a study file from its stored scans (the estimators above;
    no simulation)."""
    for rec in data["points"]:
        ns = sorted(rec["sizes"], key=int)
        rec["fss"] = fss(rec["sizes"][ns[0]]["scan"], rec["sizes"][ns[-1]]["scan"], int(ns[0]),
                         int(ns[-1]))
    for c in data.get("checks", {}).values():
        ns = sorted(c["scan"], key=int)
        c["fss"] = fss(c["scan"][ns[0]], c["scan"][ns[-1]], int(ns[0]), int(ns[-1]))
    data["provenance"]["fss_refit"] = {
        "command": "python -m spvmpi.studies.onset --refit docs/theory_data/onset_study.json",
        "date": time.strftime("%Y-%m-%d", time.gmtime())}
    return data


def _dump(path, data) -> None:
    if path:
        with open(path, "w") as fh:
            json.dump(data, fh, indent=1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.studies.onset")
    ap.add_argument("--out")
    ap.add_argument("--pc-form", metavar="PATH", help="write the p_c(J) form's stiffness data")
    ap.add_argument("--alpha2", metavar="PATH", help="write the network's J = 0 alpha2 data")
    ap.add_argument("--refit", metavar="PATH", help="recompute the FSS of a study file in place")
    ap.add_argument("--configs", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs=2, default=[100, 400])
    ap.add_argument("--no-checks", action="store_true")
    ap.add_argument("--cache", help="folder keeping the Hessians between reruns")
    ap.add_argument("--checks-only", type=int, metavar="CONFIGS",
                    help="rerun only the two limit checks with CONFIGS configurations and "
                         "replace the checks of the --out file")
    args = ap.parse_args(argv)
    if args.refit:
        with open(args.refit) as fh:
            _dump(args.refit, refit(json.load(fh)))
        return 0
    if args.alpha2:
        _dump(args.alpha2, network_alpha2(cache=args.cache))
        return 0
    if args.pc_form:
        _dump(args.pc_form, pc_form_stiffness(configs=args.configs))
        return 0
    if not args.out:
        ap.error("--out is required (or --pc-form)")
    if args.checks_only:
        with open(args.out) as fh:
            data = json.load(fh)
        part = study(points=(), checks=True, cache=args.cache, check_configs=args.checks_only)
        data["checks"] = part["checks"]
        data["provenance"]["checks_rerun"] = {
            "command": f"python -m spvmpi.studies.onset --out {args.out} --checks-only "
                       f"{args.checks_only}", "date": part["provenance"]["date"]}
        _dump(args.out, data)
        return 0
    data = study(sizes=tuple(args.sizes), configs=args.configs, checks=not args.no_checks,
                 progress=args.out + ".partial", cache=args.cache)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, args.out)  # a failed study leaves the previous file untouched
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

