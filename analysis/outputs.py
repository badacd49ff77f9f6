"""What ``analyze_run`` writes besides ``analysis.json``: the figures of a run
(:func:`write_figures`), ``curves.h5`` (:func:`write_curves`) and ``analysis.md``
(:func:`markdown`), and the JSON form of the results (:func:`jsonable`).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from spvmpi._format import fmt

from . import figures as figs
from .grouping import POINT_KEYS, point_name
from .motion import d0_free
from .task_analysis import AnalysisConfig

log = logging.getLogger(__name__)

__all__ = ["jsonable", "write_figures", "write_curves", "markdown"]


def jsonable(x):
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _nearest(values, target):
    values = np.asarray(sorted(set(values)))
    return float(values[np.argmin(np.abs(values - target))]) if values.size else None


def _fmt(v, e=None):
    return fmt(v, e, digits=4, missing="–")


def write_figures(points, diagrams, out_dir: Path, cfg: AnalysisConfig, notes: list) -> list:
    written = []

    def note_skip(name, why):
        notes.append(f"figure {name} skipped: {why}")
        log.info("figure %s skipped: %s", name, why)

    for N, dg in diagrams.items():
        w = figs.plot_phase_diagram(dg, out_dir / f"phase_diagram_N{N}")
        written += w or []
        if not w:
            note_skip(f"phase_diagram_N{N}", "no classified points")
    Ns = sorted({p["N"] for p in points})
    Nmain = max(Ns, key=lambda n: (sum(p["N"] == n for p in points), n))
    main = [p for p in points if p["N"] == Nmain]

    def curves_at(J, name, label_fmt="p0={p0:g}"):
        Jn = _nearest([p["J"] for p in main if name in p["curves"]], J)
        sel = sorted([p for p in main if p["J"] == Jn and name in p["curves"]], key=lambda p: p["p0"])
        return Jn, [dict(label=label_fmt.format(**p), Dr=p["Dr"], **p["curves"][name]) for p in sel]

    Jn, cs = curves_at(cfg.J_msd, "msd")
    if cs:
        D0 = cfg.D0 if cfg.D0 is not None else d0_free(1.0, main[0]["Dr"])
        written += figs.plot_msd(cs, out_dir / f"msd_N{Nmain}", D0=D0,
                                 title=f"N={Nmain}, J={Jn:g}")
    else:
        note_skip("msd", "no frames in this run")
    # phi, chi vs J for several N (p0 values nearest to the paper's 3.1 and 3.7, or all if few)
    p0s = sorted({p["p0"] for p in points})
    p0_sel = p0s if len(p0s) <= 3 else sorted({_nearest(p0s, 3.1), _nearest(p0s, 3.7)})
    series = []
    for N in Ns:
        for p0 in p0_sel:
            sel = sorted([p for p in points if p["N"] == N and p["p0"] == p0 and "phi" in p],
                         key=lambda p: p["J"])
            if len(sel) >= 2:
                series.append(dict(label=f"N={N}, p0={p0:g}", N=N,
                                   J=np.array([p["J"] for p in sel]),
                                   phi=np.array([p["phi"] for p in sel]),
                                   phi_err=np.array([p.get("phi_err", np.nan) for p in sel]),
                                   chi=np.array([p["chi"] for p in sel]),
                                   chi_err=np.array([p.get("chi_err", np.nan) for p in sel])))
    w = figs.plot_vicsek(series, out_dir / "vicsek")
    written += w
    if not w:
        note_skip("vicsek", "phi series at fewer than 2 J values per (N, p0)")
    Jc, cs = curves_at(cfg.J_cage, "mss_nn")
    if cs:
        sel = sorted([p for p in main if p["J"] == Jc and "inv_tau_cage" in p], key=lambda p: p["p0"])
        written += figs.plot_cage(cs, [p["p0"] for p in sel], [p["inv_tau_cage"] for p in sel],
                                  out_dir / f"cage_N{Nmain}", tau_free=cfg.a)
    else:
        note_skip("cage", "no frames in this run")
    _, qc = curves_at(cfg.J_msd, "Q")
    _, ac = curves_at(cfg.J_msd, "alpha2")
    w = figs.plot_overlap_alpha2(qc, ac, out_dir / f"overlap_alpha2_N{Nmain}")
    written += w
    if not w:
        note_skip("overlap_alpha2", "no frames in this run")
    _, mt = curves_at(cfg.J_msd, "msd_theta")
    _, c4 = curves_at(cfg.J_msd, "chi4")
    written += figs.plot_msd_theta_chi4(mt, c4, out_dir / f"msd_theta_chi4_N{Nmain}")
    with_maps = [p for p in main if "maps" in p]
    if with_maps:
        p0m = _nearest([p["p0"] for p in with_maps], float(np.median([p["p0"] for p in with_maps])))
        done = set()
        for Jt in (cfg.J_cage, cfg.J_msd):
            Jm = _nearest([p["J"] for p in with_maps if p["p0"] == p0m], Jt)
            if Jm in done:
                continue
            done.add(Jm)
            p = next(p for p in with_maps if p["p0"] == p0m and p["J"] == Jm)
            mp = p["maps"]
            written += figs.plot_maps(mp["field"], mp["h"], mp["x"], mp["C"],
                                      out_dir / figs.stem("maps", N=Nmain, p0=float(p0m), J=float(Jm)),
                                      title=f"N={Nmain} p0={p0m:g} J={Jm:g}, tau={mp['tau']:g}")
    else:
        note_skip("maps", "no frames in this run")
    return written


def write_curves(points, path: Path):
    """curves.h5, written to a temporary file renamed into place (a kill leaves the old file or
    none, never half of one); one group per point, named by :func:`analysis.grouping.point_name`."""
    import h5py

    from spvmpi.io.atomic import atomic_write

    with atomic_write(path) as tmp, h5py.File(tmp, "w") as h:
        for p in points:
            _curve_group(h, p)


def _curve_group(h, p: dict) -> None:
    """One point's group of curves.h5: its key attributes, curves and correlation map."""
    g = h.create_group(point_name(p))
    for k in (*POINT_KEYS, "n_replicas"):
        g.attrs[k] = p[k]
    for name, c in p["curves"].items():
        gc = g.create_group(name)
        for k in ("lag_steps", "t", "value", "sem", "n_pairs"):
            arr = np.asarray(c[k])
            gc.create_dataset(k, data=arr, dtype=arr.dtype)
    if "maps" in p:
        gm = g.create_group("C_par_perp")
        gm.create_dataset("x", data=np.asarray(p["maps"]["x"], np.float64), dtype=np.float64)
        gm.create_dataset("C", data=np.asarray(p["maps"]["C"], np.float64), dtype=np.float64)
        gm.attrs["n_maps"] = p["maps"]["n"]
        gm.attrs["tau"] = p["maps"]["tau"]


