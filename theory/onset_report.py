"""The onset predictions table: docs/theory_data/onset_predictions.json and the docs/THEORY.md
section "Flocking onset from the tissue's elasticity", both made from committed data only:
docs/theory_data/onset_study.json (spvmpi.studies.onset: mode sums, Fokker-Planck onsets and the
harmonic-network scans of relaxed tissues), docs/theory_data/pc_form.json (the stiffness at the
measured p_c(J)) and the SPV chi_phi-peak onsets of docs/reproduction/paper/reduced (copied into
the study file under "spv").

Entries: one per (p0, D_r, N, method) with J_c and its error (standard error over relaxed
configurations, or bootstrap over them for the harmonic network; for the Fokker-Planck mean field
the half-difference of the two cage reductions), and, where a like-for-like reference exists,
`measured` (with its source), z = (measured - J_c)/combined error and a verdict (|z| < 3 agrees).
Like for like: a harmonic-network chi_phi peak at N against the SPV chi_phi peak at the same N,
p0, D_r and dt; the N -> oo approximations (first correction, mean field) against the
harmonic network's own J_c(oo) (the exact answer of the model they approximate). No SPV J_c(oo)
exists yet (docs/reproduction/paper/onsets.json), so none is compared with one.
    python -m spvmpi.theory.onset_report [--data docs/theory_data] [--write]
prints the section (and with --write rewrites onset_predictions.json).
"""
from __future__ import annotations

import argparse
import json
import math
import os

Z_AGREE = 3.0
P0_STAR = 3.81  # paper: p0* = 3.81 (rigidity transition at v0 = 0)


def _z(meas, merr, pred, perr):
    se = math.hypot(merr or 0.0, perr or 0.0)
    if meas is None or pred is None or not se > 0:
        return None, "no comparison"
    z = (meas - pred) / se
    return z, "agrees" if abs(z) < Z_AGREE else "disagrees"


def _spv(study: dict, N: int, p0: float, Dr: float, dt: float = 0.01):
    """Inverse-variance mean of the SPV chi_phi-peak onsets at (N, p0, Dr, dt), or None."""
    rows = [s for s in study.get("spv", []) if s["N"] == N and abs(s["p0"] - p0) < 1e-9
            and abs(s["Dr"] - Dr) < 1e-9 and abs(s["dt"] - dt) < 1e-12]
    if not rows:
        return None
    w = [1 / r["error"] ** 2 for r in rows]
    m = sum(wi * r["J_c"] for wi, r in zip(w, rows)) / sum(w)
    return m, 1 / math.sqrt(sum(w)), ", ".join(os.path.basename(r["source"]) for r in rows)


def _entry(p0, Dr, N, method, J_c, error, ref=None):
    e = {"p0": p0, "Dr": Dr, "N": N, "method": method, "J_c": J_c, "error": error}
    if ref is not None:
        meas, merr, what = ref
        z, verdict = _z(meas, merr, J_c, error)
        e.update(measured=meas, measured_error=merr, measured_what=what,
                 z=None if z is None else round(z, 2), verdict=verdict)
    return e


def entries(study: dict) -> list[dict]:
    out = []
    for rec in study["points"]:
        p0, Dr = rec["p0"], rec["Dr"]
        sizes = sorted(int(n) for n in rec["sizes"])
        f = rec["fss"]
        inf_ref = None
        if f["J_cross"] is not None:
            inf_ref = (f["J_cross"], f["J_cross_err"],
                       f"harmonic network J_c(oo), U crossing N = {sizes[0]}, {sizes[-1]}")
        for n in sizes:
            m = rec["sizes"][str(n)]["modes"]
            out.append(_entry(p0, Dr, n, "first correction, Gaussian w (mode-sum sigma_w)",
                              *m["J_c_first_gaussian"], inf_ref))
            out.append(_entry(p0, Dr, n, "first correction, measured <1/|w|> (harmonic network, J = 0)",
                              *m["J_c_first_measured"], inf_ref))
            fv, fe = m["fp_onset_mu_k_v"], m["fp_onset_mu_k_eff"]
            if fv is not None and fe is not None:
                out.append(_entry(p0, Dr, n, "mean field (Fokker-Planck cage at mu k_v .. mu k_eff)",
                                  (fv + fe) / 2, abs(fv - fe) / 2, inf_ref))
        for n, key in ((sizes[0], "small"), (sizes[-1], "large")):
            ref = _spv(study, n, p0, Dr)
            out.append(_entry(p0, Dr, n, "harmonic network chi_phi peak", f[f"chi_peak_{key}"],
                              f[f"chi_peak_{key}_err"],
                              None if ref is None else (ref[0], ref[1], f"SPV chi_phi peak ({ref[2]})")))
        e = _entry(p0, Dr, "inf", f"harmonic network J_c(oo), U crossing N = {sizes[0]}, "
                   f"{sizes[-1]}", f["J_cross"], f["J_cross_err"] if f["J_cross"] is not None else None)
        if f["J_cross"] is None:
            e["verdict"] = ("no significant Binder crossing (spvmpi.analysis.fss.binder_crossing; "
                            f"{f['crossing_failed_draws']} of its 400 draws without one)")
        out.append(e)
    return out


