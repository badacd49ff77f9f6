"""Tissue pictures: the drawn Voronoi pieces are the engine's cells (areas, each cell once,
tiling the box), the per-cell quantities are what they say, and the four-phase panel."""
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from spvmpi.analysis import snapshots as S

import spvmpi


@pytest.fixture(scope="module")
def tissue():
    return spvmpi.Tissue.random(60, seed=3)


def test_cell_polygons_are_the_engines_cells(tissue):
    polys = tissue.cell_polygons()
    assert len(polys) == tissue.n_cells
    areas = np.array([S.polygon_area(p) for p in polys])
    # counter-clockwise (positive), the engine's own areas, and its perimeters
    np.testing.assert_allclose(areas, tissue.areas(), rtol=1e-12, atol=1e-12)
    perims = np.array([np.sum(np.hypot(*(np.roll(p, -1, 0) - p).T)) for p in polys])
    np.testing.assert_allclose(perims, tissue.perimeters(), rtol=1e-12)
    assert [len(p) for p in polys] == list(tissue.neighbor_counts())
    # each polygon contains its own centre
    from matplotlib.path import Path
    for p, c in zip(polys, tissue.positions):
        assert Path(p).contains_point(c)


def test_drawn_pieces_tile_the_box_with_every_cell_once(tissue):
    snap = S.snapshot_of_tissue(tissue)
    fig = S.draw_tissue(snap, color_by="shape_index", arrows="polarity")
    ax = fig.axes[0]
    coll = [c for c in ax.collections if isinstance(c, PolyCollection)][0]
    cells, pieces = S.box_pieces(snap.polygons, snap.box_size)
    drawn = [p.vertices for p in coll.get_paths()]
    assert len(drawn) == len(pieces)
    drawn_area = np.array([abs(S.polygon_area(v[:-1] if np.allclose(v[0], v[-1]) else v))
                           for v in drawn])
    L = snap.box_size
    for v in drawn:  # clipped to the box
        assert v.min() >= -1e-12 and v.max() <= L + 1e-12
    # a cell's pieces add up to exactly its area: drawn once, nothing missing
    per_cell = np.bincount(cells, weights=drawn_area, minlength=snap.n_cells)
    np.testing.assert_allclose(per_cell, tissue.areas(), rtol=1e-9)
    assert set(cells) == set(range(snap.n_cells))
    np.testing.assert_allclose(drawn_area.sum(), L * L, rtol=1e-12)
    # the colour of each piece is its cell's shape index
    np.testing.assert_allclose(coll.get_array(), (tissue.perimeters() / np.sqrt(tissue.areas()))[cells])
    assert ax.get_xlim() == (0.0, L) and "shape index" in fig.axes[1].get_ylabel()


def test_quantities_against_direct_computation(tissue):
    p = spvmpi.ModelParams(p0=3.8, J=1.0)
    snap = S.snapshot_of_tissue(tissue, p)
    v = tissue.velocities(p)
    np.testing.assert_allclose(snap.quantity("speed"), np.hypot(v[:, 0], v[:, 1]))
    np.testing.assert_allclose(snap.quantity("velocity_cos"), v[:, 0] / np.hypot(v[:, 0], v[:, 1]))
    pol = snap.quantity("polarity")
    assert np.all((pol > -np.pi - 1e-12) & (pol <= np.pi + 1e-12))
    np.testing.assert_allclose(np.cos(pol), np.cos(tissue.theta))
    # local order: 1 for a uniformly polarised tissue, and by hand for one cell otherwise
    aligned = S.snapshot(tissue.positions, tissue.box_size, np.full(tissue.n_cells, 0.7))
    np.testing.assert_allclose(aligned.quantity("local_order"), 1.0)
    th = tissue.theta
    nb = {int(j) for i, j in snap.neighbours if i == 5}
    assert len(nb) == tissue.neighbor_counts()[5]
    ring = [5] + sorted(nb)
    want = abs(np.exp(1j * th[ring]).sum()) / len(ring)
    assert snap.quantity("local_order")[5] == pytest.approx(want, rel=1e-12)


