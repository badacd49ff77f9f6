"""The onset predictions table: docs/theory_data/onset_predictions.json and the docs/THEORY.md
section "Flocking onset from the tissue's elasticity", both made from committed data only:
- docs/theory_data/network_onset.json (spvmpi.studies.network_onset): the harmonic network's
  Binder curves and chi_phi per N = 100 ... 900 over relaxed configurations, its J_c(oo) from the
  U crossings of every pair of sizes (spvmpi.analysis.fss.onset), per N its chi_phi peak;
- docs/theory_data/caged_modes.json (spvmpi.studies.mode_meanfield): the mode-sum caged
  velocity (sigma_w^2, correlation times) per N and the mean-field onset built on it;
- docs/theory_data/network_zero.json: network against SPV at J = 0 (the D_r dependence check);
- docs/theory_data/onset_study.json (spvmpi.studies.onset): the first scans, the single-cage
  Fokker-Planck bracket, the limit checks and the SPV chi_phi peaks of
  docs/reproduction/paper/reduced (under "spv");
- docs/theory_data/pc_form.json: the stiffness at the measured p_c(J);
- docs/reproduction/paper/onsets.json when it exists: the SPV's J_c(oo) (entries with p0, D_r,
  J_c_inf, error_stat, error_syst, status, chi_phi_peaks per N); read automatically (a NaN
  systematic error counts as unknown; a per-N peak replaces the reduced runs' when its error is
  smaller).

Entries: one per (p0, D_r, N, method) with J_c, error and its degrees of freedom (`dof`: the
number of relaxed configurations less one), and, where a like-for-like reference exists,
`measured` (with its source), z = (measured - J_c)/combined error and a verdict: agrees when |z|
is within the two-sided 3-sigma tail (p = 0.0027) of a Student t with the Welch-Satterthwaite
dof of the combined error (Gaussian when both dof are unknown or large). Like for like: a
network chi_phi peak at N against the SPV chi_phi peak at the same N, p0, D_r and dt; the
network's J_c(oo) against the SPV's J_c(oo); the N -> oo approximations of linear elasticity
(first correction, mean fields) against the network's J_c(oo), the exact answer of the model
they approximate (and, in `measured_spv`, `z_spv`, against the SPV's J_c(oo) where it exists).
    python -m spvmpi.theory.onset_report [--data docs/theory_data] [--write]
prints the section (and with --write rewrites onset_predictions.json).
"""
from __future__ import annotations

import argparse
import json
import math
import os

Z_AGREE = 3.0
P_AGREE = math.erfc(Z_AGREE / math.sqrt(2.0))  # two-sided tail beyond 3 sigma: 0.0027
P0_STAR = 3.81  # paper: p0* = 3.81 (rigidity transition at v0 = 0)
ONSETS = os.path.join("docs", "reproduction", "paper", "onsets.json")
NET = "harmonic network"


def threshold(dof) -> float:
    """|z| limit of "agrees": the t quantile with dof degrees of freedom at the 3-sigma tail."""
    if dof is None or not math.isfinite(dof) or dof <= 0:
        return Z_AGREE
    from scipy.stats import t
    return float(t.isf(P_AGREE / 2.0, dof))


def _dof(e1, n1, e2, n2):
    """Welch-Satterthwaite dof of sqrt(e1^2 + e2^2); None (unknown) counts as infinite."""
    terms = [(e or 0.0) ** 2 / n for e, n in ((e1, n1), (e2, n2)) if n and math.isfinite(n) and n > 0]
    if not terms or not sum(terms) > 0:
        return None
    tot = (e1 or 0.0) ** 2 + (e2 or 0.0) ** 2
    return tot**2 / sum(((e or 0.0) ** 4) / n for e, n in ((e1, n1), (e2, n2))
                        if n and math.isfinite(n) and n > 0)


def _z(meas, merr, pred, perr, mdof=None, pdof=None):
    se = math.hypot(merr or 0.0, perr or 0.0)
    if meas is None or pred is None or not se > 0 or not math.isfinite(se):
        return None, "no comparison", None
    z = (meas - pred) / se
    dof = _dof(merr, mdof, perr, pdof)
    return z, "agrees" if abs(z) <= threshold(dof) else "disagrees", dof


