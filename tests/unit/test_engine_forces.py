"""Analytic tissue forces against finite differences of the energy, and force symmetries.

What is compared: the engine's ``Tissue.forces(p)`` F (N, 2) against F_fd = -dE/dx from
``engine_reference.fd_forces``: central differences of the energy with two Richardson steps,
the energy computed *independently* (numpy circumcentres + shoelace polygons) on the engine's
current triangulation held fixed (a smooth function of the positions, as long as the step h is
small against the shortest Voronoi edge, Delaunay edge and triangle height; h is chosen as
1e-2 of that scale). The assertion is

    max_{i,k} |F_ik - F_fd,ik|  <=  1e-6 * max_{i,k} |F_ik|          (per component, global scale)

and, so that the reference is trustworthy, its own error bar must be < 2e-7 * max|F|. The
independent energy is also checked against ``Tissue.energy`` (the same function of x).
"""
import numpy as np
import pytest

import engine_reference as ref
import spvmpi

RTOL = 1e-6


def _params(**kw):
    base = dict(p0=3.8, J=1.0)
    base.update(kw)
    return spvmpi.ModelParams(**base)


def _check_fd(tissue, p, label):
    # the positions the triangle image shifts of ``topology`` refer to (they may sit slightly
    # outside the box between the engine's re-wrappings)
    x = tissue.topology_positions
    L = tissue.box_size
    topo = tissue.topology
    F = tissue.forces(p)
    assert np.all(np.isfinite(F)), f"{label}: non-finite forces"
    scale = ref.feature_scale(x, L, topo)
    spacing = L / np.sqrt(tissue.n_cells)
    h = min(1e-3 * spacing, 1e-2 * scale)
    Ffd, err = ref.fd_forces(x, L, topo, p, h)
    fmax = np.abs(F).max()
    assert fmax > 0
    assert err.max() < 2e-7 * fmax, (
        f"{label}: finite-difference reference not accurate enough (err {err.max():.3g}, "
        f"max|F| {fmax:.3g}, h {h:.3g}); the test setup needs a smaller feature-relative h")
    dev = np.abs(F - Ffd).max()
    i, k = np.unravel_index(np.argmax(np.abs(F - Ffd)), F.shape)
    assert dev <= RTOL * fmax, (
        f"{label}: max |F - F_fd| = {dev:.3g} > {RTOL:g} * max|F| = {RTOL * fmax:.3g} "
        f"(worst cell {i}, component {k}: F = {F[i, k]!r}, F_fd = {Ffd[i, k]!r}; h = {h:.3g})")
    # the independent energy is the engine's energy
    e_ref = np.sum(ref.fixed_topology_energy_cells(x, L, topo, p))
    assert abs(tissue.energy(p) - e_ref) <= 1e-10 * max(1.0, abs(e_ref)), label
    return F


def _random_tissue(n, seed):
    rng = np.random.default_rng(seed)
    L = np.sqrt(n)
    x = rng.uniform(0.0, L, (n, 2))
    return spvmpi.Tissue(x, L, theta=rng.uniform(-np.pi, np.pi, n))


@pytest.mark.parametrize("n,seed", [(16, 1), (16, 2), (64, 3), (400, 4)])
def test_fd_random_configurations(n, seed):
    t = _random_tissue(n, seed)
    _check_fd(t, _params(), f"random N={n} seed={seed}")


def test_fd_non_default_parameters():
    """K_A, K_P, A0 and p0 away from 1 and from each other: checks where each enters
    (the factors 2 K_A (A - A0) and 2 K_P (P - P0); P0 = p0 sqrt(A0))."""
    t = _random_tissue(64, 11)
    p = spvmpi.ModelParams(p0=3.6, J=0.0, KA=1.7, KP=0.3, A0=1.3)
    _check_fd(t, p, "random N=64, KA=1.7 KP=0.3 A0=1.3 p0=3.6")
    _check_fd(t, spvmpi.ModelParams(p0=3.6, KA=0.0, KP=1.0), "area term off")
    _check_fd(t, spvmpi.ModelParams(p0=3.6, KA=1.0, KP=0.0), "perimeter term off")