def checks(study: dict) -> list[dict]:
    """Kuramoto and rigid-limit checks (harmonic network at 4x stiffness) against theory.onset."""
    from spvmpi.theory import onset
    from spvmpi.theory import symbols as S
    rows = []
    for name, c in study.get("checks", {}).items():
        f = c["fss"]
        if name == "kuramoto":
            pred = float(onset.kuramoto_threshold().subs(S.Dr, c["Dr"]))
            perr, what = 0.0, "Kuramoto K_c = 2 D_r"
        else:
            pred, perr = c["J_c_first_gaussian"]
            what = "first correction at 4x stiffness (mode-sum sigma_w)"
        z, verdict = _z(f["J_cross"], f["J_cross_err"], pred, perr)
        if f["J_cross"] is None:
            verdict = "no significant Binder crossing"
        rows.append({"check": name, "alignment": c["alignment"], "stiffness": c["stiffness"],
                     "sizes": c["sizes"], "J_c_network": f["J_cross"], "error": f["J_cross_err"],
                     "predicted": pred, "predicted_error": perr, "predicted_what": what,
                     "z": None if z is None else round(z, 2), "verdict": verdict})
    return rows


def pc_form_rows(pc: dict) -> list[dict]:
    """The paper's p_c(J) = p0* - D_r v0^2/(d mu^2 k J) (transitions.pc_flocking, kappa = 1) at
    the mu k_eff of tissues relaxed at the measured p_c(J), both readings d = 1, 2, and the
    linearisation's <theta^2> = D_r/(mu k) + D_r/J (flocking.theta2_deep)."""
    from spvmpi.theory import results
    pcf, th2 = results.get("transitions.pc_flocking"), results.get("flocking.theta2_deep")
    out = []
    for r in pc["rows"]:
        mk, mk_err = r["mu_k_eff"]
        for d in (1, 2):
            pred = float(pcf.numeric(k=mk, J=r["J"], Dr=r["Dr"], v0=1.0, mu=1.0, d=d, kappa=1.0,
                                     p0_star=P0_STAR))
            perr = abs(pred - P0_STAR) * mk_err / mk
            z, verdict = _z(r["p_c_measured"], r["p_c_err"], pred, perr)
            out.append({"J": r["J"], "N": r["N"], "p0_relaxed": r["p0"], "mu_k_eff": mk,
                        "mu_k_eff_err": mk_err, "d": d, "p_c_predicted": pred,
                        "p_c_predicted_err": perr, "p_c_measured": r["p_c_measured"],
                        "p_c_err": r["p_c_err"], "theta2": float(th2.numeric(k=mk, J=r["J"],
                                                                              Dr=r["Dr"], mu=1.0)),
                        "z": round(z, 2), "verdict": verdict})
    return out