def test_missing_data_is_a_clear_error(tissue):
    snap = S.snapshot(tissue.positions, tissue.box_size, theta=None)
    with pytest.raises(ValueError, match="needs θ"):
        snap.quantity("polarity")
    with pytest.raises(ValueError, match="velocities"):
        S.snapshot_of_tissue(tissue).quantity("speed")
    with pytest.raises(ValueError, match="color_by must be one of"):
        snap.quantity("colour")
    # without θ the shape index is still drawn, without arrows
    assert S.draw_tissue(snap, arrows="none") is not None


def test_phase_panel_order_colours_and_shared_scale(tissue):
    p = spvmpi.ModelParams(p0=3.8, J=1.0)
    snaps = {name: S.snapshot_of_tissue(tissue, p, description=f"N = 60, {name}")
             for name in ("stationary liquid", "flocking solid", "flocking liquid")}
    fig = S.draw_phase_snapshots(snaps)
    titled = [a for a in fig.axes if a.get_title()]
    assert [a.get_title().splitlines()[0] for a in titled] == [
        "flocking solid", "flocking liquid", "stationary liquid"]  # the paper's order
    from matplotlib.colors import to_hex
    from spvmpi.analysis.figures import PHASES
    for a in titled:
        assert to_hex(a.title.get_color()) == PHASES[a.get_title().splitlines()[0]].colour
        coll = [c for c in a.collections if isinstance(c, PolyCollection)][0]
        assert coll.get_clim() == (-1.0, 1.0)
    given = Figure().subplots(1, 3)
    assert S.draw_phase_snapshots(snaps, ax=list(given)) is given[0].figure
    assert S.draw_phase_snapshots({}) is None
    with pytest.raises(ValueError, match="unknown phase"):
        S.draw_phase_snapshots({"gas": snaps["flocking solid"]})


def test_colour_against_the_mean_direction_is_uniform_for_a_flock_moving_any_way(tissue):
    """Issue 26: a flock moving vertically is uniform in cos(φ_i − Φ) (the phase panel's
    colour) but scatters about 0 in cos φ_i against the horizontal axis; P and Φ are the
    frame's polar order and mean direction; the panel prints P and the run's φ."""
    import dataclasses

    rng = np.random.default_rng(3)
    base = S.snapshot_of_tissue(tissue, spvmpi.ModelParams(p0=3.8, J=1.0))
    n = base.n_cells
    ang = np.pi / 2 + 0.2 * rng.standard_normal(n)                   # a flock moving up
    flock = dataclasses.replace(base, velocity=np.stack([np.cos(ang), np.sin(ang)], axis=1) * 0.7)
    P, Phi = flock.polar_order()
    m = np.exp(1j * ang).mean()
    assert P == pytest.approx(abs(m), rel=1e-12) and Phi == pytest.approx(np.angle(m), abs=1e-12)
    rel, absolute = flock.quantity("velocity_cos_mean"), flock.quantity("velocity_cos")
    np.testing.assert_allclose(rel, np.cos(ang - np.angle(m)), atol=1e-12)
    assert rel.min() > 0.5 and abs(absolute.mean()) < 0.1 and absolute.min() < 0 < absolute.max()
    # rotating every velocity leaves the colour against the mean direction unchanged
    c, s = np.cos(1.0), np.sin(1.0)
    turned = dataclasses.replace(flock, velocity=flock.velocity @ np.array([[c, s], [-s, c]]))
    np.testing.assert_allclose(turned.quantity("velocity_cos_mean"), rel, atol=1e-12)
    # no velocities: the order of the polarities
    still = dataclasses.replace(base, velocity=None)
    assert still.polar_order()[0] == pytest.approx(abs(np.exp(1j * base.theta).mean()), rel=1e-12)
    fig = S.draw_phase_snapshots({"flocking liquid": flock, "stationary solid": base},
                                 phi={"flocking liquid": (0.42, 0.015)})
    texts = [t.get_text() for a in fig.axes for t in a.texts]
    assert any(f"P = {P:.2f} (this frame)" in t and "φ = 0.42 ± 0.015 (run mean)" in t for t in texts)
    assert sum("(this frame)" in t for t in texts) == 2
