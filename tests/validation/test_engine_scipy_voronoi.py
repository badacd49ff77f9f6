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
