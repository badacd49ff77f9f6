"""Degenerate and extreme inputs build and step without NaN; the paper's protocol (random
initial positions, Euler steps of dt = 0.01) runs."""
import copy

import numpy as np
import pytest

import engine_reference as ref
from engine_invariants import check_invariants
import spvmpi
from spvmpi.engine.tissue import SimulationError
from spvmpi.engine import schemes as _registry

SCHEMES = list(_registry.SCHEMES)  # every registered scheme (spvmpi.engine.schemes)
P = spvmpi.ModelParams(p0=3.8, J=1.0)


def _valid(t, label):
    assert np.all(np.isfinite(t.unwrapped_positions)), label
    check_invariants(t, label, P, compare_fresh=False)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("n_side", [4, 10, 20])
def test_square_lattice_builds_and_steps(scheme, n_side):
    """Every group of four neighbours is co-circular (the most degenerate input)."""
    x, L = ref.square_lattice(n_side)
    t = spvmpi.Tissue(x, L, seed=1)
    _valid(t, "square lattice, fresh")
    t.advance(P, 500, dt=0.01, seed=2, scheme=scheme)
    _valid(t, f"square lattice {n_side}x{n_side} after 500 {scheme} steps")


def test_square_lattice_solid_stays_put_without_activity():
    """No self-propulsion, no noise, p0 = 4 and A0 = 1: the square lattice has E = 0, it is the
    ground state, and nothing may move."""
    x, L = ref.square_lattice(8)
    t = spvmpi.Tissue(x, L, seed=1)
    p = spvmpi.ModelParams(p0=4.0, J=1.0, v0=0.0, Dr=0.0)
    assert t.energy(p) == pytest.approx(0.0, abs=1e-20)
    t.advance(p, 200, dt=0.01)
    assert np.abs(t.positions - x).max() <= 1e-12


@pytest.mark.parametrize("scheme", SCHEMES)
def test_rows_of_collinear_points_build_and_step(scheme):
    """Eight rows of eight exactly collinear centres (random x, y on a lattice of rows): every
    row is a line of 8 collinear points (a classic Qhull failure mode)."""
    rng = np.random.default_rng(3)
    L = 8.0
    x = np.array([(rng.uniform(0, L), j + 0.5) for j in range(8) for _ in range(8)])
    t = spvmpi.Tissue(x, L, seed=1)
    _valid(t, "collinear rows, fresh")
    A, Pm, _, _ = ref.scipy_voronoi_cells(t.positions, L)
    assert np.abs(A - t.areas()).max() <= 1e-10 and np.abs(Pm - t.perimeters()).max() <= 1e-10
    t.advance(P, 500, dt=0.01, seed=2, scheme=scheme)
    _valid(t, f"collinear rows after 500 {scheme} steps")


@pytest.mark.parametrize("line", ["row", "diagonal"])
def test_all_centres_on_one_line(line):
    """All 16 centres exactly collinear (on a row, or on the box diagonal): with its periodic
    images this is still a valid (rectangular-lattice) tessellation of strips of area 1."""
    L = 4.0
    k = np.arange(16) * 0.25
    x = np.stack([k, np.full(16, 2.0)], axis=1) if line == "row" else np.stack([k, k], axis=1)
    t = spvmpi.Tissue(x, L, seed=1)
    _valid(t, f"one {line}, fresh")
    A, Pm, _, _ = ref.scipy_voronoi_cells(t.positions, L)
    assert np.abs(A - t.areas()).max() <= 1e-10 and np.abs(Pm - t.perimeters()).max() <= 1e-10
    t.advance(P, 100, dt=0.01, seed=2)
    _valid(t, f"one {line}, after 100 steps")


@pytest.mark.parametrize("sep", [1e-1, 1e-2])
def test_close_pair_steps(sep):
    """Two centres sep apart in a random tissue (N = 64, unit density): the Voronoi edge between
    them rotates fast when either moves, so the forces are large (~2.5/sep here) and a step of
    dt = 0.01 moves a cell by up to ~0.025/sep cell sizes. The engine promises to follow any
    move with topological sub-steps; the run must go on and stay valid."""
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 8.0, (64, 2))
    x[1] = x[0] + [sep, 0.0]
    t = spvmpi.Tissue(x, 8.0, seed=1)
    _valid(t, f"pair {sep} apart, fresh")
    t.advance(P, 300, dt=0.01, seed=2)
    _valid(t, f"pair {sep} apart, after 300 steps")


@pytest.mark.parametrize("sep", [1e-4, 1e-6, 1e-8])
def test_near_coincident_pair_never_gives_nan(sep):
    """Closer pairs (still above the coincidence threshold 1e-9 L/sqrt(N)): the tissue builds,
    geometry and forces are finite. A step of dt = 0.01 would move a cell ~0.025/sep: the engine
    may integrate it or refuse it with SimulationError; either way nothing may become NaN, a
    refused call must leave a valid tissue, and the same tissue must then advance with a step
    small enough for the forces (dt = 0.05 / max|v|)."""
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 8.0, (64, 2))
    x[1] = x[0] + [sep, 0.0]
    t = spvmpi.Tissue(x, 8.0, seed=1)
    _valid(t, f"pair {sep} apart, fresh")
    try:
        t.advance(P, 100, dt=0.01, seed=2)
    except SimulationError as e:
        assert "dt" in str(e), f"the refusal should say what to change: {e}"
    _valid(t, f"pair {sep} apart, after a 0.01 step (completed or refused)")
    vmax = np.hypot(*t.velocities(P).T).max()
    t.advance(P, 50, dt=0.05 / vmax, seed=3)
    _valid(t, f"pair {sep} apart, after small steps")


@pytest.mark.parametrize("seed", range(6))
def test_random_initial_positions_run_at_paper_dt(seed):
    """The paper starts from random positions and integrates with Euler at dt = 0.01. A
    Poisson point set has close pairs with large forces (a cell can be asked to move more than
    one cell size in the first step); 200 steps of the paper's protocol must run, N = 400."""
    t = spvmpi.Tissue.random(400, seed=seed)
    F = t.forces(P)
    try:
        t.advance(P, 200, dt=0.01, seed=seed)
    except SimulationError as e:
        pytest.fail(f"Tissue.random(400, seed={seed}) (max|F| = {np.abs(F).max():.3g} at step 0) "
                    f"+ 200 Euler steps of dt = 0.01 at p0 = 3.8, J = 1: {e}")
    _valid(t, f"random start seed {seed}")


def test_refused_step_leaves_state_untouched():
    """A refused advance must not have applied a partial step."""
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 8.0, (64, 2))
    x[1] = x[0] + [1e-8, 0.0]
    t = spvmpi.Tissue(x, 8.0, seed=1)
    before = copy.deepcopy(t.state())
    try:
        t.advance(P, 1, dt=0.01, seed=2)
    except SimulationError:
        after = t.state()
        for k in ("x", "img", "theta", "step"):
            assert np.array_equal(before[k], after[k]), f"refused step changed {k}"
    else:
        _valid(t, "integrated a step with |F| ~ 1e8")
