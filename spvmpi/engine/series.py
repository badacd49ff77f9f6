"""The per-step series the engine can record, in recorder order (no Numba here).

Units: length √A0, time 1/(μ K_A A0), energy K_A A0².
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Series:
    """One scalar the step loop records every ``series_every`` steps."""

    name: str
    units: str
    description: str


#: Recorded series; their order is the column order of the recorder array in the Numba loop.
SERIES: dict[str, Series] = {
    s.name: s for s in (
        Series("phi", "1", "instantaneous Vicsek order parameter |Σ_i v_i/|v_i|| / N"),
        Series("q", "1", "mean shape index ⟨P_i/√A_i⟩ over cells"),
        Series("energy", "K_A A0²", "total tissue energy Σ K_A(A−A0)² + K_P(P−P0)² (Eq. 1, no ½)"),
        Series("speed", "√A0 μ K_A A0", "mean cell speed ⟨|v_i|⟩"),
        Series("speed_sq", "(√A0 μ K_A A0)²", "mean-square cell speed ⟨|v_i|²⟩"),
        Series("polarisation", "1", "polarisation P = |Σ_i n_i| / N of the polarities "
               "n_i = (cos θ_i, sin θ_i) (Eq. 3); equals |v_cm|/v0 because the forces sum to zero"),
    )
}


def names() -> tuple[str, ...]:
    """Series names in recorder order."""
    return tuple(SERIES)
