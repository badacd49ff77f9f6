"""``spvmpi stability``: the engine on stiff, degenerate and extreme cases.

Every case either runs with all its invariants holding or is refused with a clear message
(a ``ValueError`` from the constructor or a :class:`spvmpi.engine.tissue.SimulationError` from
``Tissue.advance``). It must never produce non-finite values silently. Units: length √A0,
time 1/(μ K_A A0) (at K_A = 1); at K_A = 100 the area relaxation is 100 times faster, so an
explicit step needs dt ~100 times smaller.

Invariants checked after every run that was not refused (tolerances are module constants):

- finite positions, polarities and energy;
- Σ_i A_i = L²  (|ΣA − L²| ≤ AREA_RTOL · L²);
- Σ_i F_i = 0   (|ΣF| ≤ FORCE_RTOL · N · max(1, max_i |F_i|)), Newton's third law of −∇E;
- a valid periodic Delaunay triangulation, ``count_non_delaunay(...) == 0``;
- for v0 = 0 (so D_r cannot move anything) energy non-increasing at every step:
  E_{k+1} − E_k ≤ ENERGY_RTOL · max(E_0, 1) (the exact gradient flow has dE/dt = −μ|∇E|² ≤ 0;
  a stable explicit step keeps it);
- where stated (lattices at rest), the largest displacement ≤ REST_TOL.

Each row reports the engine counters (flips, topological sub-steps, rebuilds, split steps) and
the wall time. Extra per-case diagnostics (e.g. the alignment ⟨cos(θ − φ)⟩) are listed as notes.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from spvmpi import ModelParams, Tissue
from spvmpi.engine import schemes as _schemes
from spvmpi.engine.params import STIFFNESS_LIMITS, stiffness_numbers
from spvmpi.engine.tessellation import count_non_delaunay
from spvmpi.engine.tissue import SimulationError

AREA_RTOL = 1e-9
FORCE_RTOL = 1e-9
ENERGY_RTOL = 1e-10
REST_TOL = 1e-9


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


def _note_text(values: dict) -> str:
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
    C = []
    for s in _schemes.names():
        C.append(Case(f"J·dt = 10 ({s})", lambda: (_random(100, 2), _p(J=1000.0)),
                      "J = 1000, dt = 0.01, p0 = 3.8, N = 100", 300, scheme=s, note=_alignment_note))
    return C


def _stiffness_cases() -> list[Case]:
    """Stiff areas and perimeters at v0 = 0, around the guard's limits."""
    C = []
    for dt in (0.01, 0.005, 0.003, 0.001, 0.0003):
        C.append(Case(f"K_A = 100, v0 = 0, dt = {dt:g}",
                      lambda: (_random(100, 5), _p(KA=100.0, v0=0.0, Dr=0.0)),
                      f"K_A = 100, K_P = 1, p0 = 3.8, v0 = 0, D_r = 0, N = 100, μK_A A0 dt = {100 * dt:g}",
                      int(round(0.3 / dt)) if dt >= 0.001 else 1000, dt=dt,
                      expect="refuse" if dt >= 0.005 else "pass", fast=dt >= 0.001))
    C.append(Case("K_A = 100, v0 = 0, dt = 0.01, guard off",
                  lambda: (_random(100, 5), _p(KA=100.0, v0=0.0, Dr=0.0)),
                  "as above with check_stiffness=False: what the guard prevents", 30, dt=0.01,
                  expect="unstable", check_stiffness=False))
    for dt in (0.002, 0.0005):
        C.append(Case(f"K_P = 100, v0 = 0, dt = {dt:g}",
                      lambda: (_random(100, 5), _p(KP=100.0, v0=0.0, Dr=0.0)),
                      f"K_A = 1, K_P = 100, p0 = 3.8, v0 = 0, D_r = 0, N = 100, μK_P dt = {100 * dt:g}",
                      int(round(1.0 / dt)), dt=dt, expect="refuse" if dt >= 0.001 else "pass",
                      fast=dt >= 0.001))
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
    C = []
    C.append(Case("hexagonal lattice at rest", lambda: (_lattice_tissue(hexagonal_lattice), _p(p0=3.6, v0=0.0, Dr=0.0)),
                  "26×30 Bravais (strain 0.07 %), N = 780, p0 = 3.6, v0 = 0, D_r = 0", 500, at_rest=True))
    C.append(Case("square lattice, v0 = 0", lambda: (_lattice_tissue(square_lattice), _p(v0=0.0, Dr=0.0)),
                  "20×20, N = 400, p0 = 3.8, v0 = 0, D_r = 0", 500, at_rest=True))
    C.append(Case("square lattice, v0 = 1", lambda: (_lattice_tissue(square_lattice), _p()),
                  "20×20, N = 400, p0 = 3.8, J = 1, v0 = 1", 500))
    C.append(Case("near-collinear row", lambda: (_near_collinear(), _p()),
                  "10 centres on a line ±1e-12, N = 100, p0 = 3.8", 1000))
    C.append(Case("near-coincident pair (1e-4)", lambda: (_near_coincident(1e-4), _p()),
                  "two centres 1e-4 apart, N = 100", 500))
    C.append(Case("near-coincident pair (1e-8)", lambda: (_near_coincident(1e-8), _p()),
                  "two centres 1e-8 apart, N = 100", 500, expect="refuse"))
    C.append(Case("coincident pair", lambda: (_near_coincident(0.0), _p()),
                  "two identical centres, N = 100", 10, expect="refuse"))
    C.append(Case("free particles, heun, dt = 0.4",
                  lambda: (Tissue.random(256, seed=2018 + 10 + 1000), _p(KA=0.0, KP=0.0)),
                  "K_A = K_P = 0, N = 256, v0 = 1 (cells cross within a step; looped for ever "
                  "before engine fix 1cd30bc)", 10, dt=0.4, scheme="heun", seed=2028))
    return C


