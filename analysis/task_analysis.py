"""One task file's analysis: every registered observable whose raw data the file holds.

:class:`AnalysisConfig` holds the analysis' choices; :func:`analyze_task` computes each
observable of :data:`spvmpi.observables.OBSERVABLES` (:mod:`analysis.measure`) on one task
file and files its outputs under scalars, curves or maps; :func:`analyze_file` does so for a
path, turning a failed or unreadable task into an error entry. Units: time 1/(μ K_A A0),
length √A0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from spvmpi.observables import FRAME_FIELDS, OBSERVABLES, curve_names, scalar_names

from .load import RunError
from .measure import TaskData
from .motion import LagCurve
from .stats import Estimate

__all__ = ["AnalysisConfig", "TaskResult", "TaskError", "analyze_task", "analyze_file", "SCALARS", "CURVES"]

#: Scalar and curve outputs of the built-in observables (spvmpi.observables.scalar_names() and
#: curve_names() also see observables registered later).
SCALARS = scalar_names()
CURVES = curve_names()


@dataclass
class AnalysisConfig:
    """Choices of the analysis (all times in units 1/(mu K_A A0), lengths sqrt(A0)).

    delta: overlap site size / cutoff (SI: 0.66). overlap_method: 'lattice' (SI) or 'particle'.
    tau_alpha: interval of the displacement maps (SI: 100; the nearest available lag is used).
    t_star: lower limit of tau_Q. max_lag_fraction: two-time curves use lags up to this fraction
    of the frame span, one per log bin of 1/lags_per_decade decades (the lag with most pairs).
    max_pairs: at most this many origins per lag (evenly spread).
    max_maps: displacement maps per task. discard_fraction: leading fraction of each series
    dropped. phi_factor: flocking threshold in units of sqrt(pi/(4N)). D0: normalisation of
    D_self (None: v0^2/(2 Dr) from the task attributes). a: cell size for tau_free = a/v0.
    J_msd: J at which MSD, Q, alpha_2 are compared across p0 (paper: 2); J_cage: J of the
    MSS_nn figure (paper: 0).
    """

    delta: float = 0.66
    overlap_method: str = "lattice"
    tau_alpha: float = 100.0
    t_star: float = 1.0
    max_lag_fraction: float = 0.5
    max_pairs: int | None = 256
    lags_per_decade: int = 10
    max_maps: int = 16
    discard_fraction: float = 0.0
    phi_factor: float = 4.0
    D0: float | None = None
    a: float = 1.0
    n_boot: int = 300
    J_msd: float = 2.0
    J_cage: float = 0.0
    make_figures: bool = True
    figure_formats: tuple = ("png", "pdf")


@dataclass
class TaskResult:
    """One task file's analysis (:func:`analyze_task`).

    ``meta``: task id, N, p0, J, replica, dt, box, v0, Dr; ``scalars``: output name ->
    :class:`analysis.stats.Estimate`; ``curves``: output name -> dict of arrays on the lag grid
    (``lag_steps``, ``t`` in 1/(μ K_A A0), ``value``, ``sem``, ``n_pairs``); ``maps``: summed
    displacement correlation (``C_sum``, count ``n``, example field) or None; ``summaries``:
    output name -> the summary rule of its observable; ``notes``: what was skipped;
    ``extra``: small per-task facts the grouping keeps (``d_self_window``, ``tau_Q_truncated``).
    """

    meta: dict
    scalars: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    maps: dict | None = None
    summaries: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TaskError:
    """A task file that was not analysed (failed, unreadable, or its analysis raised): why."""

    error: str


def _lag_curve_summary(c: LagCurve) -> dict:
    return dict(lag_steps=c.lag_steps, t=c.t, value=c.value, sem=c.sem, n_pairs=c.n_pairs)


def _store(out: TaskResult, obs, name: str, value) -> None:
    """File one compute output under scalars, curves or maps, as its observable declares."""
    if isinstance(value, Estimate) and name in obs.scalars:
        out.scalars[name] = value
    elif isinstance(value, LagCurve) and name in obs.curves:
        out.curves[name] = _lag_curve_summary(value)
    elif name == "maps":
        out.maps = value
    else:
        raise TypeError(f"observable {obs.name!r} returned undeclared output {name!r} "
                        f"({type(value).__name__})")


def _missing_notes(task: TaskData) -> list:
    tid = task.handle.task_id
    if not task.series:
        return [f"{tid}: no /series"]
    if task.frame_steps is None or task.frame_steps.size < 2:
        return [f"{tid}: no frames (MSD, MSS_nn, Q, maps skipped)"]
    if task.pairs is None:
        return [f"{tid}: frames give no lag pairs"]
    return [f"{tid}: no /frames/{f}" for f in FRAME_FIELDS if f not in task.frame_names]


def analyze_task(handle, cfg: AnalysisConfig | None = None) -> TaskResult:
    """All registered observables (:data:`spvmpi.observables.OBSERVABLES`) whose raw data one
    task file (a :class:`analysis.load.TaskHandle`) holds, as a :class:`TaskResult`."""
    task = TaskData(handle, cfg or AnalysisConfig())
    out = TaskResult(meta=task.meta, notes=_missing_notes(task), extra=task.extra)
    for obs in OBSERVABLES.values():
        if not task.has(obs):
            continue
        for name, value in obs.compute_fn()(task).items():
            _store(out, obs, name, value)
            out.summaries[name] = obs.summary
    task.release()
    return out


def analyze_file(path, cfg: AnalysisConfig) -> TaskResult | TaskError:
    """One task file: its analysis, or a :class:`TaskError` (failed or unreadable task)."""
    from .load import TaskHandle, read_attrs

    try:
        h = TaskHandle(Path(path), read_attrs(path))
    except RunError as e:
        return TaskError(f"{Path(path).stem}: unreadable, skipped ({e})")
    if not h.ok:
        return TaskError(f"{h.task_id}: status {h.attrs.get('status')!r} "
                         f"({h.attrs.get('reason', '')}), skipped")
    try:
        return analyze_task(h, cfg)
    except (KeyError, ValueError, OSError) as e:
        return TaskError(f"{h.task_id}: could not be analysed ({type(e).__name__}: {e})")
