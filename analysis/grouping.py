"""Per-task results grouped into state points (N and every model parameter, dt and scheme:
:data:`POINT_KEYS`, never fewer): each scalar summarised across
replicas by its observable's rule, curves combined on their common lags, displacement maps
summed (:func:`group_results`).
"""

from __future__ import annotations

import numpy as np

from .stats import combine_replicas, replica_mean

__all__ = ["group_results", "POINT_KEYS", "point_key", "slice_key", "point_name", "slice_name"]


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
        pt[k + "_dof"] = e.dof  # degrees of freedom of the error (NaN: unknown)


def _summarise_maps(rs: list) -> dict | None:
    maps = [r.maps for r in rs if r.maps]
    if not maps:
        return None
    n = sum(mp["n"] for mp in maps)
    return dict(C=sum(mp["C_sum"] for mp in maps) / n, n=n, x=maps[0]["x"],
                field=maps[0]["field"], h=maps[0]["h"], tau=maps[0]["tau"])


#: what defines a state point: every model parameter, the time step and the scheme (tasks
#: that differ in any of them are never averaged as replicas); sorted in this order
POINT_KEYS = ("N", "Dr", "p0", "J", "v0", "KA", "KP", "A0", "mu", "dt", "scheme")
#: defaults of the point keys that are not the grid's (p0, J) or N: left out of names
_SLICE_DEFAULTS = {"Dr": 0.5, "v0": 1.0, "KA": 1.0, "KP": 1.0, "A0": 1.0, "mu": 1.0, "dt": 0.01,
                   "scheme": "euler"}


def point_key(m: dict) -> tuple:
    """The state point of a task's meta (or of a point): the values of :data:`POINT_KEYS`."""
    return tuple(m[k] for k in POINT_KEYS)


def slice_key(p: dict) -> tuple:
    """A point's phase-diagram slice: N and every point key but p0 and J."""
    return tuple(p[k] for k in POINT_KEYS if k not in ("p0", "J"))


def _tag(name: str, value) -> str:
    from spvmpi.ensemble.jobspec import value_tag

    return f"{name}={value if isinstance(value, str) else value_tag(value)}"


def point_name(p: dict) -> str:
    """An HDF5 group name of a point that no two points share: ``N16_p0=3.7_J=1`` plus
    ``_<key>=<value>`` for each other point key away from its default, values by their
    shortest exact repr (:func:`spvmpi.ensemble.jobspec.value_tag`), never ``%g``."""
    parts = [f"N{p['N']}", _tag("p0", p["p0"]), _tag("J", p["J"])]
    parts += [_tag(k, p[k]) for k, d in _SLICE_DEFAULTS.items() if p[k] != d]
    return "_".join(parts)


def slice_name(p: dict, alone: bool) -> str:
    """The key of a phase diagram: ``str(N)`` when N has one slice (``alone``), else N plus
    each slice parameter away from its default (``16_v0=0.05``)."""
    if alone:
        return str(p["N"])
    rest = [_tag(k, p[k]) for k, d in _SLICE_DEFAULTS.items() if p[k] != d]
    return "_".join([str(p["N"]), *rest]) if rest else f"{p['N']}_defaults"


def group_results(task_results: list) -> list:
    """Group per-task results (:class:`analysis.task_analysis.TaskResult`) by their state point (:data:`POINT_KEYS`: N, every model
    parameter, dt, scheme) into points (replica summaries, replica lists)."""
    groups: dict = {}
    for r in task_results:
        groups.setdefault(point_key(r.meta), []).append(r)
    points = []
    for key, rs in sorted(groups.items()):
        pt = dict(**dict(zip(POINT_KEYS, key)), n_replicas=len(rs),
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