def _huge_dt_cases() -> list[Case]:
    """Huge time steps, with and without the stiffness guard."""
    C = []
    C.append(Case("dt = 2 (moves 2 √A0)", lambda: (_random(100, 14), _p()),
                  "dt = 2, v0 = 1, N = 100: refused up front by the stiffness guard", 20,
                  dt=2.0, expect="refuse"))
    C.append(Case("dt = 2, guard off (sub-steps)", lambda: (_random(100, 14), _p()),
                  "dt = 2, v0 = 1, N = 100, check_stiffness=False (split_displacement 0.5)", 20,
                  dt=2.0, check_stiffness=False))
    C.append(Case("dt = 10, guard off (sub-steps)", lambda: (_random(100, 14), _p()),
                  "dt = 10, v0 = 1, N = 100, check_stiffness=False", 5, dt=10.0,
                  check_stiffness=False))
    C.append(Case("dt = 100, guard off", lambda: (_random(100, 14), _p()),
                  "dt = 100, v0 = 1, N = 100, check_stiffness=False", 5, dt=100.0,
                  expect="refuse", check_stiffness=False))
    C.append(Case("dt = 1000, guard off (> 1024 sub-steps)", lambda: (_random(100, 14), _p()),
                  "dt = 1000, v0 = 1, N = 100, check_stiffness=False", 5, dt=1000.0,
                  expect="refuse", check_stiffness=False))
    return C


def cases() -> list[Case]:
    """All stability cases, in table order."""
    return (_alignment_cases() + _stiffness_cases() + _parameter_cases() + _geometry_cases()
            + _huge_dt_cases())


# ======================================================================================
# reading the table: the method in fixed words, every result computed from the run
# ======================================================================================
def _matching(results, *prefixes) -> list:
    return [r for r in results if r.case.name.startswith(prefixes)]


def _stiffness(r) -> str:
    """μ K_A A0 dt and μ K_P dt of a case that was built."""
    if r.params is None:
        return ""
    p = r.params
    st = stiffness_numbers(p.mu, p.KA, p.KP, p.A0, r.case.dt)
    return f"μ K_A A0 dt = {st['KA']:.3g}, μ K_P dt = {st['KP']:.3g}: "


def _verdict(r) -> str:
    """What happened to one case, in a few words with its measured values."""
    if r.outcome == "refused":
        return "refused" + (" by the constructor" if r.message.startswith("constructor") else
                            f" ({r.message.split(':', 1)[0]})")
    if r.outcome == "FAILED":
        return "ran, " + r.message + (f" (largest energy rise {r.invariants['E non-increasing'][1]:.2g})"
                                      if "E non-increasing" in r.message else "")
    parts = ["every invariant held"]
    if "E non-increasing" in r.invariants:
        parts.append(f"energy non-increasing (largest step change {r.invariants['E non-increasing'][1]:.2g})")
    if "at rest" in r.invariants:
        parts.append(f"max displacement {r.invariants['at rest'][1]:.2g}")
    if r.counters.get("split_steps"):
        parts.append(f"{r.counters['split_steps']} split steps")
    if r.note_values:
        parts.append(r.notes)
    return ", ".join(parts)


