"""The cases of the stability suite (``spvmpi stability``, :mod:`spvmpi.studies.stability`):
stiff, degenerate and extreme configurations and parameters, each with what the engine must do
(run with every invariant holding, or refuse) and, for a group of cases, the words that say how
to read its rows (:class:`Reading`). Units: length √A0, time 1/(μ K_A A0) at K_A = 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from spvmpi import ModelParams, Tissue
from spvmpi.engine import schemes as _schemes
from spvmpi.engine.params import STIFFNESS_LIMITS

__all__ = ["Case", "Reading", "cases", "hexagonal_lattice", "square_lattice", "angular_diffusion",
           "note_text", "NOTE_FORMATS"]


# ======================================================================================
# initial configurations
# ======================================================================================
def hexagonal_lattice(nx: int = 26, ny: int = 30):
    """Triangular lattice (hexagonal cells) of N = nx·ny cells in the square box L = √N.

    A square periodic box holds an exactly regular triangular lattice only if the row
    spacing b = L/ny equals (√3/2)·(L/nx), i.e. ny/nx = 2/√3, which is irrational: no exact
    construction exists. The box is filled instead with the Bravais lattice spanned by
    (L/nx, 0) and (L/(2nx), L/ny) (ny even so that the offset rows close periodically), a
    slightly strained triangular lattice; 30/26 = 1.1538 against 2/√3 = 1.1547 (strain
    0.07 %). Every cell of a Bravais lattice is a centre of inversion symmetry of the whole
    configuration, so F_i = −∂E/∂r_i = 0 exactly (only roundoff, ~1e-15, remains), whatever
    the small strain. Returns (positions, L)."""
    if ny % 2:
        raise ValueError("ny must be even for the offset rows to close periodically")
    n = nx * ny
    L = math.sqrt(n)
    ax, b = L / nx, L / ny
    j, i = np.divmod(np.arange(n), nx)
    x = np.stack([(i + 0.5 * (j % 2) + 0.25) * ax, (j + 0.5) * b], axis=1)
    return x, L


def square_lattice(m: int = 20):
    """m×m square lattice of unit spacing, L = m: every Delaunay quadrilateral is co-circular
    (the most degenerate case; four cells meet at each Voronoi vertex)."""
    j, i = np.divmod(np.arange(m * m), m)
    return np.stack([i + 0.5, j + 0.5], axis=1).astype(float), float(m)


# ======================================================================================
# the cases
# ======================================================================================
@dataclass(frozen=True)
class Reading:
    """How to read a group of cases' rows, in fixed words: the method and what the cases show;
    the report follows it with what happened to them in the run (``stability.findings``).
    ``stiffness``: also give each case's μ K_A A0 dt and μ K_P dt."""

    text: str
    stiffness: bool = False


@dataclass
class Case:
    """One stability case. ``build()`` returns (tissue, params) or raises ValueError (refused
    up front). ``expect`` is "pass" or "refuse" (what the engine must do)."""

    name: str
    build: Callable
    params_text: str
    steps: int
    dt: float = 0.01
    scheme: str = "euler"
    expect: str = "pass"  # "pass", "refuse", or "unstable" (a known violation, detected)
    check_stiffness: bool = True  # False runs past the engine's up-front stiffness guard
    at_rest: bool = False
    split_displacement: float | None = None
    note: Callable | None = None  # (tissue, params, theta_start, duration) -> {name: value}
    fast: bool = True  # part of the quick subset used by the unit tests
    seed: int = 0  # of the run's noise
    reading: Reading | None = None  # how to read this case's row (shared by a group of cases)


def _p(**kw):
    base = dict(p0=3.8, J=1.0, v0=1.0, Dr=0.5)
    base.update(kw)
    return ModelParams(**base)


def _random(n=100, seed=1):
    return Tissue.random(n, seed=seed)


def angular_diffusion(theta_start, theta_end, duration) -> float:
    """D_θ = ⟨(θ_i(t) − θ_i(0))²⟩ / (2 t) over the run (1/time; D_r for J = 0)."""
    d = np.asarray(theta_end) - np.asarray(theta_start)
    return float(np.mean(d * d) / (2.0 * duration))


def _alignment_note(t: Tissue, p: ModelParams, theta_start, duration) -> dict:
    """⟨cos(θ_i − φ_i)⟩ (φ_i the direction of the current velocity) and D_θ: explicit Euler at
    J·dt ≫ 1 overshoots by up to J·dt radians per step, which shows as a polarity that jumps
    around (D_θ far above the converged value) rather than as a misalignment at the end."""
    v = t.velocities(p)
    phi = np.arctan2(v[:, 1], v[:, 0])
    return {"⟨cos(θ−φ)⟩": float(np.mean(np.cos(t.theta - phi))),
            "D_θ": angular_diffusion(theta_start, t.theta, duration)}


