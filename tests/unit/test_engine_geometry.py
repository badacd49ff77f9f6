"""Geometric invariants of the tessellation and the regular-polygon shape indices."""
import math

import numpy as np
import pytest

import engine_reference as ref
import spvmpi
from spvmpi.engine.schemes import SCHEMES
from engine_invariants import canonical_triangles, check_invariants
from spvmpi.engine import delaunay, substeps, tessellation
from spvmpi.engine.flips import flip_flagged
from spvmpi.engine.geometry import regular_polygon_shape_index


@pytest.mark.parametrize("n,seed", [(16, 1), (100, 2), (900, 3)])
def test_invariants_fresh(n, seed):
    check_invariants(spvmpi.Tissue.random(n, seed=seed), f"fresh N={n}")


@pytest.mark.parametrize("scheme", list(SCHEMES))  # every registered scheme
def test_invariants_after_liquid_run(scheme):
    """1500 steps of a liquid (p0 = 3.8, J = 1), crossing the periodic re-wrap at step 1024.
    Prepared by 200 gradient-flow steps of dt = 1e-3 from random points."""
    t = spvmpi.Tissue.random(100, seed=7)
    t.advance(spvmpi.ModelParams(p0=3.8, v0=0.0, Dr=0.0), 200, dt=1e-3)
    p = spvmpi.ModelParams(p0=3.8, J=1.0)
    t.advance(p, 1500, dt=0.01, seed=8, scheme=scheme)
    assert t.counters["flips"] > 0, "a liquid must rearrange"
    check_invariants(t, f"liquid N=100 after 1500 {scheme} steps", p)
    # moved a lot: the unwrapped trajectory left the box for some cells
    assert np.abs(t.unwrapped_positions - t.positions).max() > 0


def test_regular_polygon_shape_index_values():
    """2 sqrt(n tan(pi/n)) (elementary geometry: a regular n-gon of unit area has perimeter
    2 sqrt(n tan(pi/n))): hexagon 3.7224, pentagon 3.8119, square 4."""
    assert regular_polygon_shape_index(4) == pytest.approx(4.0, abs=1e-12)
    assert regular_polygon_shape_index(5) == pytest.approx(3.8119, abs=5e-5)
    assert regular_polygon_shape_index(6) == pytest.approx(3.7224, abs=5e-5)
    # the hexagon from the lattice formula at the equilateral spacing b = a sqrt(3)/2
    _, _, q = ref.centred_rectangular_cell(1.0, math.sqrt(3) / 2)
    assert q == pytest.approx(regular_polygon_shape_index(6), abs=1e-12)
    assert q == pytest.approx(2 * math.sqrt(6 * math.tan(math.pi / 6)), abs=1e-12)


@pytest.mark.parametrize("nx,ny", [(7, 8), (19, 22), (45, 52)])
def test_hexagonal_lattice_shape_index(nx, ny):
    """The engine's cells of the (slightly distorted) triangular lattice that fits the square
    box exactly have the area, perimeter and shape index of the closed form; as ny/nx -> 2/sqrt3
    the shape index tends to the regular hexagon's 3.7224."""
    L = math.sqrt(nx * ny)
    x, a, b = ref.centred_rectangular_lattice(nx, ny, L)
    t = spvmpi.Tissue(x, L, theta=np.zeros(nx * ny))
    A, P, q = ref.centred_rectangular_cell(a, b)
    assert np.abs(t.areas() - A).max() <= 1e-12
    assert np.abs(t.perimeters() - P).max() <= 1e-12
    assert t.shape_index() == pytest.approx(q, abs=1e-12)
    assert np.all(t.neighbor_counts() == 6)
    distortion = abs(ny / nx * math.sqrt(3) / 2 - 1)
    # q - q_hex is second order in the distortion (the regular hexagon minimises q)
    assert 0 <= t.shape_index() - 3.72241943 <= 2 * distortion ** 2 + 1e-7


@pytest.mark.parametrize("n_side,spacing", [(4, 1.0), (10, 1.0), (7, 1.7)])
def test_square_lattice_shape_index(n_side, spacing):
    """Co-circular input (four cells at every vertex): every cell is a square of side
    ``spacing``, q = 4 exactly, whatever diagonals the triangulation chose."""
    x, L = ref.square_lattice(n_side, spacing)
    t = spvmpi.Tissue(x, L, theta=np.zeros(len(x)))
    assert np.abs(t.areas() - spacing ** 2).max() <= 1e-12 * spacing ** 2
    assert np.abs(t.perimeters() - 4 * spacing).max() <= 1e-12 * spacing
    assert t.shape_index() == pytest.approx(4.0, abs=1e-12)
    check_invariants(t, f"square lattice {n_side}x{n_side}")