def dependence(study: dict, ents: list[dict]) -> list[str]:
    """Which approximation follows the D_r dependence at p0 = 3.1: the log-slope
    d ln J_c/d ln D_r between D_r = 0.25 and 1.0 of each method at the largest N, and the SPV's."""
    big = max(int(n) for n in study["points"][0]["sizes"])
    lines = []
    methods = sorted({e["method"] for e in ents if e["N"] == big})
    for m in methods:
        v = {e["Dr"]: e for e in ents if e["method"] == m and e["N"] == big and e["p0"] == 3.1}
        if 0.25 in v and 1.0 in v and v[0.25]["J_c"] > 0:
            a, b = v[0.25], v[1.0]
            slope = math.log(b["J_c"] / a["J_c"]) / math.log(4.0)
            err = math.hypot(a["error"] / a["J_c"], b["error"] / b["J_c"]) / math.log(4.0)
            lines.append(f"{m} (N = {big}): J_c/D_r = " + ", ".join(
                f"{v[D]['J_c'] / D:.2f}" for D in sorted(v)) + " at D_r = "
                + ", ".join(f"{D:g}" for D in sorted(v)) + f"; d ln J_c/d ln D_r = {slope:.2f} ± {err:.2f}")
    spv = {D: _spv(study, big, 3.1, D) for D in (0.25, 0.5, 1.0)}
    if all(spv.values()):
        slope = math.log(spv[1.0][0] / spv[0.25][0]) / math.log(4.0)
        err = math.hypot(spv[1.0][1] / spv[1.0][0], spv[0.25][1] / spv[0.25][0]) / math.log(4.0)
        lines.append(f"SPV chi_phi peak (N = {big}): J_c/D_r = " + ", ".join(
            f"{spv[D][0] / D:.2f}" for D in (0.25, 0.5, 1.0)) + " at D_r = 0.25, 0.5, 1; "
            f"d ln J_c/d ln D_r = {slope:.2f} ± {err:.2f}")
    return lines


def summary(ents: list[dict]) -> list[str]:
    """Per method: at which (p0, D_r, N) it agrees with its like-for-like reference, and how its
    J_c moves between the smallest and largest N (all computed from the entries)."""
    out = []
    for m in dict.fromkeys(e["method"] for e in ents):
        rows = [e for e in ents if e["method"] == m]
        judged = [e for e in rows if e.get("verdict") in ("agrees", "disagrees")]
        if judged:
            ok = [e for e in judged if e["verdict"] == "agrees"]
            what = judged[0]["measured_what"].split(" (")[0]
            mean_z = sum(e["z"] for e in judged) / len(judged)
            out.append(f"{m}: agrees with {what} at {len(ok)} of {len(judged)} points, mean z = "
                       f"{mean_z:+.1f} (a mean z far from 0 is a bias of the method)"
                       + (" (" + "; ".join(f"p0 = {e['p0']:g}, D_r = {e['Dr']:g}, N = {e['N']}: "
                                            f"z = {e['z']:+.1f}" for e in judged) + ")"))
        ns = sorted({e["N"] for e in rows if e["N"] != "inf"})
        if len(ns) > 1:
            parts = []
            for p0, Dr in dict.fromkeys((e["p0"], e["Dr"]) for e in rows):
                a = [e for e in rows if (e["p0"], e["Dr"], e["N"]) == (p0, Dr, ns[0])]
                b = [e for e in rows if (e["p0"], e["Dr"], e["N"]) == (p0, Dr, ns[-1])]
                if a and b:
                    parts.append(f"{a[0]['J_c']:.3f} -> {b[0]['J_c']:.3f} (p0 = {p0:g}, D_r = {Dr:g})")
            out.append(f"{m}, N = {ns[0]} -> {ns[-1]}: " + "; ".join(parts))
    return out


def build(data_dir: str = "docs/theory_data") -> dict:
    with open(os.path.join(data_dir, "onset_study.json")) as fh:
        study = json.load(fh)
    ents = entries(study)
    out = {"provenance": {"command": "python -m spvmpi.theory.onset_report --write",
                          "from": ["docs/theory_data/onset_study.json",
                                   "docs/theory_data/pc_form.json"],
                          "study": study["provenance"], "z_agree": Z_AGREE},
           "entries": ents, "checks": checks(study), "dependence": dependence(study, ents),
           "summary": summary(ents)}
    pc_path = os.path.join(data_dir, "pc_form.json")
    if os.path.exists(pc_path):
        with open(pc_path) as fh:
            out["pc_form"] = pc_form_rows(json.load(fh))
    return out


def _fmt(x, e=None, nd=3):
    if x is None:
        return "—"
    s = f"{x:.{nd}f}"
    return s + (f" ± {e:.2g}" if e is not None and e == e else "")