def markdown(res: dict) -> str:
    L = [f"# Analysis of `{res['run_dir']}`", "",
         f"{res['n_tasks']} task files, {res['n_failed']} failed/skipped; "
         f"{len(res['points'])} (N, p0, J) points.", "",
         "Conventions: chi = N<(phi-<phi>)^2> (SI; chi_noN without N also in analysis.json); "
         "D_self = slope/(4 D0) on the last decade of lags, D0 = v0^2/(2 Dr); "
         f"overlap method {res['config']['overlap_method']!r}, delta = {res['config']['delta']}; "
         "errors: analysis.stats.combine_replicas (within-replica errors for fewer than "
         "5 replicas, replica scatter × Student t from 5 on).", "",
         "n_eff: effective number of independent samples behind phi and q (summed over replicas).", "",
         "| N | p0 | J | rep | phi | n_eff(phi) | chi | q | n_eff(q) | D_self | tau_cage | phase |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in res["points"]:
        L.append(f"| {p['N']} | {p['p0']:g} | {p['J']:g} | {p['n_replicas']} | "
                 f"{_fmt(p.get('phi'), p.get('phi_err'))} | {_fmt(p.get('phi_neff'))} | "
                 f"{_fmt(p.get('chi'), p.get('chi_err'))} | "
                 f"{_fmt(p.get('q'), p.get('q_err'))} | {_fmt(p.get('q_neff'))} | "
                 f"{_fmt(p.get('d_self'), p.get('d_self_err'))} | "
                 f"{_fmt(p.get('tau_cage'))} | {p.get('phase') or '–'} |")
    for N, dg in res["diagrams"].items():
        L += ["", f"## Transition lines, N = {N}", "", "Solid-liquid (D_self = 1e-3 crossing in p0):", ""]
        for r in dg["solid_liquid"]:
            L.append(f"- J = {r['J']:g}: p0_c = {_fmt(r['p0_c'], r['err'])}"
                     f" (resampling {_fmt(r.get('err_resample'))}, interpolation {_fmt(r.get('err_interpolation'))})")
        L += ["", "Solid-liquid (D_self = 1e-3 crossing in J):", ""]
        for r in dg.get("solid_liquid_J", []):
            L.append(f"- p0 = {r['p0']:g}: J_c = {_fmt(r['J_c'], r['err'])}")
        L += ["", "Flocking (chi_phi peak in J):", ""]
        for r in dg["flocking_line"]:
            edge = " (at grid edge)" if r["at_edge"] else ""
            L.append(f"- p0 = {r['p0']:g}: J_c = {_fmt(r['J_c'], r['err'])}{edge}")
        if dg["disagreements"]:
            L += ["", "Criterion disagreements:", ""] + [f"- {d}" for d in dg["disagreements"]]
    if res["notes"]:
        L += ["", "## Notes", ""] + [f"- {n}" for n in res["notes"]]
    if res["figures"]:
        L += ["", "## Figures", ""] + [f"- `{Path(f).name}`" for f in res["figures"]]
    return "\n".join(L) + "\n"