@pytest.mark.parametrize("n,seed", [(16, 3), (100, 4), (400, 5)])
def test_local_shape_update_is_bit_identical(n, seed):
    """After a move that needs flips, the fast path updates the circumcentres and cell shapes
    of the flipped triangles only (geometry.cell_shapes_of); the result must equal a full
    recomputation bit for bit, so that restarts (which recompute everything) stay exact."""
    from spvmpi.engine import geometry, structs

    t = spvmpi.Tissue.random(n, seed=seed)
    x = t.topology_positions.copy()
    topo = t.topology.copy()
    L = t.box_size
    rng = np.random.default_rng(seed)
    w = structs.make_workspace(n, topo.tri.shape[0])
    d, area, perim, evec, stack, eunit = w.d, w.area, w.perim, w.evec, w.stack, w.eunit
    total_flips = 0
    for _ in range(30):
        move = 0.02 * rng.standard_normal(x.shape)
        x += move
        nflag, ninv = geometry.circumcentres_shapes_checked(
            x, L, topo.tri, topo.sh, topo.nbr, topo.opp, d, stack, area, perim, evec, eunit, w.inverted)
        if ninv > 0:  # this move inverts a triangle (the engine would sub-step): undo
            x -= move
            continue
        assert nflag >= 0
        flips, nt = flip_flagged(x, L, topo.tri, topo.sh, topo.nbr, topo.opp, stack,
                                              nflag, w.dirty, w.touched, 0)
        assert flips >= 0
        total_flips += flips
        if flips > 0:
            geometry.circumcentres_of(x, L, topo.tri, topo.sh, d, w.touched, nt, w.dirty)
            geometry.cell_shapes_of(topo.tri, topo.nbr, topo.opp, d, area, perim, evec, eunit,
                                    w.touched, nt, w.cell_marks, w.cell_list, w.ring)
        assert not w.dirty.any() and not w.cell_marks.any(), "scratch marks must be cleared"
        d2 = np.empty_like(d)
        a2, p2 = np.empty(n), np.empty(n)
        e2, u2 = np.empty_like(evec), np.empty_like(eunit)
        geometry.circumcentres(x, L, topo.tri, topo.sh, d2)
        geometry.cell_shapes(topo.tri, topo.nbr, topo.opp, d2, a2, p2, e2, u2)
        assert np.array_equal(d, d2)
        assert np.array_equal(area, a2) and np.array_equal(perim, p2)
        assert np.array_equal(evec, e2) and np.array_equal(eunit, u2)
        assert tessellation.count_non_delaunay(x, L, topo.tri, topo.sh, topo.nbr, topo.opp) == 0
    assert total_flips > 0, "the test must exercise the local update"


@pytest.mark.parametrize("n,seed,jump", [(64, 1, 0.9), (400, 2, 1.3), (400, 3, 2.5)])
def test_local_substeps_after_an_inverting_move(n, seed, jump):
    """A few cells jump across their neighbours (inverting triangles) while all others move
    a little: substeps.local_substeps lets the cells near the inverted triangles catch up
    in topological sub-steps. The cells end exactly at xold + delta, the triangulation equals
    a fresh Delaunay build, and the locally updated geometry equals a full recomputation."""
    from spvmpi.engine import geometry, structs

    t = spvmpi.Tissue.random(n, seed=seed)
    topo = t.topology.copy()
    L = t.box_size
    xold = t.topology_positions.copy()
    rng = np.random.default_rng(seed)
    delta = 0.005 * rng.standard_normal(xold.shape)
    jumpers = rng.choice(n, size=3, replace=False)
    ang = rng.uniform(0, 2 * np.pi, 3)
    delta[jumpers] = jump * np.c_[np.cos(ang), np.sin(ang)]
    x = xold + delta
    w = structs.make_workspace(n, topo.tri.shape[0])
    d, area, perim, evec, stack, eunit = w.d, w.area, w.perim, w.evec, w.stack, w.eunit
    args = (topo.tri, topo.sh, topo.nbr, topo.opp)
    nflag, ninv = geometry.circumcentres_shapes_checked(x, L, *args, d, stack, area, perim, evec,
                                                        eunit, w.inverted)
    assert nflag >= 0 and ninv > 0, "the jumps must invert triangles"
    counts = np.zeros(3, dtype=np.int64)
    flips, nt = substeps.local_substeps(x, xold, delta, L, *args, stack, nflag, w.inverted, ninv,
                                            w.dirty, w.touched, w.cell_marks, w.lag_cells, w.lag_tris, w.vertex_tri,
                                            counts)
    assert flips > 0 and counts[1] >= 1
    assert np.array_equal(x, xold + delta)
    assert not w.cell_marks.any(), "lagging-cell marks must be cleared"
    geometry.circumcentres_of(x, L, topo.tri, topo.sh, d, w.touched, nt, w.dirty)
    geometry.cell_shapes_of(topo.tri, topo.nbr, topo.opp, d, area, perim, evec, eunit, w.touched, nt,
                            w.cell_marks, w.cell_list, w.ring)
    assert not w.dirty.any()
    assert tessellation.count_non_delaunay(x, L, *args) == 0
    fresh = delaunay.build(np.mod(x, L), L)
    assert canonical_triangles(topo, x, L) == canonical_triangles(
        fresh, np.mod(x, L), L)
    d2, a2, p2 = np.empty_like(d), np.empty(n), np.empty(n)
    geometry.circumcentres(x, L, topo.tri, topo.sh, d2)
    geometry.cell_shapes(topo.tri, topo.nbr, topo.opp, d2, a2, p2, np.empty_like(evec),
                         np.empty_like(eunit))
    assert np.array_equal(d, d2) and np.array_equal(area, a2) and np.array_equal(perim, p2)
    assert abs(area.sum() - L * L) <= 1e-9 * L * L