def markdown(pred: dict) -> str:
    L = ["## Flocking onset from the tissue's elasticity (no fitted parameter)", "",
         "Generated by `python -m spvmpi.theory.onset_report` from docs/theory_data/"
         "onset_predictions.json (made by `python -m spvmpi.theory.onset_report --write` from "
         "onset_study.json and pc_form.json, themselves made by `python -m spvmpi.studies.onset`). "
         "Methods: first correction to the rigid limit J_c = 4 D_r sigma_w/(sqrt(pi) v0) "
         "(theory.onset; sigma_w from the mode sums, or 4 D_r/(v0 <1/|w|>) with <1/|w|> measured); "
         "the Fokker-Planck caged cell (theory.selfconsistent) between the cage rate with the "
         "mode-sum velocity variance (mu k_v) and the one with the mode-sum MSD plateau (mu k_eff); "
         "the harmonic network (theory.harmonic_network: du/dt = v0 n - mu H u with the nonlinear "
         "alignment, Euler dt = 0.01 as the SPV runs) with its chi_phi peak per N and J_c(oo) from "
         "the crossing of the polar-order Binder cumulant (spvmpi.analysis.fss.binder_crossing and "
         "susceptibility_peak on the mean and standard error over relaxed configurations per J; "
         "with two sizes J_c(oo) is the one pair's crossing, not an extrapolation). "
         f"z = (measured - J_c)/combined error; agrees if |z| < {Z_AGREE:g}.",
         "", "The error of the first correction and of the mean field is that of their inputs (the "
         "spread over configurations; for the mean field also the two cage reductions); a large |z| "
         "against the network's J_c(oo) is the error of the approximation itself. What each leaves "
         "out: the first correction, the correlation of w_i with the cell's own polarity and the "
         "finite correlation time of w_i (both of relative order sigma_w/v0), and finite N; the "
         "Fokker-Planck cage, every mode but one; the harmonic network, T1 events and the "
         "nonlinearity of the SPV energy (it is the exact answer of linear elasticity with the "
         "paper's alignment rule).",
         "", "| p0 | D_r | N | method | J_c | reference (like for like) | z | verdict |",
         "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for e in pred["entries"]:
        jc = _fmt(e["J_c"], e["error"])
        ref = "—" if "measured" not in e else f"{_fmt(e['measured'], e['measured_error'])} ({e['measured_what']})"
        z = "—" if e.get("z") is None else f"{e['z']:+.1f}"
        L.append(f"| {e['p0']:g} | {e['Dr']:g} | {e['N']} | {e['method']} | "
                 f"{jc} | {ref} | {z} | {e.get('verdict', 'no reference')} |")
    L += ["", "### Limits checked against the harmonic network (p0 = 3.1, 4x stiffness, dt = 0.005)", "",
          "| check | alignment | sizes | network J_c(oo) | predicted | z | verdict |",
          "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in pred["checks"]:
        z = "—" if c["z"] is None else f"{c['z']:+.1f}"
        L.append(f"| {c['check']} | {c['alignment']} | {', '.join(map(str, c['sizes']))} | "
                 f"{_fmt(c['J_c_network'], c['error'])} | {_fmt(c['predicted'], c['predicted_error'])} "
                 f"({c['predicted_what']}) | {z} | {c['verdict']} |")
    L += ["", "### D_r dependence at p0 = 3.1", ""] + [f"- {s}" for s in pred["dependence"]]
    L += ["", "### Verdicts and N dependence per method", ""] + [f"- {s}" for s in pred["summary"]]
    if "pc_form" in pred:
        L += ["", "### The paper's p_c(J) form at the Hessian's mu k_eff", "",
              "p_c(J) = p0* - D_r v0^2/(d mu^2 k J) (transitions.pc_flocking, p0* = 3.81, kappa = 1) "
              "with mu k_eff of tissues relaxed at the measured p_c(J) itself (lines_N400, D_r = 0.5); "
              "<theta^2> = D_r/(mu k) + D_r/J is the linearisation's own small parameter.", "",
              "| J | N | mu k_eff | d | p_c predicted | p_c measured (N = 400) | <theta^2> | z | verdict |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in pred["pc_form"]:
            L.append(f"| {r['J']:g} | {r['N']} | {_fmt(r['mu_k_eff'], r['mu_k_eff_err'])} | {r['d']} | "
                     f"{_fmt(r['p_c_predicted'], r['p_c_predicted_err'])} | "
                     f"{_fmt(r['p_c_measured'], r['p_c_err'])} | {r['theta2']:.2f} | {r['z']:+.1f} | "
                     f"{r['verdict']} |")
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.theory.onset_report")
    ap.add_argument("--data", default="docs/theory_data")
    ap.add_argument("--write", action="store_true", help="rewrite onset_predictions.json")
    args = ap.parse_args(argv)
    path = os.path.join(args.data, "onset_predictions.json")
    if args.write:
        with open(path, "w") as fh:
            json.dump(build(args.data), fh, indent=1)
    with open(path) as fh:
        print(markdown(json.load(fh)), end="")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
