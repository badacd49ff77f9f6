"""The predictions table of docs/THEORY.md: each parameter-free prediction, the simulation it is
compared with (N, p0, J, v0, replicas), measured against predicted with uncertainties, verdict.

Generated from committed data only (docs/theory_data/*.json, each with its provenance, and the
fitted k of docs/reproduction/claims.json); `collect_reduced` writes the reduced-model data.
    python -m spvmpi.theory.predictions --data docs/theory_data [--collect]
prints the table (Markdown). Verdict: "agrees" if |z| < 3 with z = (measured - predicted) /
combined standard error, else "disagrees"; "no prediction" where the theory has no state.
"""
from __future__ import annotations

import argparse
import json
import math
import os

from spvmpi.theory import results

Z_AGREE = 3.0


def _verdict(meas, err, pred, perr=0.0):
    if pred is None:
        return "—", "no prediction"
    se = math.hypot(err, perr)
    z = (meas - pred) / se if se > 0 else math.inf
    return f"{z:+.1f}", "agrees" if abs(z) < Z_AGREE else "disagrees"


def _row(pred_name, sim, meas, err, pred, perr=0.0, fmt=".4g"):
    z, verdict = _verdict(meas, err, pred, perr)
    p = "none" if pred is None else (f"{pred:{fmt}}" + (f" ± {perr:.2g}" if perr else ""))
    return f"| {pred_name} | {sim} | {meas:{fmt}} ± {err:.2g} | {p} | {z} | {verdict} |"


def collect_reduced(seed: int = 11) -> dict:
    """Reduced-model checks for the table: theory.cage vs the tethered SDE (two dt), the FP
    flock vs sde.aligning_nonlinear (two points)."""
    import numpy as np

    from spvmpi.theory import cage, sde
    from spvmpi.theory import selfconsistent as sc
    out = {"provenance": {"command": "python -m spvmpi.theory.predictions --collect",
                          "seed": seed}, "cage": [], "flock_fp": []}
    for dt in (0.01, 0.05):
        out["cage"].append(cage.simulate(mu_k=1.0, dt=dt, n=20000, seed=seed))
    for mk, J, vb in ((2.0, 2.0, 0.6), (1.0, 8.0, 0.6)):
        r = sde.aligning_nonlinear(4000, 1.0, 0.5, mk, J, vb, 0.005, 2000, 20000, seed)
        a = sc.averages(1.0, 0.5, mk, J, vb, sc.Grid(32, 48))
        out["flock_fp"].append({"mu_k": mk, "J": J, "vbar": vb, "n": 4000, "dt": 0.005,
                                "cos_sim": float(r["cos"].mean()),
                                "cos_se": float(r["cos"].std(ddof=1) / np.sqrt(4000)),
                                "cos_fp": a["cos_theta"], "cos_fp_err": a["cos_theta_grid_error"]})
    return out


def _num(name, **kw):
    r = results.get(name)
    return float(r.numeric(**{k: v for k, v in kw.items() if k in r.argument_names}))


def _reduced_rows(d) -> list[str]:
    rows = []
    for c in d["cage"]:
        sim = f"tethered SDE, {c['n']} particles, mu k = {c['mu_k']:g}, dt = {c['dt']:g}"
        rows.append(_row("cage.alpha2", sim, *c["alpha2"],
                         _num("cage.alpha2", k=c["mu_k"], Dr=c["Dr"])))
        rows.append(_row("cage.displacement_alpha2_plateau", sim, *c["disp_alpha2"],
                         _num("cage.displacement_alpha2_plateau", k=c["mu_k"], Dr=c["Dr"])))
    for f in d["flock_fp"]:
        sim = (f"sde.aligning_nonlinear, {f['n']} particles, mu k = {f['mu_k']:g}, J = {f['J']:g}, "
               f"vbar = {f['vbar']:g}, dt = {f['dt']:g}")
        rows.append(_row("selfconsistent FP <cos theta>", sim, f["cos_sim"], f["cos_se"],
                         f["cos_fp"], f["cos_fp_err"]))
    return rows


def _network_alpha2(data_dir) -> dict:
    """{(N, p0): (alpha2 at lag 50, error)} of the harmonic network at J = 0 (network_alpha2.json,
    spvmpi.studies.onset --alpha2), or {} if absent."""
    path = os.path.join(data_dir, "network_alpha2.json")
    if not os.path.exists(path):
        return {}
    with open(path) as fh:
        rows = json.load(fh)["rows"]
    return {(r["N"], float(r["p0"])): (r["alpha2"][r["lags"].index(50.0)],
                                       r["alpha2_err"][r["lags"].index(50.0)]) for r in rows}