#: how each note value is written in the table
NOTE_FORMATS = {"⟨cos(θ−φ)⟩": ".3f", "D_θ": ".3g"}


def note_text(values: dict) -> str:
    return ", ".join(f"{k} = {v:{NOTE_FORMATS.get(k, '.3g')}}" for k, v in values.items())


def _near_collinear(n=100, seed=3, k=10, eps=1e-12):
    """Random tissue with k centres on one straight row (y = L/2), jittered by eps."""
    t = _random(n, seed)
    x = t.positions
    L = t.box_size
    rng = np.random.default_rng(seed)
    x[:k, 0] = (np.arange(k) + 0.5) * L / k
    x[:k, 1] = 0.5 * L + eps * rng.uniform(-1, 1, k)
    return Tissue(x, L, theta=t.theta)


def _near_coincident(d, n=100, seed=4):
    """Random tissue with cell 1 placed at distance d from cell 0."""
    t = _random(n, seed)
    x = t.positions
    x[1] = x[0] + np.array([d, 0.0])
    return Tissue(x, t.box_size, theta=t.theta)


def _lattice_tissue(builder):
    x, L = builder()
    return Tissue(x, L, theta=np.zeros(len(x)))


def _alignment_cases() -> list[Case]:
    """Stiff alignment, J·dt = 10, for every registered scheme."""
    reading = Reading(
        "**J·dt = 10.** Alignment only changes θ, so the geometric invariants cannot see "
        "it. The misbehaviour of explicit Euler is in the polarity: each step it moves θ by up to "
        "J·dt rad (the map ψ → ψ − J dt sin ψ overshoots for J·dt > 1 and is unstable for J·dt > 2), "
        "so θ jumps around and its angular diffusion D_θ = ⟨Δθ²⟩/(2t) grows far beyond that of "
        "`exact_align`, which relaxes ψ exactly at frozen φ (tests/unit/test_stability.py checks both "
        "and that exact_align's D_θ converges with dt). Heun's trapezoidal alignment has amplification "
        "1 − h + h²/2 (h = J dt times the alignment gain), which exceeds 1 for h > 2. In a tissue the "
        "effective gain is J(1 − ∂φ/∂θ) < J, because φ follows θ through v = v0 n + μF; a "
        "misalignment at the end of a step is therefore not a reliable symptom, the jumps of θ are. "
        "Use `exact_align` whenever J·dt is not small (see docs/ACCURACY.md).")
    C = []
    for s in _schemes.names():
        C.append(Case(f"J·dt = 10 ({s})", lambda: (_random(100, 2), _p(J=1000.0)),
                      "J = 1000, dt = 0.01, p0 = 3.8, N = 100", 300, scheme=s, note=_alignment_note,
                      reading=reading))
    return C


def _stiffness_cases() -> list[Case]:
    """Stiff areas and perimeters at v0 = 0, around the guard's limits."""
    area = Reading(
        "**Stiff areas, K_A = 100.** Explicit Euler on a gradient flow is stable "
        "only while dt times the largest curvature of the energy is below 2; beyond it a run stays "
        "finite, because the split steps bound every displacement, and the geometry stays valid, but "
        "the energy rises step after step: silent garbage that only the energy check exposes (the row "
        "'guard off' is run to show it).", stiffness=True)
    perimeter = Reading(
        "**Stiff perimeters, K_P = 100.** The perimeter Hessian grows like K_P/ℓ_min with "
        "the shortest Voronoi edge ℓ_min, so no dt is safe for every configuration. "
        "`Tissue.advance` therefore refuses up front any dt with μ K_A A0 dt > "
        f"{STIFFNESS_LIMITS['KA']:g} or μ K_P dt > {STIFFNESS_LIMITS['KP']:g} "
        "(`spvmpi.engine.params.STIFFNESS_LIMITS`), naming the product and the largest dt allowed; "
        "`check_stiffness=False` lifts the guard for experiments. The bounds are margins set from "
        "runs like these, not a proof: a very short Voronoi edge can still destabilise a step below "
        "them, which the energy trace at v0 = 0 would show.", stiffness=True)
    C = []
    for dt in (0.01, 0.005, 0.003, 0.001, 0.0003):
        C.append(Case(f"K_A = 100, v0 = 0, dt = {dt:g}",
                      lambda: (_random(100, 5), _p(KA=100.0, v0=0.0, Dr=0.0)),
                      f"K_A = 100, K_P = 1, p0 = 3.8, v0 = 0, D_r = 0, N = 100, μK_A A0 dt = {100 * dt:g}",
                      int(round(0.3 / dt)) if dt >= 0.001 else 1000, dt=dt,
                      expect="refuse" if dt >= 0.005 else "pass", fast=dt >= 0.001, reading=area))
    C.append(Case("K_A = 100, v0 = 0, dt = 0.01, guard off",
                  lambda: (_random(100, 5), _p(KA=100.0, v0=0.0, Dr=0.0)),
                  "as above with check_stiffness=False: what the guard prevents", 30, dt=0.01,
                  expect="unstable", check_stiffness=False, reading=area))
    for dt in (0.002, 0.0005):
        C.append(Case(f"K_P = 100, v0 = 0, dt = {dt:g}",
                      lambda: (_random(100, 5), _p(KP=100.0, v0=0.0, Dr=0.0)),
                      f"K_A = 1, K_P = 100, p0 = 3.8, v0 = 0, D_r = 0, N = 100, μK_P dt = {100 * dt:g}",
                      int(round(1.0 / dt)), dt=dt, expect="refuse" if dt >= 0.001 else "pass",
                      fast=dt >= 0.001, reading=perimeter))
    return C