def _spv(study: dict, N: int, p0: float, Dr: float, dt: float = 0.01):
    """Inverse-variance mean of the SPV chi_phi-peak onsets at (N, p0, Dr, dt), or None."""
    rows = [s for s in study.get("spv", []) if s["N"] == N and abs(s["p0"] - p0) < 1e-9
            and abs(s["Dr"] - Dr) < 1e-9 and abs(s["dt"] - dt) < 1e-12]
    if not rows:
        return None
    w = [1 / r["error"] ** 2 for r in rows]
    m = sum(wi * r["J_c"] for wi, r in zip(w, rows)) / sum(w)
    return m, 1 / math.sqrt(sum(w)), ", ".join(os.path.basename(r["source"]) for r in rows)


def spv_onsets(path: str = ONSETS) -> list[dict]:
    """The SPV's J_c(oo) entries of onsets.json that carry a value (none if the file is
    absent): p0, Dr, J_c, error (stat and syst in quadrature), status, sizes, chi_phi peaks."""
    if not os.path.exists(path):
        return []
    with open(path) as fh:
        doc = json.load(fh)
    out = []
    for e in doc.get("entries", []):
        if e.get("J_c_inf") is None:
            continue
        fin = lambda x: float(x) if x is not None and math.isfinite(float(x)) else 0.0  # noqa: E731
        st, sy = fin(e.get("error_stat")), fin(e.get("error_syst"))
        err = fin(e.get("error")) or math.hypot(st, sy)  # a NaN systematic counts as unknown (0)
        out.append({"p0": float(e["p0"]), "Dr": float(e.get("D_r", e.get("Dr"))),
                    "J_c": float(e["J_c_inf"]), "error": float(err), "error_stat": st,
                    "error_syst": sy, "status": e.get("status", "unknown"),
                    "sizes": e.get("sizes", []), "dt": e.get("dt", 0.01),
                    "phase": e.get("phase", "solid"), "chi_phi_peaks": e.get("chi_phi_peaks", {})})
    return out


def _spv_inf(onsets: list[dict], p0: float, Dr: float):
    rows = [o for o in onsets if abs(o["p0"] - p0) < 1e-9 and abs(o["Dr"] - Dr) < 1e-9
            and o["phase"] == "solid"]
    return rows[0] if rows else None


def _spv_peak(study: dict, onsets: list[dict], N: int, p0: float, Dr: float):
    """SPV chi_phi peak at N: of onsets.json's per-N peak (if it has one with an error) and the
    reduced runs' peak, the one with the smaller error."""
    cands = []
    o = _spv_inf(onsets, p0, Dr)
    pk = (o or {}).get("chi_phi_peaks", {}).get(str(N))
    if pk and pk.get("x") is not None and pk.get("x_err"):
        cands.append((pk["x"], pk["x_err"], "SPV chi_phi peak (onsets.json)"))
    ref = _spv(study, N, p0, Dr)
    if ref is not None:
        cands.append((ref[0], ref[1], f"SPV chi_phi peak ({ref[2]})"))
    return min(cands, key=lambda c: c[1]) if cands else None


def _entry(p0, Dr, N, method, J_c, error, ref=None, dof=None, **extra):
    e = {"p0": p0, "Dr": Dr, "N": N, "method": method, "J_c": J_c, "error": error, "dof": dof,
         **extra}
    if ref is not None:
        meas, merr, what, mdof = (tuple(ref) + (None,))[:4]
        z, verdict, cdof = _z(meas, merr, J_c, error, mdof, dof)
        e.update(measured=meas, measured_error=merr, measured_what=what,
                 z=None if z is None else round(z, 2), verdict=verdict,
                 z_limit=round(threshold(cdof), 2))
    return e


def _with_spv(e: dict, spv_inf) -> dict:
    if spv_inf is not None and e.get("J_c") is not None:
        z, verdict, cdof = _z(spv_inf["J_c"], spv_inf["error"], e["J_c"], e["error"], None,
                              e.get("dof"))
        e.update(measured_spv=spv_inf["J_c"], measured_spv_error=spv_inf["error"],
                 measured_spv_status=spv_inf["status"], z_spv=None if z is None else round(z, 2),
                 verdict_spv=verdict)
    return e


