"""Configuration of the accuracy study: the sweep, the schemes it covers and the expected orders.

The schemes are read from the one registry, :data:`spvmpi.engine.schemes.SCHEMES`, when a
configuration is made, so a newly registered scheme is part of every later study.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from spvmpi.engine import schemes as _schemes

#: expected weak order of each engine scheme on each case (None: exact up to roundoff). The
#: tethered particle and the SPV runs test the position update; A1 the alignment update.
EXPECTED_ORDER = {
    "alignment": {"euler": 1.0, "exact_align": None, "heun": 2.0},
    "tethered": {"euler": 1.0, "exact_align": 1.0, "heun": 2.0},
    "spv": {"euler": 1.0, "exact_align": 1.0, "heun": 2.0},
}
#: tolerance on a measured order (used by the tests and stated in the report)
ORDER_TOLERANCE = 0.25
#: SPV observables of part B: (key, label)
OBSERVABLES = (("msd", "MSD(τ)"), ("phi", "φ"), ("q", "q"), ("dself", "D_self"))


def scheme_names() -> tuple[str, ...]:
    """The registered schemes, in registry order (read now, not at import)."""
    return _schemes.names()


def scheme_code(name: str) -> int:
    """Integer the engine's kernels receive for scheme ``name``."""
    return _schemes.SCHEMES[name].code


def engine_kind(name: str) -> str:
    """The first registered scheme with the same kernel code as ``name`` (an alias runs, and is
    expected to behave as, the scheme whose code it shares)."""
    code = scheme_code(name)
    return next(s.name for s in _schemes.SCHEMES.values() if s.code == code)


def expected_order(case: str, name: str):
    """Expected weak order of scheme ``name`` on ``case`` (None: exact; nan: not known)."""
    return EXPECTED_ORDER[case].get(engine_kind(name), float("nan"))


def uses_heun_positions(name: str) -> bool:
    """Whether the scheme moves positions with Heun's predictor-corrector."""
    return engine_kind(name) == "heun"


@dataclass
class Config:
    """The sweep (units: length √A0, time 1/(μ K_A A0)); ``make(quick=True)`` is the small one."""

    quick: bool = False
    jobs: int = 2
    schemes: tuple = field(default_factory=scheme_names)
    # A1
    relax_psi0: float = 2.5
    relax_J: float = 1.0
    relax_t: float = 2.0
    relax_dts: tuple = (0.4, 0.2, 0.1, 0.05, 0.025, 0.0125)
    # A2
    teth_paths: int = 30000
    teth_t: float = 4.0
    teth_a: float = 1.0
    teth_dts: tuple = (0.4, 0.2, 0.1, 0.05)
    teth_fine_factor: int = 16
    # A3
    free_cells: int = 256
    free_replicas: int = 16
    free_t: float = 4.0
    free_dts: tuple = (0.4, 0.2, 0.1, 0.05)
    # B
    spv_cells: int = 64
    spv_cases: tuple = (("liquid", 3.8, 1.0), ("flocking", 3.8, 8.0))
    spv_dts: tuple = (0.01, 0.02, 0.04, 0.08)
    spv_replicas: int = 12
    spv_t_eq: float = 50.0
    spv_t_prod: float = 800.0
    series_dt: float = 0.08
    frame_dt: float = 0.32
    msd_lag: float = 1.28
    dself_lags: tuple = (6.4, 25.6)
    seed: int = 2018

    @classmethod
    def make(cls, quick=False, jobs=2):
        if not quick:
            return cls(jobs=jobs)
        return cls(quick=True, jobs=jobs, teth_paths=20000, free_replicas=4,
                   spv_cases=(("liquid", 3.8, 1.0),), spv_dts=(0.02, 0.04, 0.08),
                   spv_replicas=2, spv_t_eq=20.0, spv_t_prod=60.0, dself_lags=(3.2, 12.8))