def _parameter_cases() -> list[Case]:
    """Extreme model parameters and sizes."""
    C = []
    C.append(Case("K_A = 100, v0 = 1", lambda: (_random(100, 5), _p(KA=100.0)),
                  "K_A = 100, K_P = 1, p0 = 3.8, J = 1, v0 = 1, dt = 0.001, N = 100", 1000, dt=0.001))
    C.append(Case("p0 = 1", lambda: (_random(100, 6), _p(p0=1.0)), "p0 = 1, J = 1, v0 = 1, N = 100", 1000))
    C.append(Case("p0 = 5.5", lambda: (_random(100, 7), _p(p0=5.5)), "p0 = 5.5, J = 1, v0 = 1, N = 100", 1000))
    C.append(Case("v0 = 0 (relaxation)", lambda: (_random(100, 8), _p(v0=0.0, Dr=0.0)),
                  "v0 = 0, D_r = 0, p0 = 3.8, N = 100", 2000))
    C.append(Case("v0 = 0, D_r = 0.5", lambda: (_random(100, 8), _p(v0=0.0, Dr=0.5)),
                  "v0 = 0, D_r = 0.5, J = 1, p0 = 3.8, N = 100", 1000))
    C.append(Case("v0 = 10", lambda: (_random(100, 9), _p(v0=10.0)), "v0 = 10, J = 1, p0 = 3.8, N = 100", 1000))
    C.append(Case("D_r = 0", lambda: (_random(100, 10), _p(Dr=0.0)), "D_r = 0, J = 1, v0 = 1, N = 100", 1000))
    C.append(Case("D_r = 100", lambda: (_random(100, 11), _p(Dr=100.0)), "D_r = 100, J = 1, v0 = 1, N = 100", 1000))
    C.append(Case("N = 16", lambda: (_random(16, 12), _p()), "N = 16, p0 = 3.8, J = 1, v0 = 1", 2000))
    C.append(Case("N = 10^4", lambda: (_random(10_000, 13), _p()), "N = 10000, p0 = 3.8, J = 1, v0 = 1", 50,
                  fast=False))
    return C