def network_entries(net: dict, study: dict, onsets: list[dict]) -> list[dict]:
    """Per point: the network's chi_phi peak per N (against the SPV's at that N) and its J_c(oo)
    (against the SPV's J_c(oo) when onsets.json has it)."""
    out = []
    for rec in net["points"]:
        p0, Dr = rec["p0"], rec["Dr"]
        for n in rec["sizes"]:
            pk, C = rec["chi_peak"][str(n)], rec["U"][str(n)]["configs"]
            ref = _spv_peak(study, onsets, n, p0, Dr)
            out.append(_entry(p0, Dr, n, f"{NET} chi_phi peak", pk["J"], pk["error"],
                              ref, dof=C - 1, at_edge=pk["at_edge"]))
        on = rec.get("onset")
        if not on:
            continue
        dof = min(rec["U"][str(n)]["configs"] for n in rec["sizes"]) - 1
        sizes = ", ".join(map(str, rec["sizes"]))
        method = f"{NET} J_c(oo), U_P crossings over N = {sizes}"
        value = on["x_c"] if on["x_c"] == on["x_c"] else None
        spv = _spv_inf(onsets, p0, Dr)
        ref = None if spv is None else (spv["J_c"], spv["error"],
                                        f"SPV J_c(oo) (onsets.json, {spv['status']})")
        e = _entry(p0, Dr, "inf", method, value, on["err"] if value is not None else None, ref,
                   dof=dof, error_stat=on["err_stat"], error_syst=on["err_sys"],
                   error_numerical_only=rec["onset_numerical_only"]["err"],
                   fit=on["method"], pairs=on["pairs"])
        if value is None:
            e["verdict"] = "no Binder crossing of any pair of sizes in the J range"
        out.append(e)
    return out


def peak_drift(sizes, J, err, theta: float = 0.5) -> dict | None:
    """Weighted fit J_peak(N) = J_inf + a N^(-theta) of chi_phi peak positions over >= 3 sizes
    (theta = 1/2, the mean-field 1/nu_bar, as spvmpi.analysis.fss.onset): J_inf, its error
    (scaled by sqrt(chi2/dof) when that exceeds 1), chi2/dof. A peak drifts with N in a
    direction set by the observable, so this is a finite-size trend of the peaks, compared only
    with the same trend of the SPV's peaks over the same sizes."""
    import numpy as np
    x, y, e = (np.asarray(a, dtype=float) for a in (sizes, J, err))
    ok = np.isfinite(y) & np.isfinite(e) & (e > 0)
    if ok.sum() < 3:
        return None
    A = np.stack([np.ones(ok.sum()), x[ok] ** (-theta)], axis=1) / e[ok, None]
    sol, *_ = np.linalg.lstsq(A, y[ok] / e[ok], rcond=None)
    cov = np.linalg.inv(A.T @ A)
    dof = int(ok.sum()) - 2
    chi2 = float(np.sum((A @ sol - y[ok] / e[ok]) ** 2) / dof)
    return {"J_inf": float(sol[0]), "error": float(math.sqrt(cov[0, 0] * max(1.0, chi2))),
            "a": float(sol[1]), "chi2_dof": chi2, "dof": dof, "sizes": [int(n) for n in x[ok]]}


def peak_drift_entries(net: dict, study: dict) -> list[dict]:
    """Per point: the network's chi_phi peak trend extrapolated to N = oo, against the same
    trend of the SPV's chi_phi peaks where those exist at >= 3 of the same sizes."""
    out = []
    for rec in net["points"]:
        p0, Dr = rec["p0"], rec["Dr"]
        ns = rec["sizes"]
        fit = peak_drift(ns, [rec["chi_peak"][str(n)]["J"] for n in ns],
                         [rec["chi_peak"][str(n)]["error"] for n in ns])
        if fit is None:
            continue
        spv = {n: _spv(study, n, p0, Dr) for n in ns}
        have = [n for n in ns if spv[n]]
        sfit = peak_drift(have, [spv[n][0] for n in have], [spv[n][1] for n in have]) \
            if len(have) >= 3 else None
        ref = None if sfit is None else (sfit["J_inf"], sfit["error"],
                                         "SPV chi_phi peaks extrapolated the same way (N = "
                                         + ", ".join(map(str, have)) + ")", sfit["dof"])
        out.append(_entry(p0, Dr, "inf", f"{NET} chi_phi peaks extrapolated, J_pk = J + a N^(-1/2)",
                          fit["J_inf"], fit["error"], ref, dof=fit["dof"],
                          chi2_dof=round(fit["chi2_dof"], 3),
                          spv_chi2_dof=None if sfit is None else round(sfit["chi2_dof"], 3)))
    return out