def _relaxed(n, seed, p0):
    """Random centres relaxed by the gradient flow (v0 = 0): 200 steps of dt = 1e-3 (random
    Poisson points can carry forces that move a cell by > 1 in a step of 0.01), then 1000 of
    dt = 0.01."""
    t = _random_tissue(n, seed)
    p = spvmpi.ModelParams(p0=p0, v0=0.0, Dr=0.0)
    t.advance(p, 200, dt=1e-3)
    t.advance(p, 1000, dt=0.01)
    return t


@pytest.mark.parametrize("p0", [3.5, 3.9])
def test_fd_relaxed_configurations(p0):
    t = _relaxed(64, 5, p0)
    F = _check_fd(t, _params(p0=p0), f"relaxed N=64 p0={p0}")
    # the relaxation did something: forces are much smaller than on random points
    F0 = _random_tissue(64, 5).forces(_params(p0=p0))
    assert np.abs(F).max() < 0.5 * np.abs(F0).max()


@pytest.mark.parametrize("spread", [0.15, 0.02])
def test_fd_near_collinear_triples(spread):
    """Three centres on an arc of radius 2 around the centre of an empty disc (radius 2.3),
    at angles 0, spread, 2*spread: they form a Delaunay triangle with an angle of
    180 deg - spread (nearly collinear; height ~ spread^2) whose circumcentre is far away,
    so the circumcentre Jacobian is large."""
    rng = np.random.default_rng(7)
    L = 8.0
    c = np.array([4.0, 4.0])
    x = rng.uniform(0.0, L, (200, 2))
    x = x[np.hypot(*(x - c).T) > 2.3][:60]
    ang = np.array([0.0, spread, 2 * spread])
    x = np.vstack([x, c + 2.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)])
    n = len(x)
    t = spvmpi.Tissue(x, L, theta=np.zeros(n))
    flat = [set(tr) == {n - 3, n - 2, n - 1} for tr in t.topology.tri.tolist()]
    assert any(flat), "set-up: the near-collinear triple should be a Delaunay triangle"
    _check_fd(t, _params(), f"near-collinear triple, spread {spread}")


@pytest.mark.parametrize("n_side,seed", [(4, 2), (8, 3)])
def test_fd_perturbed_square_lattice(n_side, seed):
    """Square lattice with every coordinate moved by U(-1e-3, 1e-3): at each lattice vertex four
    cells nearly meet, so Voronoi edges of length ~1e-3 (or less) appear."""
    x, L = ref.square_lattice(n_side)
    rng = np.random.default_rng(seed)
    x = x + rng.uniform(-1e-3, 1e-3, x.shape)
    t = spvmpi.Tissue(x, L, theta=np.zeros(len(x)))
    _, _, seg = ref.fixed_topology_cells(x, L, t.topology.tri, t.topology.sh)
    assert np.sort(seg)[0] < 5e-3, "set-up: there should be short Voronoi edges"
    _check_fd(t, _params(), f"perturbed square lattice {n_side}x{n_side} seed {seed}")


@pytest.mark.parametrize("nx,ny", [(7, 8), (19, 22)])
def test_forces_vanish_on_triangular_lattice(nx, ny):
    """A triangular lattice cannot be exactly periodic in a square box (that would need
    ny/nx = 2/sqrt(3)). The centred-rectangular lattice of ``ref.centred_rectangular_lattice``
    (rows L/ny apart, L/nx in-row spacing, ny even) *is* exactly periodic and is a slightly
    distorted triangular lattice (hexagonal cells; 1 % and 0.3 % off for 7x8 and 19x22).
    It is a Bravais lattice, so every cell is equivalent and the total force vanishes
    (translation invariance of E): each F_i = 0 for any p0, A0, K_A, K_P. Chosen here away from
    the cells' own area and shape index (A0 = 1.2, p0 = 3.8 vs A = 1, q = 3.722), so the zero
    comes from the cancellation of O(1) area and perimeter contributions, checked to 1e-12 of
    their size."""
    L = np.sqrt(nx * ny)
    x, a, b = ref.centred_rectangular_lattice(nx, ny, L)
    t = spvmpi.Tissue(x, L, theta=np.zeros(nx * ny))
    p = spvmpi.ModelParams(p0=3.8, A0=1.2, KA=1.0, KP=1.0)
    A, P, _ = ref.centred_rectangular_cell(a, b)
    scale = 2 * p.KA * abs(A - p.A0) * np.sqrt(A) + 2 * p.KP * abs(P - p.P0)
    assert scale > 0.1
    F = t.forces(p)
    assert np.abs(F).max() <= 1e-12 * scale, f"max|F| = {np.abs(F).max():.3g} on a Bravais lattice"
    assert np.all(t.neighbor_counts() == 6)