def _geometry_cases() -> list[Case]:
    """Degenerate geometries: lattices, collinear and (near-)coincident centres, crossing cells."""
    hexagonal = Reading(
        "**Hexagonal lattice.** A square periodic box cannot hold an exactly regular "
        "triangular lattice (the row ratio would have to be 2/√3, irrational), and a rotated one "
        "cannot fit either (a triangular lattice has no lattice vector perpendicular to another of the "
        "same length). `hexagonal_lattice()` uses the Bravais lattice spanned by (L/26, 0) and "
        "(L/52, L/30), N = 780, strain 0.07 %: every cell is a centre of inversion symmetry, so every "
        "force vanishes up to roundoff and the lattice must stay at rest.")
    square = Reading(
        "**Square lattice.** Every Delaunay quadrilateral is co-circular: the "
        "tolerance of the in-circle test keeps the tie-broken triangulation from flipping back and "
        "forth, and the force at a co-circular quad is the mean over its two diagonals, so by symmetry "
        "every force vanishes and with v0 = 0 the lattice must stay at rest (an equilibrium, though at "
        "p0 = 3.8 < 4 not the ground state); with v0 = 1 it moves and rearranges.")
    coincident = Reading(
        "**Near-coincident centres.** The force between two centres a distance d "
        "apart grows like 1/d. A step that would move a cell further than split_displacement = "
        "0.5 √A0 is split into Euler sub-steps (counted in split_steps); one that would need more "
        "than 1024 of them is refused by `Tissue.advance` with a SimulationError. Centres closer "
        "than 1e-9 L/√N are refused by the constructor.")
    C = []
    C.append(Case("hexagonal lattice at rest", lambda: (_lattice_tissue(hexagonal_lattice), _p(p0=3.6, v0=0.0, Dr=0.0)),
                  "26×30 Bravais (strain 0.07 %), N = 780, p0 = 3.6, v0 = 0, D_r = 0", 500, at_rest=True,
                  reading=hexagonal))
    C.append(Case("square lattice, v0 = 0", lambda: (_lattice_tissue(square_lattice), _p(v0=0.0, Dr=0.0)),
                  "20×20, N = 400, p0 = 3.8, v0 = 0, D_r = 0", 500, at_rest=True, reading=square))
    C.append(Case("square lattice, v0 = 1", lambda: (_lattice_tissue(square_lattice), _p()),
                  "20×20, N = 400, p0 = 3.8, J = 1, v0 = 1", 500, reading=square))
    C.append(Case("near-collinear row", lambda: (_near_collinear(), _p()),
                  "10 centres on a line ±1e-12, N = 100, p0 = 3.8", 1000))
    C.append(Case("near-coincident pair (1e-4)", lambda: (_near_coincident(1e-4), _p()),
                  "two centres 1e-4 apart, N = 100", 500, reading=coincident))
    C.append(Case("near-coincident pair (1e-8)", lambda: (_near_coincident(1e-8), _p()),
                  "two centres 1e-8 apart, N = 100", 500, expect="refuse", reading=coincident))
    C.append(Case("coincident pair", lambda: (_near_coincident(0.0), _p()),
                  "two identical centres, N = 100", 10, expect="refuse", reading=coincident))
    C.append(Case("free particles, heun, dt = 0.4",
                  lambda: (Tissue.random(256, seed=2018 + 10 + 1000), _p(KA=0.0, KP=0.0)),
                  "K_A = K_P = 0, N = 256, v0 = 1 (cells cross within a step; looped for ever "
                  "before engine fix 1cd30bc)", 10, dt=0.4, scheme="heun", seed=2028))
    return C


def _huge_dt_cases() -> list[Case]:
    """Huge time steps, with and without the stiffness guard."""
    reading = Reading(
        "**Huge dt.** With the paper's stiffness the guard refuses a large dt up front, with "
        "the largest dt allowed in the message. With the guard off, a large dt is integrated as split "
        "steps (each step cut into 2^k Euler sub-steps of ≤ split_displacement, forces re-evaluated, "
        "θ held), and the engine says so in `split_steps`; a step that would need more than 1024 "
        "sub-steps is refused with the message shown.")
    C = []
    C.append(Case("dt = 2 (moves 2 √A0)", lambda: (_random(100, 14), _p()),
                  "dt = 2, v0 = 1, N = 100: refused up front by the stiffness guard", 20,
                  dt=2.0, expect="refuse", reading=reading))
    C.append(Case("dt = 2, guard off (sub-steps)", lambda: (_random(100, 14), _p()),
                  "dt = 2, v0 = 1, N = 100, check_stiffness=False (split_displacement 0.5)", 20,
                  dt=2.0, check_stiffness=False, reading=reading))
    C.append(Case("dt = 10, guard off (sub-steps)", lambda: (_random(100, 14), _p()),
                  "dt = 10, v0 = 1, N = 100, check_stiffness=False", 5, dt=10.0,
                  check_stiffness=False, reading=reading))
    C.append(Case("dt = 100, guard off", lambda: (_random(100, 14), _p()),
                  "dt = 100, v0 = 1, N = 100, check_stiffness=False", 5, dt=100.0,
                  expect="refuse", check_stiffness=False, reading=reading))
    C.append(Case("dt = 1000, guard off (> 1024 sub-steps)", lambda: (_random(100, 14), _p()),
                  "dt = 1000, v0 = 1, N = 100, check_stiffness=False", 5, dt=1000.0,
                  expect="refuse", check_stiffness=False, reading=reading))
    return C


def cases() -> list[Case]:
    """All stability cases, in table order."""
    return (_alignment_cases() + _stiffness_cases() + _parameter_cases() + _geometry_cases()
            + _huge_dt_cases())