def _net_inf(net_entries: list[dict], p0: float, Dr: float):
    """The network's J_c(oo) from the Binder crossings (the reference of the approximations),
    or None where the crossings give none."""
    for e in net_entries:
        if e["N"] == "inf" and e["p0"] == p0 and e["Dr"] == Dr and e["J_c"] is not None \
                and e["method"].startswith(f"{NET} J_c(oo)"):
            return (e["J_c"], e["error"], f"{NET} J_c(oo)", e["dof"])
    return None


def approximation_entries(modes: dict | None, study: dict, net_entries: list[dict],
                          onsets: list[dict]) -> list[dict]:
    """The N -> oo approximations of linear elasticity, each against the network's J_c(oo):
    the mode-sum mean field and the first correction (per N of the spectrum), and the earlier
    single-cage Fokker-Planck bracket (onset_study.json)."""
    from spvmpi.theory import onset
    out = []
    for r in (modes or {}).get("rows", []):
        p0, Dr, n = r["p0"], r["Dr"], r["N"]
        ref, spv = _net_inf(net_entries, p0, Dr), _spv_inf(onsets, p0, Dr)
        s2, s2e = r["sigma_w2"]
        jc = onset.jc_first_correction(math.sqrt(s2), 1.0, Dr)
        out.append(_with_spv(_entry(p0, Dr, n, "first correction, Gaussian w (mode-sum sigma_w)",
                                    jc, jc * 0.5 * s2e / s2, ref, dof=r["configs"] - 1), spv))
        mf = r.get("mean_field")
        if mf and mf["J_c"] is not None:
            out.append(_with_spv(_entry(
                p0, Dr, n, "mean field, mode-sum caged velocity (variance and correlation)",
                mf["J_c"], mf["J_c_err"], ref, dof=None, tau_w2=r["tau_w2"][0],
                tau_dir=r["tau_dir"][0], t_zero=r["t_zero"][0]), spv))
    for rec in study["points"]:
        p0, Dr = rec["p0"], rec["Dr"]
        ref = _net_inf(net_entries, p0, Dr)
        for n in sorted(int(k) for k in rec["sizes"]):
            m = rec["sizes"][str(n)]["modes"]
            out.append(_entry(p0, Dr, n, "first correction, measured <1/|w|> (network, J = 0)",
                              *m["J_c_first_measured"], ref, dof=2))
            fv, fe = m["fp_onset_mu_k_v"], m["fp_onset_mu_k_eff"]
            if fv is not None and fe is not None:
                out.append(_entry(p0, Dr, n, "single-cage Fokker-Planck (mu k_v .. mu k_eff)",
                                  (fv + fe) / 2, abs(fv - fe) / 2, ref))
    return out


def entries(study: dict, net: dict | None = None, modes: dict | None = None,
            onsets: list[dict] | None = None) -> list[dict]:
    onsets = onsets or []
    nets = (network_entries(net, study, onsets) + peak_drift_entries(net, study)) if net else []
    return nets + approximation_entries(modes, study, nets, onsets)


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
        z, verdict, _ = _z(f["J_cross"], f["J_cross_err"], pred, perr)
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
            z, verdict, _ = _z(r["p_c_measured"], r["p_c_err"], pred, perr)
            out.append({"J": r["J"], "N": r["N"], "p0_relaxed": r["p0"], "mu_k_eff": mk,
                        "mu_k_eff_err": mk_err, "d": d, "p_c_predicted": pred,
                        "p_c_predicted_err": perr, "p_c_measured": r["p_c_measured"],
                        "p_c_err": r["p_c_err"], "theta2": float(th2.numeric(k=mk, J=r["J"],
                                                                              Dr=r["Dr"], mu=1.0)),
                        "z": round(z, 2), "verdict": verdict})
    return out


