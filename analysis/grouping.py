"""Per-task results grouped into state points (N, D_r, p0, J): each scalar summarised across
replicas by its observable's rule, curves combined on their common lags, displacement maps
summed (:func:`group_results`).
"""

from __future__ import annotations

import numpy as np

from .stats import combine_replicas, replica_mean

__all__ = ["group_results"]


def _combine_curves(curves: list) -> dict:
    """Replica mean of curves on their common lags; error = spread across replicas (>= 2) or the
    within-trajectory sem (1 replica)."""
    common = curves[0]["lag_steps"]
    for c in curves[1:]:
        common = np.intersect1d(common, c["lag_steps"])
    vals, sems, npairs = [], [], 0
    for c in curves:
        idx = np.searchsorted(c["lag_steps"], common)
        vals.append(c["value"][idx])
        sems.append(c["sem"][idx])
        npairs = npairs + c["n_pairs"][idx]
    t = np.interp(common, curves[0]["lag_steps"], curves[0]["t"])  # common lags are a subset
    if len(curves) >= 2:
        m, s, _ = replica_mean(vals)
    else:
        m, s = vals[0], sems[0]
    return dict(lag_steps=common, t=t, value=np.asarray(m), sem=np.asarray(s),
                n_pairs=np.asarray(npairs), n_replicas=len(curves))


def _summarise_scalars(pt: dict, rs: list) -> None:
    """Each scalar output across the replicas of a point, by its observable's summary rule:
    value, ``_err``, ``_neff`` (effective independent samples), ``_method`` and the replicas."""
    names = sorted({k for r in rs for k in r.scalars})
    for k in names:
        have = [r.scalars[k] for r in rs if k in r.scalars]
        rule = next(r.summaries[k] for r in rs if k in r.scalars)
        e = combine_replicas(have) if rule == "replicas" else rule(have)
        pt["replicas"][k] = [h.value for h in have]
        pt["replica_errors"][k] = [h.err for h in have]
        pt[k], pt[k + "_err"], pt[k + "_neff"], pt[k + "_method"] = e.value, e.err, e.n_eff, e.method


def _summarise_maps(rs: list) -> dict | None:
    maps = [r.maps for r in rs if r.maps]
    if not maps:
        return None
    n = sum(mp["n"] for mp in maps)
    return dict(C=sum(mp["C_sum"] for mp in maps) / n, n=n, x=maps[0]["x"],
                field=maps[0]["field"], h=maps[0]["h"], tau=maps[0]["tau"])


def group_results(task_results: list) -> list:
    """Group per-task results (:class:`analysis.task_analysis.TaskResult`) by (N, D_r, p0, J)
    into points (replica summaries, replica lists)."""
    groups: dict = {}
    for r in task_results:
        m = r.meta
        groups.setdefault((m["N"], m["Dr"], m["p0"], m["J"]), []).append(r)
    points = []
    for (N, Dr, p0, J), rs in sorted(groups.items()):
        pt = dict(N=N, p0=p0, J=J, Dr=Dr, n_replicas=len(rs),
                  task_ids=[r.meta["task_id"] for r in rs], replicas={}, replica_errors={},
                  curves={})
        _summarise_scalars(pt, rs)
        for k in sorted({k for r in rs for k in r.curves}):
            pt["curves"][k] = _combine_curves([r.curves[k] for r in rs if k in r.curves])
        maps = _summarise_maps(rs)
        if maps:
            pt["maps"] = maps
        windows = [r.extra["d_self_window"] for r in rs if "d_self_window" in r.extra]
        if windows:
            pt["d_self_window"] = windows[0]
        if any(r.extra.get("tau_Q_truncated") for r in rs):
            pt["tau_Q_truncated"] = True
        points.append(pt)
    return points