def _this_run(results, *prefixes, stiffness=False) -> str:
    rows = _matching(results, *prefixes)
    if not rows:
        return " (No such case in this run.)"
    return " In this run: " + "; ".join(
        f"{r.case.name}: {_stiffness(r) if stiffness else ''}{_verdict(r)}" for r in rows) + "."


_READING = (
    ("J·dt = 10", "**J·dt = 10.** Alignment only changes θ, so the geometric invariants cannot see "
     "it. The misbehaviour of explicit Euler is in the polarity: each step it moves θ by up to "
     "J·dt rad (the map ψ → ψ − J dt sin ψ overshoots for J·dt > 1 and is unstable for J·dt > 2), "
     "so θ jumps around and its angular diffusion D_θ = ⟨Δθ²⟩/(2t) grows far beyond that of "
     "`exact_align`, which relaxes ψ exactly at frozen φ (tests/unit/test_stability.py checks both "
     "and that exact_align's D_θ converges with dt). Heun's trapezoidal alignment has amplification "
     "1 − h + h²/2 (h = J dt times the alignment gain), which exceeds 1 for h > 2. In a tissue the "
     "effective gain is J(1 − ∂φ/∂θ) < J, because φ follows θ through v = v0 n + μF; a "
     "misalignment at the end of a step is therefore not a reliable symptom, the jumps of θ are. "
     "Use `exact_align` whenever J·dt is not small (see docs/ACCURACY.md).", False),
    ("K_A = 100, v0 = 0", "**Stiff areas, K_A = 100.** Explicit Euler on a gradient flow is stable "
     "only while dt times the largest curvature of the energy is below 2; beyond it a run stays "
     "finite, because the split steps bound every displacement, and the geometry stays valid, but "
     "the energy rises step after step: silent garbage that only the energy check exposes (the row "
     "'guard off' is run to show it).", True),
    ("K_P = 100", "**Stiff perimeters, K_P = 100.** The perimeter Hessian grows like K_P/ℓ_min with "
     "the shortest Voronoi edge ℓ_min, so no dt is safe for every configuration. "
     "`Tissue.advance` therefore refuses up front any dt with μ K_A A0 dt > "
     f"{STIFFNESS_LIMITS['KA']:g} or μ K_P dt > {STIFFNESS_LIMITS['KP']:g} "
     "(`spvmpi.engine.params.STIFFNESS_LIMITS`), naming the product and the largest dt allowed; "
     "`check_stiffness=False` lifts the guard for experiments. The bounds are margins set from "
     "runs like these, not a proof: a very short Voronoi edge can still destabilise a step below "
     "them, which the energy trace at v0 = 0 would show.", True),
    ("hexagonal", "**Hexagonal lattice.** A square periodic box cannot hold an exactly regular "
     "triangular lattice (the row ratio would have to be 2/√3, irrational), and a rotated one "
     "cannot fit either (a triangular lattice has no lattice vector perpendicular to another of the "
     "same length). `hexagonal_lattice()` uses the Bravais lattice spanned by (L/26, 0) and "
     "(L/52, L/30), N = 780, strain 0.07 %: every cell is a centre of inversion symmetry, so every "
     "force vanishes up to roundoff and the lattice must stay at rest.", False),
    ("square lattice", "**Square lattice.** Every Delaunay quadrilateral is co-circular: the "
     "tolerance of the in-circle test keeps the tie-broken triangulation from flipping back and "
     "forth, and the force at a co-circular quad is the mean over its two diagonals, so by symmetry "
     "every force vanishes and with v0 = 0 the lattice must stay at rest (an equilibrium, though at "
     "p0 = 3.8 < 4 not the ground state); with v0 = 1 it moves and rearranges.", False),
    (("near-coincident", "coincident pair"), "**Near-coincident centres.** The force between two centres a distance d "
     "apart grows like 1/d. A step that would move a cell further than split_displacement = "
     "0.5 √A0 is split into Euler sub-steps (counted in split_steps); one that would need more "
     "than 1024 of them is refused by `Tissue.advance` with a SimulationError. Centres closer "
     "than 1e-9 L/√N are refused by the constructor.", False),
    ("dt = ", "**Huge dt.** With the paper's stiffness the guard refuses a large dt up front, with "
     "the largest dt allowed in the message. With the guard off, a large dt is integrated as split "
     "steps (each step cut into 2^k Euler sub-steps of ≤ split_displacement, forces re-evaluated, "
     "θ held), and the engine says so in `split_steps`; a step that would need more than 1024 "
     "sub-steps is refused with the message shown.", False),
)


