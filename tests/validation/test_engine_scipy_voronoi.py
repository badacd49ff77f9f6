"""Engine geometry against an independent tessellation: scipy.spatial.Voronoi (Qhull).

Reference: the periodic Voronoi tessellation computed by Qhull on a 3x3 tiling of the box
(``engine_reference.scipy_voronoi_cells``); areas by the shoelace formula and perimeters as the
sum of side lengths of the central copies' regions. No stored data: the reference is recomputed
from the same random points (numpy PCG64, fixed seeds).
"""
import numpy as np
import pytest

import engine_reference as ref
import spvmpi


@pytest.mark.parametrize("n,seed", [(16, 1), (100, 2), (900, 3), (4900, 4)])
def test_areas_perimeters_neighbours_match_scipy(n, seed):
    rng = np.random.default_rng(seed)
    L = np.sqrt(n)
    x = rng.uniform(0.0, L, (n, 2))
    t = spvmpi.Tissue(x, L, theta=np.zeros(n))
    assert np.array_equal(t.positions, x)  # cell i of the engine is point i
    A, P, S, pairs = ref.scipy_voronoi_cells(x, L)
    a, p, s = t.areas(), t.perimeters(), t.neighbor_counts()
    da = np.abs(a - A).max()
    dp = np.abs(p - P).max()
    assert da <= 1e-10, f"N={n}: max |A - A_scipy| = {da:.3g} (cell {np.argmax(np.abs(a - A))})"
    assert dp <= 1e-10, f"N={n}: max |P - P_scipy| = {dp:.3g} (cell {np.argmax(np.abs(p - P))})"
    bad = np.nonzero(s != S)[0]
    assert len(bad) == 0, f"N={n}: side counts differ for cells {bad[:10].tolist()}: {s[bad[:10]]} vs {S[bad[:10]]}"
    # the neighbour pairs themselves (edges of the Delaunay triangulation, images identified)
    tri = t.topology.tri
    mine = set()
    for u, v in ((0, 1), (1, 2), (2, 0)):
        for i, j in zip(tri[:, u].tolist(), tri[:, v].tolist()):
            mine.add((min(i, j), max(i, j)))
    assert mine == pairs, f"N={n}: {len(mine ^ pairs)} neighbour pairs differ"


def test_energy_is_eq1_without_a_half():
    """E = sum_i K_A (A_i - A0)^2 + K_P (P_i - P0)^2 with P0 = p0 sqrt(A0) (Eq. 1, no 1/2),
    from the scipy areas and perimeters."""
    n = 100
    rng = np.random.default_rng(9)
    x = rng.uniform(0.0, 10.0, (n, 2))
    t = spvmpi.Tissue(x, 10.0, theta=np.zeros(n))
    A, P, _, _ = ref.scipy_voronoi_cells(x, 10.0)
    p = spvmpi.ModelParams(p0=3.7, KA=1.3, KP=0.7, A0=1.2)
    expected = np.sum(p.KA * (A - p.A0) ** 2 + p.KP * (P - p.p0 * np.sqrt(p.A0)) ** 2)
    assert t.energy(p) == pytest.approx(expected, rel=1e-12)
