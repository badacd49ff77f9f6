"""The observable registry: one entry per observable a job can ask for (no Numba here).

Each entry says what the observable is, its units, and what raw data it needs: engine series
(:mod:`spvmpi.engine.series`) and/or frame fields. The job spec validates ``observables``
against it, the runner records only what the requested entries need ("leave out what a scene
does not need"), and the analysis computes and summarises by the same names.
Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

from dataclasses import dataclass

FRAME_FIELDS = ("positions", "theta")


@dataclass(frozen=True)
class Observable:
    """One observable: its name, units, meaning and the raw data it needs."""

    name: str
    units: str
    description: str
    series: tuple[str, ...] = ()  # engine series names
    frames: tuple[str, ...] = ()  # subset of FRAME_FIELDS


def _entries(*obs: Observable) -> dict[str, Observable]:
    return {o.name: o for o in obs}


#: Registered observables, in report order.
OBSERVABLES: dict[str, Observable] = _entries(
    Observable("phi", "1", "time-averaged Vicsek order parameter ⟨φ⟩", series=("phi",)),
    Observable("chi_phi", "1", "order-parameter susceptibility N(⟨φ²⟩ − ⟨φ⟩²)", series=("phi",)),
    Observable("q", "1", "time-averaged mean shape index ⟨P/√A⟩", series=("q",)),
    Observable("energy", "K_A A0²", "time-averaged tissue energy", series=("energy",)),
    Observable("speed", "√A0 μ K_A A0", "time-averaged mean cell speed", series=("speed",)),
    Observable("msd", "A0", "mean-square displacement in the centre-of-mass frame, against lag",
               frames=("positions",)),
    Observable("d_self", "1", "self-diffusivity D_s/D_0 from the long-lag MSD slope",
               frames=("positions",)),
    Observable("mss_nn", "A0", "mean-square separation of initial nearest neighbours",
               frames=("positions",)),
    Observable("overlap", "1", "self-overlap Q(t) and its relaxation time", frames=("positions",)),
    Observable("alpha2", "1", "non-Gaussian parameter of the angular displacements",
               frames=("theta",)),
    Observable("chi4", "1", "dynamical susceptibility χ4(t) of the overlap", frames=("positions",)),
    Observable("displacement_map", "√A0", "time-averaged displacement field maps",
               frames=("positions",)),
    Observable("msd_theta", "rad²", "mean-square angular displacement of the polarity",
               frames=("theta",)),
)


def register(obs: Observable) -> None:
    """Add an observable (for extensions and tests); its name must be new."""
    from spvmpi.engine.series import SERIES

    if obs.name in OBSERVABLES:
        raise ValueError(f"observable {obs.name!r} is already registered")
    unknown = [s for s in obs.series if s not in SERIES] + [f for f in obs.frames if f not in FRAME_FIELDS]
    if unknown:
        raise ValueError(f"observable {obs.name!r} needs unknown raw data {unknown}")
    OBSERVABLES[obs.name] = obs