def findings(results) -> list[str]:
    """'Reading the table': for each group of cases, the method (fixed words) followed by what
    happened to its cases in this run (computed)."""
    L = ["## Reading the table\n"]
    for prefix, text, stiff in _READING:
        prefixes = prefix if isinstance(prefix, tuple) else (prefix,)
        L.append(f"- {text}{_this_run(results, *prefixes, stiffness=stiff)}")
    return L + [""]


# ======================================================================================
# running and checking
# ======================================================================================
def check_invariants(t: Tissue, p: ModelParams) -> dict:
    """The invariants of a tissue state (see the module docstring): name → (ok, value)."""
    xt = t.topology_positions
    out = {}
    out["finite"] = (bool(np.all(np.isfinite(xt)) and np.all(np.isfinite(t.theta))), None)
    if not out["finite"][0]:
        return out
    A = t.areas()
    L2 = t.box_size ** 2
    err_a = abs(float(A.sum()) - L2) / L2
    out["ΣA=L²"] = (err_a <= AREA_RTOL and bool(np.all(A > 0)), err_a)
    F = t.forces(p)
    fs = float(np.linalg.norm(F.sum(axis=0)))
    scale = t.n_cells * max(1.0, float(np.abs(F).max()))
    out["ΣF=0"] = (bool(np.isfinite(fs)) and fs <= FORCE_RTOL * scale, fs)
    topo = t.topology
    bad = int(count_non_delaunay(xt, t.box_size, topo.tri, topo.sh, topo.nbr, topo.opp))
    out["Delaunay"] = (bad == 0, bad)
    e = t.energy(p)
    out["E finite"] = (bool(np.isfinite(e)), e)
    return out


@dataclass
class Result:
    case: Case
    outcome: str  # "passed" | "refused" | "FAILED"
    message: str
    invariants: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)
    wall: float = 0.0
    note_values: dict = field(default_factory=dict)
    params: ModelParams | None = None

    @property
    def notes(self) -> str:
        return _note_text(self.note_values)

    @property
    def as_expected(self) -> bool:
        want = {"pass": "passed", "refuse": "refused", "unstable": "FAILED"}[self.case.expect]
        return self.outcome == want


def _advance_kwargs(case: Case) -> dict:
    kw = {} if case.check_stiffness else {"check_stiffness": False}
    if case.split_displacement is not None:
        kw["split_displacement"] = case.split_displacement
    return kw


def _run_checks(case, tissue, p, rec, start) -> dict:
    """Invariants after the run, plus the energy trace (v0 = 0) and the rest check."""
    x_start, e_start = start
    inv = check_invariants(tissue, p)
    if p.v0 == 0.0 and inv["finite"][0]:
        e = np.append(rec["energy"], tissue.energy(p))
        rise = float(np.max(np.diff(e))) if len(e) > 1 else 0.0
        tol = ENERGY_RTOL * max(e[0], 1.0)
        inv["E non-increasing"] = (bool(np.all(np.isfinite(e))) and rise <= tol, rise)
        inv["E: start → end"] = (True, f"{e_start:.4g} → {e[-1]:.4g}")
    if case.at_rest and inv["finite"][0]:
        dmax = float(np.max(np.linalg.norm(tissue.unwrapped_positions - x_start, axis=1)))
        inv["at rest"] = (dmax <= REST_TOL, dmax)
    return inv


def run_case(case: Case) -> Result:
    """Run one case; never raises for engine refusals (they become the outcome)."""
    t0 = time.perf_counter()
    try:
        tissue, p = case.build()
    except ValueError as exc:
        return Result(case, "refused", f"constructor: {exc}", wall=time.perf_counter() - t0)
    start = (tissue.unwrapped_positions, tissue.energy(p))
    theta_start = tissue.theta
    try:
        rec = tissue.advance(p, case.steps, dt=case.dt, seed=case.seed, scheme=case.scheme,
                             series_every=1 if p.v0 == 0.0 else 0, series=("energy",),
                             **_advance_kwargs(case))
    except (SimulationError, ValueError) as exc:
        return Result(case, "refused", f"{type(exc).__name__}: {exc}", counters=dict(tissue.counters),
                      wall=time.perf_counter() - t0, params=p)
    wall = time.perf_counter() - t0
    inv = _run_checks(case, tissue, p, rec, start)
    failed = [k for k, v in inv.items() if not v[0]]
    notes = case.note(tissue, p, theta_start, case.steps * case.dt) if case.note and inv["finite"][0] else {}
    return Result(case, "FAILED" if failed else "passed", "violated: " + ", ".join(failed) if failed else "",
                  invariants=inv, counters=dict(tissue.counters), wall=wall, note_values=notes, params=p)