def dependence(study: dict, ents: list[dict], onsets: list[dict]) -> list[str]:
    """Which approximation follows the D_r dependence at p0 = 3.1: per method, J_c/D_r at
    D_r = 0.25, 0.5, 1 (at N = oo, else the largest N it has) and the log-slope
    d ln J_c/d ln D_r between D_r = 0.25 and 1.0; the SPV's from its chi_phi peaks at N = 400
    and from onsets.json."""
    lines = []

    def line(label, v):
        a, b = v[0.25], v[1.0]
        if not (a[0] and b[0] and a[0] > 0 and b[0] > 0):
            return
        slope = math.log(b[0] / a[0]) / math.log(4.0)
        err = math.hypot((a[1] or 0) / a[0], (b[1] or 0) / b[0]) / math.log(4.0)
        lines.append(f"{label}: J_c/D_r = " + ", ".join(f"{v[D][0] / D:.2f}" for D in sorted(v))
                     + " at D_r = " + ", ".join(f"{D:g}" for D in sorted(v))
                     + f"; d ln J_c/d ln D_r = {slope:.2f} ± {err:.2f}")
    for m in dict.fromkeys(e["method"] for e in ents):
        rows = [e for e in ents if e["method"] == m and e["p0"] == 3.1 and e["J_c"] is not None]
        if not rows:
            continue
        ns = {e["N"] for e in rows}
        n = "inf" if "inf" in ns else max(ns)
        v = {e["Dr"]: (e["J_c"], e["error"]) for e in rows if e["N"] == n}
        if {0.25, 0.5, 1.0} <= set(v):
            line(f"{m} (N = {n})", v)
    spv = {D: _spv(study, 400, 3.1, D) for D in (0.25, 0.5, 1.0)}
    if all(spv.values()):
        line("SPV chi_phi peak (N = 400)", {D: spv[D][:2] for D in spv})
    inf = {D: _spv_inf(onsets, 3.1, D) for D in (0.25, 0.5, 1.0)}
    if all(inf.values()):
        line("SPV J_c(oo) (onsets.json)", {D: (inf[D]["J_c"], inf[D]["error"]) for D in inf})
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
                seq = [e for n in ns for e in rows if (e["p0"], e["Dr"], e["N"]) == (p0, Dr, n)
                       and e["J_c"] is not None]
                if len(seq) > 1:
                    parts.append(" -> ".join(f"{e['J_c']:.3f}" for e in seq)
                                 + f" (p0 = {p0:g}, D_r = {Dr:g})")
            if parts:
                out.append(f"{m}, N = {' -> '.join(map(str, ns))}: " + "; ".join(parts))
    return out


def zero_coupling_lines(zero: dict | None) -> list[str]:
    """Network against SPV at J = 0 (N = 400, p0 = 3.1) per D_r: <phi> and chi_phi, with z."""
    out = []
    for r in (zero or {}).get("rows", []):
        if "spv_phi" not in r:
            continue
        parts = []
        for key in ("phi", "chi"):
            (a, ae), (b, be) = r[f"network_{key}"], r[f"spv_{key}"]
            z, verdict, _ = _z(b, be, a, ae, None, r["configs"] - 1)
            parts.append(f"{key} network {a:.3f} ± {ae:.2g} vs SPV {b:.3f} ± {be:.2g} "
                         f"(z = {z:+.1f}, {verdict})")
        out.append(f"D_r = {r['Dr']:g}, J = 0, N = {r['N']}: " + "; ".join(parts)
                   + f"; SPV shape index q = {r['spv_q'][0]:.4f}")
    return out


def caged_velocity_rows(modes: dict | None) -> list[dict]:
    """The mode-sum caged velocity per (p0, D_r, N): sigma_w^2, tau_w2, tau_dir, t_zero (mean and
    standard error over the configurations), as caged_modes.json holds them."""
    keys = ("sigma_w2", "tau_w2", "tau_dir", "t_zero")
    return [{"p0": r["p0"], "Dr": r["Dr"], "N": r["N"], "configs": r["configs"],
             **{k: r[k] for k in keys}} for r in (modes or {}).get("rows", [])]


