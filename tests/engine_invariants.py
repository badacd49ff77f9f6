"""The engine's invariants after any history, shared by the unit and physics tiers."""
import math

import numpy as np

import spvmpi
from spvmpi.engine import tessellation


def check_invariants(t, label, p=None):
    """Areas sum to L^2, forces sum to zero, side counts sum to 6N, the triangulation is
    Delaunay and equals a fresh build from the (wrapped) positions, everything finite."""
    p = p or spvmpi.ModelParams(p0=3.8)
    L = t.box_size
    n = t.n_cells
    msg = f"{label} (counters {t.counters})"
    x = t.positions
    a = t.areas()
    F = t.forces(p)
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(t.theta)), msg
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(t.perimeters())) and np.all(np.isfinite(F)), msg
    assert np.all((x >= 0) & (x < L)), msg
    assert abs(a.sum() - L * L) <= 1e-9 * L * L, f"{msg}: sum A = {a.sum()!r}, L^2 = {L * L!r}"
    assert np.all(a > 0), msg
    fs = np.abs(F.sum(axis=0)).max()
    assert fs <= 1e-10 * max(1.0, np.abs(F).max()) * math.sqrt(n), f"{msg}: |sum F| = {fs:.3g}"
    assert t.neighbor_counts().sum() == 6 * n, msg
    topo = t.topology
    xs = t.topology_positions
    bad = tessellation.count_non_delaunay(xs, L, topo.tri, topo.sh, topo.nbr, topo.opp)
    assert bad == 0, f"{msg}: {bad} non-Delaunay edges or inverted triangles"
    fresh = tessellation.build(x, L)
    mine = tessellation.canonical_triangles(topo, xs, L)
    theirs = tessellation.canonical_triangles(fresh, x, L)
    assert len(mine) == 2 * n, msg
    assert mine == theirs, f"{msg}: {len(mine ^ theirs)} triangles differ from a fresh build"
    if hasattr(t, "is_fresh_delaunay"):
        assert t.is_fresh_delaunay(), msg
