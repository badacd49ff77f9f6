"""The observable registry: one entry per observable a job can ask for (no Numba here).

Adding an observable is ONE :class:`Observable` entry (or one :func:`register` call): its name,
units, meaning, the raw data it needs — engine series (:mod:`spvmpi.engine.series`) and/or frame
fields — how one task's value is computed and how the values of the replicas of a state point
are summarised. Everything else reads this table:

* the job spec validates ``observables`` against it and records only the raw data the requested
  entries need (``Observable.series`` / ``Observable.frames``);
* ``spvmpi analyze`` (:mod:`spvmpi.analysis.pipeline`) calls ``compute`` for every entry whose raw
  data a task file holds, and summarises each output across replicas with ``summary``;
* the analysis summary and the reports list the summarised outputs under these names.

``compute`` is a callable, or a ``"module:function"`` string resolved on first use (so this
module imports neither the analysis nor NumPy). It receives a
:class:`spvmpi.analysis.measure.TaskData` and returns ``{output name: value}``, where a value is
an :class:`spvmpi.analysis.stats.Estimate` (a scalar with error and effective sample count;
names declared in ``outputs``, default the observable's own name), a lag curve
(:class:`spvmpi.analysis.motion.LagCurve`, names declared in ``curves``) or the displacement-map
record ``maps``; an undeclared output is an error. ``summary``
is ``"replicas"`` (:func:`spvmpi.analysis.stats.combine_replicas` for scalars, the replica mean on
common lags for curves, the sum for maps) or a callable taking the list of per-replica
Estimates of one output and returning one Estimate.

Units: length √A0, time 1/(μ K_A A0), energy K_A A0².
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable, Optional, Union

FRAME_FIELDS = ("positions", "theta")

_M = "spvmpi.analysis.measure:"


@dataclass(frozen=True)
class Observable:
    """One observable: name, units, meaning, the raw data it needs, how it is computed and
    summarised (see the module docstring)."""

    name: str
    units: str
    description: str
    series: tuple[str, ...] = ()  # engine series names
    frames: tuple[str, ...] = ()  # subset of FRAME_FIELDS
    compute: Union[str, Callable, None] = None
    summary: Union[str, Callable] = "replicas"
    outputs: Optional[tuple[str, ...]] = None  # scalar outputs; None: just (name,)
    curves: tuple[str, ...] = ()  # lag-curve outputs
    #: computed only for tasks whose job asked for it by name (its raw data also serves other
    #: observables, so having the data does not mean the job wanted this one)
    on_request: bool = False

    @property
    def scalars(self) -> tuple[str, ...]:
        """Names of the scalar outputs compute returns (each summarised as ``<name>``,
        ``<name>_err``, ``<name>_neff`` per state point)."""
        return (self.name,) if self.outputs is None else self.outputs

    def compute_fn(self) -> Callable | None:
        """The compute callable (a ``"module:function"`` string is imported here)."""
        if self.compute is None or callable(self.compute):
            return self.compute
        module, _, fn = self.compute.partition(":")
        return getattr(importlib.import_module(module), fn)


def _entries(*obs: Observable) -> dict[str, Observable]:
    return {o.name: o for o in obs}


#: Registered observables, in report order.
OBSERVABLES: dict[str, Observable] = _entries(
    Observable("phi", "1", "time-averaged Vicsek order parameter ⟨φ⟩", series=("phi",),
               compute=_M + "phi"),
    Observable("chi_phi", "1", "order-parameter susceptibility N(⟨φ²⟩ − ⟨φ⟩²)", series=("phi",),
               compute=_M + "chi_phi", outputs=("chi", "chi_noN")),
    Observable("q", "1", "time-averaged mean shape index ⟨P/√A⟩", series=("q",),
               compute=_M + "q"),
    Observable("energy", "K_A A0²", "time-averaged tissue energy", series=("energy",),
               compute=_M + "energy"),
    Observable("speed", "√A0 μ K_A A0", "time-averaged mean cell speed", series=("speed",),
               compute=_M + "speed"),
    Observable("msd", "A0", "mean-square displacement in the centre-of-mass frame, against lag",
               frames=("positions",), compute=_M + "msd", outputs=("msd_plateau",), curves=("msd",)),
    Observable("d_self", "1", "self-diffusivity D_s/D_0 from the long-lag MSD slope",
               frames=("positions",), compute=_M + "d_self"),
    Observable("mss_nn", "A0", "mean-square separation of initial nearest neighbours",
               frames=("positions",), compute=_M + "mss_nn",
               outputs=("tau_cage", "tau_cage_star", "inv_tau_cage"), curves=("mss_nn",)),
    Observable("melting", "1", "neighbour-relative melting D_nn (MSS_nn slope/8D_0) and D_self's "
               "aging (first vs second half) and fit-window checks", frames=("positions",),
               compute=_M + "melting", outputs=("d_nn", "d_self_first_half", "d_self_second_half",
                                                 "d_self_aging_z", "d_self_early_window")),
    Observable("overlap", "1", "self-overlap Q(t) and its relaxation time", frames=("positions",),
               compute=_M + "overlap", outputs=("tau_Q",), curves=("Q",)),
    Observable("alpha2", "1", "non-Gaussian parameter of the angular displacements",
               frames=("theta",), compute=_M + "alpha2", outputs=(), curves=("alpha2",)),
    Observable("chi4", "1", "dynamical susceptibility χ4(t) of the overlap", frames=("positions",),
               compute=_M + "chi4", outputs=(), curves=("chi4",)),
    Observable("displacement_map", "√A0", "time-averaged displacement field maps",
               frames=("positions",), compute=_M + "displacement_map", outputs=()),
    Observable("msd_theta", "rad²", "mean-square angular displacement of the polarity",
               frames=("theta",), compute=_M + "msd_theta", outputs=(), curves=("msd_theta",)),
    Observable("binder_phi", "1", "moments ⟨φ²⟩, ⟨φ⁴⟩ and Binder cumulant U_φ = 1 − ⟨φ⁴⟩/(3⟨φ²⟩²)",
               series=("phi",), compute=_M + "binder_phi", outputs=("phi2", "phi4", "binder_phi"),
               on_request=True),
    Observable("polarisation", "1", "polarisation P = |Σ n_i|/N (= |v_cm|/v0): ⟨P⟩, ⟨P²⟩, ⟨P⁴⟩, "
               "χ_P = N(⟨P²⟩ − ⟨P⟩²), U_P = 1 − ⟨P⁴⟩/(3⟨P²⟩²)", series=("polarisation",),
               compute=_M + "polarisation", outputs=("P", "P2", "P4", "chi_P", "binder_P")),
    Observable("mean_square_speed", "A0 (μ K_A A0)²", "time-averaged mean-square cell speed ⟨|v|²⟩",
               series=("speed_sq",), compute=_M + "mean_square_speed"),
)


def register(obs: Observable) -> None:
    """Add an observable (for extensions and tests); its name must be new."""
    from spvmpi.engine.series import SERIES

    if obs.name in OBSERVABLES:
        raise ValueError(f"observable {obs.name!r} is already registered")
    unknown = [s for s in obs.series if s not in SERIES] + [f for f in obs.frames if f not in FRAME_FIELDS]
    if unknown:
        raise ValueError(f"observable {obs.name!r} needs unknown raw data {unknown}")
    if obs.compute is None:
        raise ValueError(f"observable {obs.name!r} has no compute function")
    OBSERVABLES[obs.name] = obs


def scalar_names() -> tuple[str, ...]:
    """Every scalar output of the registered observables, in registry order."""
    return tuple(k for o in OBSERVABLES.values() for k in o.scalars)


def curve_names() -> tuple[str, ...]:
    """Every lag-curve output of the registered observables, in registry order."""
    return tuple(k for o in OBSERVABLES.values() for k in o.curves)


def unregister(name: str) -> None:
    """Remove an observable added by :func:`register` (tests)."""
    OBSERVABLES.pop(name, None)
