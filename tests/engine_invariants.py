"""The engine's invariants after any history, shared by the unit and physics tiers."""
import math

import numpy as np

import spvmpi
from spvmpi.engine import delaunay, tessellation


def canonical_triangles(topo: tessellation.Topology, x: np.ndarray, L: float) -> set:
    """Set of triangles as translation- and rotation-invariant tuples, for comparing two
    triangulations of the same points given in possibly different periodic images ``x``:
    (c0, c1, dx1, dy1, c2, dx2, dy2), shifts relative to corner 0 and to the wrapped
    positions, rotated so that the tuple is smallest."""
    w = np.floor(np.asarray(x) / L).astype(np.int64)
    shw = topo.sh + w[topo.tri]
    out = set()
    for t in range(topo.tri.shape[0]):
        best = None
        for r in range(3):
            order = [(r + k) % 3 for k in range(3)]
            s0 = shw[t, order[0]]
            key = (int(topo.tri[t, order[0]]),)
            for k in order[1:]:
                d = shw[t, k] - s0
                key += (int(topo.tri[t, k]), int(d[0]), int(d[1]))
            if best is None or key < best:
                best = key
        out.add(best)
    return out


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
    fresh = delaunay.build(x, L)
    mine = canonical_triangles(topo, xs, L)
    theirs = canonical_triangles(fresh, x, L)
    assert len(mine) == 2 * n, msg
    assert mine == theirs, f"{msg}: {len(mine ^ theirs)} triangles differ from a fresh build"