def _rectangular_lattice(nx, ny, L):
    x = np.array([((i + 0.5) * L / nx, (j + 0.5) * L / ny) for j in range(ny) for i in range(nx)])
    return x, L


@pytest.mark.parametrize("lattice", ["square 6x6", "rectangular 8x10", "one collinear row of 16"])
def test_forces_vanish_on_square_lattice(lattice):
    """Square and rectangular lattices are Bravais lattices too, but co-circular: four cells
    meet at every Voronoi vertex and E is not differentiable there (a Voronoi edge can appear
    with either orientation, and the perimeter has a kink |edge|). Inversion through any cell
    centre maps the tissue onto itself, so E(x + s e_i) = E(x - s e_i) for the *true* Voronoi
    energy: its central difference, the natural (symmetric) force, is exactly 0. This is checked
    independently with scipy's Voronoi below; the engine's force must agree (to 1e-12 of the
    perimeter-force scale 2 K_P |P - P0|) rather than depend on how the triangulation broke the
    tie, and relabelling the cells must not change the force on a cell."""
    if lattice.startswith("square"):
        x, L = ref.square_lattice(6)
        P_cell = 4.0
    elif lattice.startswith("rectangular"):
        x, L = _rectangular_lattice(8, 10, 8.0)
        P_cell = 2 * (1.0 + 0.8)
    else:  # all 16 centres on one line: a rectangular lattice of 0.25 x 4 strips
        x, L = _rectangular_lattice(16, 1, 4.0)
        P_cell = 2 * (0.25 + 4.0)
    p = _params()

    def e_true(xx):
        A, P, _, _ = ref.scipy_voronoi_cells(np.mod(xx, L), L)
        return np.sum(ref.cell_energies(A, P, p))

    s = 1e-4
    for i, k in [(0, 0), (7, 1), (min(20, len(x) - 1), 0)]:
        dx = np.zeros_like(x)
        dx[i, k] = s
        central = (e_true(x + dx) - e_true(x - dx)) / (2 * s)
        assert abs(central) < 1e-8, f"reference: central difference {central} should vanish"
    t = spvmpi.Tissue(x, L, theta=np.zeros(len(x)))
    F = t.forces(p)
    scale = 2 * p.KP * abs(P_cell - p.P0)
    assert np.all(np.isfinite(F))
    assert np.abs(F.sum(axis=0)).max() <= 1e-12 * scale * len(x)
    perm = np.random.default_rng(0).permutation(len(x))
    Fp = spvmpi.Tissue(x[perm], L, theta=np.zeros(len(x))).forces(p)
    relabel = np.abs(Fp - F[perm]).max()
    worst = int(np.argmax(np.hypot(*F.T)))
    assert np.abs(F).max() <= 1e-12 * scale, (
        f"{lattice} lattice, p0=3.8: engine force on cell {worst} is {F[worst].tolist()} "
        f"(|F| up to {np.abs(F).max():.3g}, i.e. {np.abs(F).max() / scale:.3g} x 2K_P|P-P0|; "
        f"relabelling the cells changes a cell's force by up to {relabel:.3g}); "
        "the symmetric force is 0")


@pytest.mark.parametrize("n,seed", [(16, 21), (400, 22), (900, 23)])
def test_forces_sum_to_zero(n, seed):
    """Translation invariance: sum_i F_i = 0, to 1e-10 of the largest force times sqrt(N)
    (round-off of N terms)."""
    t = _random_tissue(n, seed)
    F = t.forces(_params())
    tot = np.abs(F.sum(axis=0)).max()
    assert tot <= 1e-10 * np.abs(F).max() * np.sqrt(n), f"|sum F| = {tot:.3g}"