def _normal_mode_rows(d, network_a2=None) -> list[str]:
    network_a2 = network_a2 or {}
    rows = []
    for c in d["configurations"]:
        for r in c["runs"]:
            sim = (f"SPV N = {c['N']}, p0 = {c['p0']:g}, J = 0, v0 = {r['v0']:g}, "
                   f"{c['replicas']} replicas ({r['flips_per_replica']:g} flips/replica)")
            i = r["lags"].index(50.0)
            rows.append(_row("MSD_cm plateau (lag 50), mode sum (Euler-exact)", sim,
                             r["msd_measured"][i], r["msd_err"][i], r["plateau_euler"]))
            rows.append(_row("variance about R*, mode sum (Euler-exact)", sim, r["variance_measured"],
                             r["variance_err"], r["variance_euler"]))
            a2 = _num("cage.displacement_alpha2_plateau", k=c["mu_k_eff"], Dr=c["Dr"])
            rows.append(_row("alpha2 (lag 50), single cell at mu k_eff", sim, r["alpha2_measured"][i],
                             r["alpha2_err"][i], a2, fmt=".3f"))
            net = network_a2.get((c["N"], float(c["p0"])))
            if net is not None:
                rows.append(_row("alpha2 (lag 50), harmonic network (all modes, same configuration)",
                                 sim, r["alpha2_measured"][i], r["alpha2_err"][i], *net, fmt=".3f"))
    return rows


def k_comparison(nm_data, claims_path) -> list[str]:
    """k_eff of the spectra against the k fitted to p_c(J) (both T_eff readings)."""
    lines = []
    if os.path.exists(claims_path):
        with open(claims_path) as fh:
            fit = json.load(fh).get("k_fit")
    else:
        fit = None
    for c in nm_data["configurations"]:
        lines.append(f"- N = {c['N']}, p0 = {c['p0']:g}: mu k_eff = {c['mu_k_eff']:.3f} "
                     f"(lambda_min = {c['lambda_min']:.3f}, lambda_max = {c['lambda_max']:.3g}; "
                     f"Hessian asymmetry {c['hessian_accuracy']['asymmetry']:.1g}, "
                     f"h vs 2h change {c['hessian_accuracy']['step_change']:.1g})")
    if fit:
        chi = "; ".join(f"{n.replace('k_from_', 'from ')}: chi2/dof = {f['chi2_dof']:.3g}"
                        for n, f in fit["fits"].items())
        lines.append(f"- k fitted to the melting lines (the one k of {claims_path}, p0* = "
                     f"{fit['p0_star']} fixed): k = {fit['k']:.3f} ± {fit['k_err']:.2g} in the paper's "
                     f"total-variance reading (d = 1); {fit['k'] / 2:.3f} ± {fit['k_err'] / 2:.2g} in "
                     f"the per-component reading (d = 2) ({chi}; errors scaled by sqrt(chi2/dof) "
                     "where it exceeds 1).")
    return lines


def table(data_dir: str, claims_path: str = "docs/reproduction/claims.json") -> str:
    head = ["## Predictions against simulations (no fitted parameter)", "",
            f"Generated by `python -m spvmpi.theory.predictions --data {data_dir}` from the "
            "committed data files (provenance inside each). z = (measured - predicted)/combined "
            f"standard error; agrees if |z| < {Z_AGREE:g}.", "",
            "| prediction | simulation | measured | predicted | z | verdict |",
            "| --- | --- | --- | --- | --- | --- |"]
    rows = []
    load = lambda name: json.load(open(os.path.join(data_dir, name)))  # noqa: E731
    net_a2 = _network_alpha2(data_dir)
    files = {"reduced.json": _reduced_rows,
             "normal_modes.json": lambda d: _normal_mode_rows(d, net_a2)}
    for name, fn in files.items():
        if os.path.exists(os.path.join(data_dir, name)):
            rows += fn(load(name))
    tail = []
    if os.path.exists(os.path.join(data_dir, "normal_modes.json")):
        tail = ["", "### Cage stiffness from the spectrum vs the fitted k", ""] + \
            k_comparison(load("normal_modes.json"), claims_path)
    tail += ["", "The N = oo mean-field phi(J) and onset of flock.json are not set against finite-N "
             "SPV phi or onsets here (not like for like); the mean-field onsets are compared with "
             "the harmonic network's own J_c(oo) in the section \"Flocking onset from the tissue's "
             "elasticity\"."]
    return "\n".join(head + rows + tail) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.theory.predictions")
    ap.add_argument("--data", default="docs/theory_data")
    ap.add_argument("--claims", default="docs/reproduction/claims.json")
    ap.add_argument("--collect", action="store_true", help="rerun the reduced-model checks")
    args = ap.parse_args(argv)
    if args.collect:
        with open(os.path.join(args.data, "reduced.json"), "w") as fh:
            json.dump(collect_reduced(), fh, indent=1)
    print(table(args.data, args.claims), end="")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