def pooled_peak_lines(ents: list[dict], study: dict, n_min: int = 256) -> list[str]:
    """Robustness of the network-vs-SPV peak comparison at p0 = 3.1: the network's chi_phi peaks
    at N >= n_min pooled (inverse-variance mean, dof summed over sizes, chi2/dof of one common
    value: a peak that does not move with N over these sizes can be set against the SPV's at
    any of them) against the SPV's peak at N = 400."""
    import numpy as np
    out = []
    for Dr in (0.25, 0.5, 1.0):
        rows = [e for e in ents if e["method"] == f"{NET} chi_phi peak" and e["p0"] == 3.1
                and e["Dr"] == Dr and e["N"] != "inf" and e["N"] >= n_min and e["error"]]
        ref = _spv(study, 400, 3.1, Dr)
        if len(rows) < 2 or ref is None:
            continue
        J, err = np.array([e["J_c"] for e in rows]), np.array([e["error"] for e in rows])
        w = 1.0 / err**2
        mean, se = float(np.sum(w * J) / w.sum()), float(1.0 / math.sqrt(w.sum()))
        chi2 = float(np.sum(w * (J - mean) ** 2) / (len(rows) - 1))
        dof = float(sum(e["dof"] for e in rows if e["dof"]))
        z, verdict, cdof = _z(ref[0], ref[1], mean, se, None, dof)
        out.append(f"D_r = {Dr:g}: network chi_phi peaks at N = "
                   + ", ".join(f"{e['N']}: {e['J_c']:.3f} ± {e['error']:.2g}" for e in rows)
                   + f"; pooled {mean:.3f} ± {se:.2g} (chi2/dof of one common value {chi2:.2f}, "
                   f"dof {dof:g}) against the SPV's {ref[0]:.3f} ± {ref[1]:.2g} at N = 400: "
                   f"z = {z:+.1f} (limit {threshold(cdof):.2f}), {verdict}")
    return out


def _load(path):
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        return json.load(fh)


