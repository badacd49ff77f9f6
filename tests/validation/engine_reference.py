"""Independent reference computations for the engine tests (numpy and scipy only).

Nothing here imports the engine's kernels: these functions re-derive the quantities the engine
computes, from first principles, so that a test comparing the two can actually fail.

* :func:`scipy_voronoi_cells` - areas, perimeters, side counts and neighbour pairs of the
  periodic Voronoi tessellation from ``scipy.spatial.Voronoi`` (Qhull) on a 3x3 tiling of the
  box; the regions of the central copy are measured with the shoelace formula.
* :func:`fixed_topology_cells` - areas and perimeters of the Voronoi polygons dual to a *given*
  periodic triangulation (the engine's ``Topology`` arrays, used as data only): circumcentres by
  the textbook formula, polygon vertices ordered by angle around the cell centre. With the
  topology held fixed this is a smooth function of the positions, which is what a finite
  difference needs.
* :func:`fd_forces` - central finite differences of the energy with one Richardson step.
* lattice builders and the analytic shape index of a centred-rectangular lattice cell.
"""
from __future__ import annotations

import math

import numpy as np


# --------------------------------------------------------------------------------------------
# scipy reference tessellation
# --------------------------------------------------------------------------------------------
def scipy_voronoi_cells(x: np.ndarray, L: float):
    """Periodic Voronoi cells of the points ``x`` (inside [0, L)^2) via Qhull on a 3x3 tiling.

    Returns (areas, perimeters, n_sides, pairs) where ``pairs`` is the set of neighbour pairs
    (i, j) with i < j (periodic images identified).
    """
    from scipy.spatial import Voronoi

    x = np.asarray(x, dtype=float)
    n = len(x)
    shifts = [(0, 0)] + [(sx, sy) for sx in (-1, 0, 1) for sy in (-1, 0, 1) if (sx, sy) != (0, 0)]
    pts = np.concatenate([x + L * np.array(s, dtype=float) for s in shifts])
    vor = Voronoi(pts)
    areas = np.empty(n)
    perims = np.empty(n)
    sides = np.empty(n, dtype=np.int64)
    for i in range(n):
        region = vor.regions[vor.point_region[i]]
        if len(region) == 0 or -1 in region:
            raise AssertionError(f"central cell {i} has an unbounded scipy Voronoi region")
        v = vor.vertices[region] - x[i]
        order = np.argsort(np.arctan2(v[:, 1], v[:, 0]))
        v = v[order]
        w = np.roll(v, -1, axis=0)
        areas[i] = 0.5 * np.sum(v[:, 0] * w[:, 1] - v[:, 1] * w[:, 0])
        perims[i] = np.sum(np.hypot(*(w - v).T))
        sides[i] = len(region)
    pairs = set()
    for a, b in vor.ridge_points:
        if a < n or b < n:
            i, j = int(a % n), int(b % n)
            pairs.add((min(i, j), max(i, j)))
    return areas, perims, sides, pairs


# --------------------------------------------------------------------------------------------
# geometry of a fixed triangulation (numpy)
# --------------------------------------------------------------------------------------------
def corner_positions(x, L, tri, sh):
    """(T, 3, 2) positions of the triangle corners in each triangle's own frame."""
    return np.asarray(x)[tri] + L * sh


def circumcentres(P):
    """Circumcentres (T, 2) of the triangles with corners P (T, 3, 2) (textbook formula)."""
    b = P[:, 1] - P[:, 0]
    c = P[:, 2] - P[:, 0]
    D = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    bb = np.sum(b * b, axis=1)
    cc = np.sum(c * c, axis=1)
    ux = (c[:, 1] * bb - b[:, 1] * cc) / D
    uy = (b[:, 0] * cc - c[:, 0] * bb) / D
    return P[:, 0] + np.stack([ux, uy], axis=1)


