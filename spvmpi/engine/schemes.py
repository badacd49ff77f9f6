"""The step schemes by name: what each one is and where it is stable (no Numba here).

This is the one list of schemes. The job spec validates ``scheme`` against it, the engine picks
the step function registered under the same name, and the accuracy and stability studies loop
over it. Units: time 1/(μ K_A A0).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Scheme:
    """One time-stepping scheme of Eqs. 2-3 (paper, Model and Methods).

    ``code`` is the integer the Numba kernels receive; ``max_stable_Jdt`` is the largest J·dt at
    which the alignment update is stable (None: stable at any J·dt).
    """

    name: str
    code: int
    summary: str
    force_evaluations: int = 1
    max_stable_Jdt: float | None = None


#: Registered schemes, in the order the studies report them.
SCHEMES: dict[str, Scheme] = {
    s.name: s for s in (
        Scheme("euler", 0, "the paper's Euler-Maruyama scheme", 1, 2.0),
        Scheme("exact_align", 1, "Euler positions, exact relaxation of the alignment term", 1, None),
        Scheme("heun", 2, "stochastic Heun (predictor-corrector) for positions and alignment", 2, 2.0),
    )
}


def names() -> tuple[str, ...]:
    """Names of the registered schemes, in registry order."""
    return tuple(SCHEMES)