def build(data_dir: str = "docs/theory_data", onsets_path: str = ONSETS) -> dict:
    study = _load(os.path.join(data_dir, "onset_study.json"))
    net = _load(os.path.join(data_dir, "network_onset.json"))
    modes = _load(os.path.join(data_dir, "caged_modes.json"))
    zero = _load(os.path.join(data_dir, "network_zero.json"))
    onsets = spv_onsets(onsets_path)
    ents = entries(study, net, modes, onsets)
    sources = [f"docs/theory_data/{n}" for n in ("network_onset.json", "caged_modes.json",
                                                  "network_zero.json", "onset_study.json",
                                                  "pc_form.json")
               if os.path.exists(os.path.join(data_dir, n))]
    out = {"provenance": {"command": "python -m spvmpi.theory.onset_report --write",
                          "from": sources + ([onsets_path] if onsets else []),
                          "network": (net or {}).get("provenance"),
                          "caged_modes": (modes or {}).get("provenance"),
                          "study": study["provenance"], "z_agree": Z_AGREE,
                          "spv_onsets": "onsets.json: " + (f"{len(onsets)} entries with a value"
                                                           if onsets else "absent or no value yet")},
           "entries": ents, "checks": checks(study), "dependence": dependence(study, ents, onsets),
           "zero_coupling": zero_coupling_lines(zero), "summary": summary(ents),
           "caged_velocity": caged_velocity_rows(modes),
           "pooled_peaks": pooled_peak_lines(ents, study)}
    pc = _load(os.path.join(data_dir, "pc_form.json"))
    if pc:
        out["pc_form"] = pc_form_rows(pc)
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
         + ", ".join(os.path.basename(f) for f in pred["provenance"]["from"]) + "; "
         + pred["provenance"]["spv_onsets"] + "). "
         "Methods: the harmonic network (theory.harmonic_network: du/dt = v0 n - mu H u on the "
         "Hessian of each relaxed configuration, the paper's nonlinear alignment, Euler dt = 0.01 "
         "as the SPV runs; spvmpi.studies.network_onset) with its chi_phi peak per N and its "
         "J_c(oo) from the Binder crossings of the polar order over every pair of sizes, "
         "extrapolated in N^(-1/2) (spvmpi.analysis.fss.onset on the mean and standard error over "
         "relaxed configurations per J); the mean field of one tagged cell whose caged velocity "
         "has the full mode-sum correlation, self response through every mode plus a Gaussian bath "
         "(theory.caged_modes; no cage fitted); the first correction to the rigid limit "
         "J_c = 4 D_r sigma_w/(sqrt(pi) v0) (theory.onset; sigma_w from the mode sums, or "
         "4 D_r/(v0 <1/|w|>) with <1/|w|> measured); the earlier single-cage Fokker-Planck bracket "
         "(theory.selfconsistent between mu k_v and mu k_eff). z = (measured - J_c)/combined "
         f"error; agrees if |z| is within the {Z_AGREE:g}-sigma two-sided tail of a Student t "
         "with the combined error's Welch-Satterthwaite dof (column z limit).",
         "", "Errors: the network's J_c(oo) error is the resampling error of the crossings "
         "(standard errors over configurations per J: configuration spread and numerical error "
         "together) ⊕ the systematic shift of the extrapolation; `error_numerical_only` in the "
         "JSON is the same with the time-averaging (jackknife) errors alone. A large |z| of an "
         "approximation against the network's J_c(oo) is the error of the approximation. What "
         "each leaves out: the mean field, the other cells' response to the tagged cell (bath at "
         "J = 0 statistics) and the cell-to-cell variation of the local mode density; the first "
         "correction, the correlation of w_i with the cell's own polarity and its finite "
         "correlation time; the single cage, every mode but one; the harmonic network, T1 events "
         "and the nonlinearity of the SPV energy (it is the exact answer of linear elasticity "
         "with the paper's alignment rule).",
         "", "| p0 | D_r | N | method | J_c | dof | reference (like for like) | z | z limit | verdict |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for e in pred["entries"]:
        jc = _fmt(e["J_c"], e["error"])
        ref = "—" if "measured" not in e else f"{_fmt(e['measured'], e['measured_error'])} ({e['measured_what']})"
        z = "—" if e.get("z") is None else f"{e['z']:+.1f}"
        lim = "—" if e.get("z_limit") is None else f"{e['z_limit']:.2f}"
        dof = "—" if e.get("dof") is None else f"{e['dof']:g}"
        L.append(f"| {e['p0']:g} | {e['Dr']:g} | {e['N']} | {e['method']} | {jc} | {dof} | "
                 f"{ref} | {z} | {lim} | {e.get('verdict', 'no reference')} |")
    spv = [e for e in pred["entries"] if "z_spv" in e]
    if spv:
        L += ["", "### Against the SPV's J_c(oo) (onsets.json)", "",
              "| p0 | D_r | N | method | J_c | SPV J_c(oo) | status | z | verdict |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for e in spv:
            L.append(f"| {e['p0']:g} | {e['Dr']:g} | {e['N']} | {e['method']} | "
                     f"{_fmt(e['J_c'], e['error'])} | {_fmt(e['measured_spv'], e['measured_spv_error'])} | "
                     f"{e['measured_spv_status']} | {e['z_spv']:+.1f} | {e['verdict_spv']} |")
    L += ["", "### Limits checked against the harmonic network (p0 = 3.1, 4x stiffness, dt = 0.005)", "",
          "| check | alignment | sizes | network J_c(oo) | predicted | z | verdict |",
          "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in pred["checks"]:
        z = "—" if c["z"] is None else f"{c['z']:+.1f}"
        L.append(f"| {c['check']} | {c['alignment']} | {', '.join(map(str, c['sizes']))} | "
                 f"{_fmt(c['J_c_network'], c['error'])} | {_fmt(c['predicted'], c['predicted_error'])} "
                 f"({c['predicted_what']}) | {z} | {c['verdict']} |")
    L += ["", "### D_r dependence at p0 = 3.1", ""] + [f"- {s}" for s in pred["dependence"]]
    if pred.get("caged_velocity"):
        L += ["", "### The caged velocity from the mode sums (theory.caged_modes)", "",
              "C_w(t) = (1/N) sum_n c_n(t) over the non-translation modes of each relaxed "
              "configuration (mean ± standard error over configurations): sigma_w^2 = C_w(0); "
              "the integral of C_w vanishes (the cage pushes back), so the correlation times are "
              "tau_w2 = int rho^2 dt and the direction time tau_dir = int <cos(alpha(t) - "
              "alpha(0))> dt (Gaussian w), with t_zero where C_w first changes sign.", "",
              "| p0 | D_r | N | configs | sigma_w^2 | tau_w2 | tau_dir | t_zero |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in pred["caged_velocity"]:
            L.append(f"| {r['p0']:g} | {r['Dr']:g} | {r['N']} | {r['configs']} | "
                     + " | ".join(_fmt(*r[k], nd=4) for k in ("sigma_w2", "tau_w2", "tau_dir", "t_zero"))
                     + " |")
    if pred.get("pooled_peaks"):
        L += ["", "### Network chi_phi peaks pooled over N >= 256 against the SPV's (p0 = 3.1)", ""] + [
            f"- {s}" for s in pred["pooled_peaks"]]
    if pred.get("zero_coupling"):
        L += ["", "### Network and SPV at J = 0 (no alignment: elasticity alone)", ""] + [
            f"- {s}" for s in pred["zero_coupling"]]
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