def _inv_text(inv: dict) -> str:
    parts = []
    for k, (ok, val) in inv.items():
        if k in ("finite", "E finite"):
            continue
        if k.startswith("E:"):
            parts.append(f"{k} {val}")
            continue
        mark = "✓" if ok else "✗"
        if isinstance(val, float):
            parts.append(f"{k} {mark} ({val:.1e})")
        elif val is None or isinstance(val, (int, np.integer)):
            parts.append(f"{k} {mark}")
        else:
            parts.append(f"{k} {mark} ({val})")
    return "; ".join(parts)


def table(results: list[Result]) -> list[str]:
    L = ["| case | parameters | scheme, dt × steps | outcome | invariants | flips / substeps / rebuilds / split_steps | wall (s) | notes |",
         "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        c = r.case
        cnt = r.counters
        cs = (f"{cnt.get('flips', 0)} / {cnt.get('substeps', 0)} / {cnt.get('rebuilds', 0)} / "
              f"{cnt.get('split_steps', 0)}") if cnt else "—"
        if r.outcome == "refused":
            out = f"refused: {r.message}".replace("|", "\\|")
        elif r.outcome == "passed":
            out = "passed"
        else:
            out = f"**FAILED** ({r.message})"
        if not r.as_expected:
            out += f" (UNEXPECTED: the case expects {c.expect})"
        elif c.expect == "unstable":
            out += " — known limitation, detected by the suite"
        L.append(f"| {c.name} | {c.params_text} | {c.scheme}, {c.dt:g} × {c.steps} | {out} | "
                 f"{_inv_text(r.invariants) or '—'} | {cs} | {r.wall:.2f} | {r.notes} |")
    return L


def write_report(results, path: Path, command: str, runtime: float):
    from spvmpi.version import __version__

    L = ["# Stability suite\n",
         f"Produced by `{command}` (spvmpi {__version__}, total {runtime:.0f} s, load average "
         f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; the machine is shared, so wall times "
         "are indicative). Module: `spvmpi/studies/stability.py`. Units: length √A0, "
         "time 1/(μ K_A A0) at K_A = 1.\n",
         "Invariants checked after each run that was not refused: finite state; "
         f"|ΣA − L²| ≤ {AREA_RTOL:g}·L²; |ΣF| ≤ {FORCE_RTOL:g}·N·max(1, max|F|); "
         "`count_non_delaunay == 0`; for v0 = 0 energy non-increasing at every step, "
         f"E_(k+1) − E_k ≤ {ENERGY_RTOL:g}·max(E_0, 1) (value shown: largest rise); for lattices at "
         f"rest max displacement ≤ {REST_TOL:g}. A refused case is refused by the engine "
         "(ValueError from the constructor, SimulationError from `Tissue.advance`) with the "
         "message shown.\n"]
    L.extend(table(results))
    L.append("")
    L.extend(findings(results))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(L) + "\n")


def main(argv=None) -> int:
    """``spvmpi stability [--quick] [--out FILE]``: run the cases, print and write the table."""
    ap = argparse.ArgumentParser(prog="spvmpi stability", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="only the fast subset")
    ap.add_argument("--out", default="STABILITY.md", help="Markdown file (default STABILITY.md in "
                    "the current directory; '-' to skip writing)")
    ap.add_argument("--case", action="append", default=None, help="run only cases whose name contains this")
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--"]:  # `spvmpi <cmd> -- --opt`: the CLI passes the separator through
        argv = argv[1:]
    a = ap.parse_args(argv)
    sel = [c for c in cases() if (c.fast or not a.quick)]
    if a.case:
        sel = [c for c in sel if any(k in c.name for k in a.case)]
    from spvmpi.studies.accuracy import warm_up

    t0 = time.perf_counter()
    warm_up()  # compile once, so that the first case's wall time is not the JIT's
    print(f"[stability] engine kernels compiled/loaded: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    t0 = time.perf_counter()
    results = []
    for c in sel:
        r = run_case(c)
        results.append(r)
        print(f"[stability] {c.name}: {r.outcome} {r.message} ({r.wall:.2f} s)", file=sys.stderr, flush=True)
    runtime = time.perf_counter() - t0
    print("\n".join(table(results)))
    if a.out != "-":
        out = Path(a.out)
        cmd = "spvmpi stability" + (" --quick" if a.quick else "")
        write_report(results, out, cmd, runtime)
        print(f"wrote {out}")
    bad = [r for r in results if not r.as_expected]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
