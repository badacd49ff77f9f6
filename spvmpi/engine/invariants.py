"""The invariants of any tissue state, checked by one function with one tolerance rule.

:func:`check_invariants` is used by the stability suite (``spvmpi stability``), the engine's
unit and physics tests (``tests/engine_invariants.py``) and wherever else a state is checked.
A state of N cells in the periodic box of side L (length √A0) must have:

- finite positions, polarities, areas, perimeters, forces and energy;
- wrapped positions in [0, L);
- Σ_i A_i = L² (the Voronoi cells tile the box): |ΣA − L²| ≤ RTOL · L²;
- every A_i > 0;
- Σ_i F_i = 0 (F = −∇E is translation invariant, Newton's third law):
  max_k |Σ_i F_i,k| ≤ RTOL · √N · max(1, max_i,k |F_i,k|);
- Σ_i z_i = 6N side counts (Euler's formula on the torus: 2N triangles, 3N edges);
- a valid periodic Delaunay triangulation (``count_non_delaunay == 0``), and, when asked
  (``compare_fresh``), the very triangulation a fresh build from the wrapped positions gives.

The tolerance rule: one relative tolerance, :data:`RTOL` = 1e-9, against the natural scale of
each sum (L² for the areas; √N times the largest force, the size of the round-off of a sum of
N terms, for the forces; max(1, ·) so that a state at rest, F ≈ 0, is held to an absolute
1e-9 √N). It is about 10^7 machine epsilons: room for the cancellation inside each cell's
area and force sums (stiff K_A = 100 states, centres 1e-4 apart), far below any real
violation (a lost cell, a wrong sign, a non-Delaunay edge change Σ by O(1)).
"""
from __future__ import annotations

import math

import numpy as np

from spvmpi.engine import delaunay, tessellation
from spvmpi.engine.params import ModelParams

__all__ = ["RTOL", "check_invariants", "failed", "canonical_triangles"]

#: the one relative tolerance of every sum rule (see the module docstring)
RTOL = 1e-9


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


def check_invariants(t, p: ModelParams, *, compare_fresh: bool = False) -> dict:
    """The invariants of tissue ``t`` under parameters ``p``: name -> (holds, measured value).

    Names: ``finite``, ``in box``, ``ΣA=L²`` (value |ΣA − L²|/L²), ``A>0``, ``ΣF=0`` (value
    max |ΣF|), ``Σz=6N``, ``Delaunay`` (value: non-Delaunay edges), ``E finite`` (value E) and,
    with ``compare_fresh``, ``= fresh build`` (value: triangles that differ). When ``finite``
    fails nothing else is evaluated.
    """
    x, xt, L, n = t.positions, t.topology_positions, t.box_size, t.n_cells
    out: dict = {}
    finite = bool(np.all(np.isfinite(xt)) and np.all(np.isfinite(t.theta)))
    out["finite"] = (finite, None)
    if not finite:
        return out
    A, P, F = t.areas(), t.perimeters(), t.forces(p)
    out["finite"] = (bool(np.all(np.isfinite(A)) and np.all(np.isfinite(P)) and np.all(np.isfinite(F))), None)
    out["in box"] = (bool(np.all((x >= 0) & (x < L))), None)
    err_a = abs(float(A.sum()) - L * L) / (L * L)
    out["ΣA=L²"] = (err_a <= RTOL, err_a)
    out["A>0"] = (bool(np.all(A > 0)), None)
    fs = float(np.abs(F.sum(axis=0)).max())
    scale = math.sqrt(n) * max(1.0, float(np.abs(F).max()))
    out["ΣF=0"] = (bool(np.isfinite(fs)) and fs <= RTOL * scale, fs)
    out["Σz=6N"] = (int(t.neighbor_counts().sum()) == 6 * n, None)
    topo = t.topology
    bad = int(tessellation.count_non_delaunay(xt, L, topo.tri, topo.sh, topo.nbr, topo.opp))
    out["Delaunay"] = (bad == 0, bad)
    e = t.energy(p)
    out["E finite"] = (bool(np.isfinite(e)), e)
    if compare_fresh:
        mine = canonical_triangles(topo, xt, L)
        theirs = canonical_triangles(delaunay.build(x, L), x, L)
        differ = len(mine ^ theirs) + abs(len(mine) - 2 * n)
        out["= fresh build"] = (differ == 0, differ)
    return out


def failed(invariants: dict) -> list[str]:
    """Names of the invariants that do not hold."""
    return [k for k, (ok, _) in invariants.items() if not ok]