def fixed_topology_cells(x, L, tri, sh):
    """Areas, perimeters and the list of Voronoi edge lengths of the polygons dual to the
    triangulation (tri, sh), for positions ``x`` (any periodic image; they are not wrapped).

    Every triangle t contributes its circumcentre h_t as a vertex of the cells at its three
    corners. The vertices of cell i, taken relative to the corner's own image of r_i, are
    sorted by angle around r_i (the cell centre lies inside its convex Voronoi cell), then the
    shoelace formula gives the area and the sum of side lengths the perimeter.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    P = corner_positions(x, L, tri, sh)
    h = circumcentres(P)
    d = (h[:, None, :] - P).reshape(-1, 2)
    cell = tri.reshape(-1)
    ang = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((ang, cell))
    cs = cell[order]
    dv = d[order]
    counts = np.bincount(cs, minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pos = np.arange(len(cs))
    g0 = starts[cs]
    nxt = g0 + (pos - g0 + 1) % counts[cs]
    w = dv[nxt]
    cross = dv[:, 0] * w[:, 1] - dv[:, 1] * w[:, 0]
    seg = np.hypot(w[:, 0] - dv[:, 0], w[:, 1] - dv[:, 1])
    area = np.bincount(cs, weights=0.5 * cross, minlength=n)
    perim = np.bincount(cs, weights=seg, minlength=n)
    return area, perim, seg


def cell_energies(area, perim, p):
    """Per-cell energies K_A (A - A0)^2 + K_P (P - P0)^2 (Eq. 1, no factor 1/2)."""
    return p.KA * (area - p.A0) ** 2 + p.KP * (perim - p.P0) ** 2


def fixed_topology_energy_cells(x, L, topo, p):
    a, per, _ = fixed_topology_cells(x, L, topo.tri, topo.sh)
    return cell_energies(a, per, p)


def feature_scale(x, L, topo):
    """Smallest geometric length on which the fixed-topology energy varies smoothly: the
    shortest Voronoi edge (|edge| has a kink at zero length), the shortest Delaunay edge, and
    the smallest triangle height (the circumcentre of a nearly flat triangle moves by
    ~ R/height times the displacement of its corners)."""
    _, _, seg = fixed_topology_cells(x, L, topo.tri, topo.sh)
    P = corner_positions(x, L, topo.tri, topo.sh)
    e = np.stack([np.hypot(*(P[:, 1] - P[:, 0]).T), np.hypot(*(P[:, 2] - P[:, 1]).T),
                  np.hypot(*(P[:, 0] - P[:, 2]).T)], axis=1)
    b = P[:, 1] - P[:, 0]
    c = P[:, 2] - P[:, 0]
    twice_area = np.abs(b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    height = twice_area / e.max(axis=1)
    return float(min(seg.min(), e.min(), height.min()))


def fd_forces(x, L, topo, p, h):
    """-dE/dx by central differences of the fixed-topology energy, with one Richardson step.

    For each component, D(s) = -[E(x + s e) - E(x - s e)] / (2 s); the estimate is
    R(h) = (4 D(h/2) - D(h)) / 3 (error O(h^4)); the value returned is R(h/2) and its error
    bar is |R(h/2) - R(h)| (about 15 times the O(h^4) error of R(h/2), so conservative).

    Moving centre i changes only the circumcentres of the triangles that have i as a corner, so
    only the cells at those corners (i and its neighbours) change shape. E(x + s e) - E(x - s e)
    is therefore computed exactly as the sum, over those cells, of their energy differences, with
    their polygons built from every triangle around them: the round-off is set by a handful of
    cells, not by the energy of the whole tissue. (That the rest of the tissue is unaffected is
    the locality of the Voronoi construction; it is not an approximation.)
    """
    x = np.array(x, dtype=float)
    n = x.shape[0]
    tri, sh = topo.tri, topo.sh
    F = np.zeros((n, 2))
    err = np.zeros((n, 2))
    tris_of = [[] for _ in range(n)]
    for t in range(tri.shape[0]):
        for a in range(3):
            tris_of[tri[t, a]].append(t)

    for i in range(n):
        cells = np.unique(tri[tris_of[i]])
        tsub = np.unique(np.concatenate([tris_of[c] for c in cells]))
        tri_s, sh_s = tri[tsub], sh[tsub]

        def D(k, s):
            xp = x.copy()
            xm = x.copy()
            xp[i, k] += s
            xm[i, k] -= s
            ap, pp, _ = fixed_topology_cells(xp, L, tri_s, sh_s)
            am, pm, _ = fixed_topology_cells(xm, L, tri_s, sh_s)
            de = cell_energies(ap[cells], pp[cells], p) - cell_energies(am[cells], pm[cells], p)
            return -np.sum(de) / (2.0 * s)

        for k in range(2):
            d1 = D(k, h)
            d2 = D(k, 0.5 * h)
            d4 = D(k, 0.25 * h)
            r1 = (4.0 * d2 - d1) / 3.0
            r2 = (4.0 * d4 - d2) / 3.0
            F[i, k] = r2
            err[i, k] = abs(r2 - r1)
    return F, err


# --------------------------------------------------------------------------------------------
# lattices
# --------------------------------------------------------------------------------------------
def square_lattice(n_side: int, spacing: float = 1.0, offset=(0.5, 0.5)):
    """n_side^2 centres of a square lattice filling a box of side n_side * spacing exactly."""
    g = np.arange(n_side, dtype=float)
    X, Y = np.meshgrid(g, g, indexing="ij")
    x = np.stack([X.ravel() + offset[0], Y.ravel() + offset[1]], axis=1) * spacing
    return x, n_side * spacing


def centred_rectangular_lattice(nx: int, ny: int, L: float, offset=(0.1234, 0.0567)):
    """nx*ny centres: ny rows spaced b = L/ny, nx cells per row spaced a = L/nx, odd rows shifted
    by a/2. With ny even this is a Bravais lattice exactly periodic in the L x L box; for
    ny/nx close to 2/sqrt(3) it is a slightly distorted triangular lattice (hexagonal cells).
    ``offset`` is in units of (a, b). Returns (x, a, b)."""
    if ny % 2:
        raise ValueError("ny must be even for the lattice to be periodic")
    a = L / nx
    b = L / ny
    pts = [((i + 0.5 * (j % 2) + offset[0]) * a, (j + offset[1]) * b)
           for j in range(ny) for i in range(nx)]
    return np.array(pts), a, b


def centred_rectangular_cell(a: float, b: float):
    """Area, perimeter and shape index of the Voronoi cell of the centred-rectangular lattice
    with in-row spacing a and row spacing b (neighbours at (+-a, 0) and (+-a/2, +-b)).

    Derivation: the hexagon's vertices are the circumcentres (+-a/2, +-y0) of the triangles
    (0,0),(a,0),(a/2,+-b), with y0 = (b^2 - a^2/4)/(2b), and (0, +-y1) of the triangles
    (0,0),(+-a/2, b),(-+a/2, b), with y1 = (b^2 + a^2/4)/(2b). Area = a*b (one cell per
    primitive cell); perimeter = 2 * (2 y0) + 4 * sqrt(a^2/4 + (y1 - y0)^2). Valid while
    y0 > 0, i.e. b > a/2 (hexagonal cells).
    """
    y0 = (b * b - a * a / 4.0) / (2.0 * b)
    y1 = (b * b + a * a / 4.0) / (2.0 * b)
    area = a * b
    perim = 4.0 * y0 + 4.0 * math.hypot(a / 2.0, y1 - y0)
    return area, perim, perim / math.sqrt(area)
