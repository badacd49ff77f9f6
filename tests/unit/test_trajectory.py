"""GSD in and out (spvmpi.io.gsd, spvmpi export): a real tiny run exported and read back
with gsd.hoomd, Voronoi areas from the file by scipy, and a bit-identical Tissue round trip."""
import json

import numpy as np
import pytest

gsd_hoomd = pytest.importorskip("gsd.hoomd")

import spvmpi  # noqa: E402
from spvmpi import ModelParams, Tissue  # noqa: E402
from spvmpi.ensemble.taskfile import read_task  # noqa: E402
from spvmpi.export import main as export_main  # noqa: E402
from spvmpi.io.gsd import read_frames, tissue_from_gsd, tissue_to_gsd  # noqa: E402
from toolchain_run import make_tiny_run  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    base = tmp_path_factory.mktemp("traj")
    run = make_tiny_run(base)
    assert export_main([str(run), "--format", "gsd", "--out", str(base / "gsd")]) == 0
    return run, base / "gsd"


def test_export_one_file_per_task_at_true_steps(exported):
    run, out = exported
    tasks = sorted((run / "tasks").glob("*.h5"))
    files = sorted(out.glob("*.gsd"))
    assert [f.stem for f in files] == [t.stem for t in tasks] and len(files) == 4
    for t in tasks:
        task = read_task(t)
        fr, eq = task["frames"], task["attrs"]["equilibration_steps"]
        L = task["attrs"]["box_size"]
        with gsd_hoomd.open(str(out / f"{t.stem}.gsd"), "r") as traj:
            assert len(traj) == len(fr["step"])
            steps = np.array([f.configuration.step for f in traj], dtype=np.int64)
            assert np.array_equal(steps - eq, fr["step"])  # log-spaced, not 0, 1, 2, ...
            assert len(np.unique(np.diff(fr["step"]))) > 1
            for k, f in enumerate(traj):
                assert f.configuration.dimensions == 2
                assert np.allclose(f.configuration.box, [L, L, 0, 0, 0, 0])
                p = f.particles.position.astype(np.float64)
                assert np.all(p[:, :2] >= -L / 2) and np.all(p[:, :2] < L / 2) and np.all(p[:, 2] == 0)
                # wrapped position + images = the task's unwrapped frame (float32 precision)
                u = p[:, :2] + L / 2 + L * f.particles.image[:, :2]
                assert np.allclose(u, fr["positions"][k], rtol=0, atol=2e-6 * L)
                q = f.particles.orientation.astype(np.float64)
                assert np.allclose(q[:, 0], np.cos(fr["theta"][k] / 2), atol=1e-6)
                assert np.allclose(q[:, 3], np.sin(fr["theta"][k] / 2), atol=1e-6)
        back = read_frames(out / f"{t.stem}.gsd")  # the float64 log: bit for bit
        assert np.array_equal(back["positions"], fr["positions"])
        assert np.array_equal(back["theta"], fr["theta"])


def _scipy_periodic_areas(x, L):
    """Voronoi cell areas of points in a periodic square box, from scipy.spatial.Voronoi of the
    points and their 8 periodic images (independent of the spvmpi engine)."""
    from scipy.spatial import Voronoi

    x = np.mod(x, L)
    shifts = np.array([(i, j) for i in (0, -1, 1) for j in (0, -1, 1)], dtype=np.float64) * L
    vor = Voronoi(np.concatenate([x + s for s in shifts]))
    areas = np.empty(len(x))
    for i in range(len(x)):
        poly = vor.vertices[vor.regions[vor.point_region[i]]]
        c = poly.mean(axis=0)
        poly = poly[np.argsort(np.arctan2(poly[:, 1] - c[1], poly[:, 0] - c[0]))]
        areas[i] = 0.5 * abs(np.dot(poly[:, 0], np.roll(poly[:, 1], -1))
                             - np.dot(poly[:, 1], np.roll(poly[:, 0], -1)))
    return areas


def test_voronoi_areas_from_gsd_match_engine(exported):
    _, out = exported
    f = sorted(out.glob("*.gsd"))[-1]
    with gsd_hoomd.open(str(f), "r") as traj:
        L = float(traj[0].configuration.box[0])
        for k in (0, len(traj) - 1):
            x = np.asarray(traj[k].log["particles/spvmpi/unwrapped_position"])
            ref = _scipy_periodic_areas(x, L)
            eng = tissue_from_gsd(f, frame=k).areas()
            assert np.allclose(ref.sum(), L * L, rtol=1e-12)
            np.testing.assert_allclose(eng, ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize("api", ["functions", "package"])
def test_tissue_round_trip_continues_bit_for_bit(tmp_path, api):
    p = ModelParams(p0=3.8, J=1.0)
    a = Tissue.random(25, seed=4)
    a.advance(p, 150, dt=0.01, seed=5)
    if api == "functions":
        b = tissue_from_gsd(tissue_to_gsd(a, tmp_path / "t.gsd"))
    else:
        b = spvmpi.read_gsd(spvmpi.write_gsd(a, tmp_path / "t.gsd"))
    assert b.step == a.step == 150
    ra = a.advance(p, 300, dt=0.01, seed=6, frame_steps=[200, 449])
    rb = b.advance(p, 300, dt=0.01, seed=6, frame_steps=[200, 449])
    assert np.array_equal(a.unwrapped_positions, b.unwrapped_positions)
    assert np.array_equal(a.theta, b.theta)
    assert np.array_equal(ra["frame_positions"], rb["frame_positions"])
    assert a.counters == b.counters


def test_foreign_frame_gives_a_fresh_tissue(tmp_path):
    """A GSD frame without the spvmpi state (another program's file) gives a tissue of its
    wrapped centres, polarities and step."""
    L = 5.0
    rng = np.random.default_rng(1)
    x = rng.uniform(-L / 2, L / 2, (25, 3)).astype(np.float32)
    x[:, 2] = 0
    th = rng.uniform(-np.pi, np.pi, 25)
    f = gsd_hoomd.Frame()
    f.configuration.step, f.configuration.dimensions = 77, 2
    f.configuration.box = [L, L, 0, 0, 0, 0]
    f.particles.N, f.particles.position = 25, x
    f.particles.orientation = np.stack([np.cos(th / 2), 0 * th, 0 * th, np.sin(th / 2)], 1).astype(np.float32)
    with gsd_hoomd.open(str(tmp_path / "h.gsd"), "w") as t:
        t.append(f)
    t = tissue_from_gsd(tmp_path / "h.gsd")
    assert t.step == 77 and t.box_size == L
    assert np.allclose(t.positions, x[:, :2] + L / 2, atol=1e-6)
    assert np.allclose(np.cos(t.theta), np.cos(th), atol=1e-6)
    with pytest.raises(ValueError, match="frame must be in"):
        tissue_from_gsd(tmp_path / "h.gsd", frame=3)


def _hand_made(path, x, L=5.0, orientation=True, box=None, theta=None):
    f = gsd_hoomd.Frame()
    f.configuration.step, f.configuration.dimensions = 3, 2
    f.configuration.box = box or [L, L, 0, 0, 0, 0]
    f.particles.N, f.particles.position = len(x), np.asarray(x, np.float32)
    if orientation:
        th = np.linspace(0.1, 1.0, len(x)) if theta is None else theta
        f.particles.orientation = np.stack([np.cos(th / 2), 0 * th, 0 * th, np.sin(th / 2)],
                                           1).astype(np.float32)
    with gsd_hoomd.open(str(path), "w") as t:
        t.append(f)
    return path


def _grid(n=16, L=4.0):
    g = (np.arange(4) + 0.5) * L / 4 - L / 2
    x = np.zeros((n, 3))
    x[:, :2] = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)[:n]
    return x


def test_frame_without_orientations_is_refused_unless_random_angles_are_asked(tmp_path):
    """gsd.hoomd fills a missing orientation chunk with the identity quaternion (θ = 0 for every
    cell): that must not pass silently as a polarised start."""
    x = _grid()
    path = _hand_made(tmp_path / "n.gsd", x, L=4.0, orientation=False)
    with pytest.raises(ValueError, match="stores no particle orientations.*theta_seed"):
        tissue_from_gsd(path)
    t = tissue_from_gsd(path, theta_seed=7)
    again = tissue_from_gsd(path, theta_seed=7)
    assert np.array_equal(t.theta, again.theta)
    assert np.all((t.theta >= 0) & (t.theta < 2 * np.pi)) and np.unique(t.theta).size == 16
    # with orientations stored, they are the polarities
    th = np.linspace(0.1, 1.0, 16)
    assert np.allclose(tissue_from_gsd(_hand_made(tmp_path / "o.gsd", x, L=4.0, theta=th)).theta,
                       th, atol=1e-6)


@pytest.mark.parametrize("box, match", [
    ([4.0, 4.0, 4.0, 0, 0, 0], "must be 2D"), ([4.0, 4.0, 0, 0.1, 0, 0], "must be 2D"),
    ([4.0, 5.0, 0, 0, 0, 0], "must be square")])
def test_a_box_that_is_not_the_2d_square_box_is_refused(tmp_path, box, match):
    path = _hand_made(tmp_path / "b.gsd", _grid(), box=box)
    with pytest.raises(ValueError, match=match):
        tissue_from_gsd(path)


@pytest.mark.parametrize("edit, match", [("nan", "is not finite"), ("same", "share the centre")])
def test_nan_or_coincident_centres_are_refused(tmp_path, edit, match):
    x = _grid()
    if edit == "nan":
        x[5, 0] = np.nan
    else:
        x[5] = x[2]
    with pytest.raises(ValueError, match=match):
        tissue_from_gsd(_hand_made(tmp_path / "c.gsd", x, L=4.0))


def test_export_bad_run_dir_exits_2(tmp_path, capsys):
    assert export_main([str(tmp_path / "nope")]) == 2
    assert "RUN_DIR" in capsys.readouterr().err
    assert export_main([str(tmp_path), "--format", "xyz"]) == 2
    assert not any(tmp_path.iterdir())


def test_edited_particles_win_over_the_stored_state(tmp_path):
    """A frame whose particles were moved in another program (the float64 log and the engine
    state are then stale) gives a tissue at the edited centres."""
    a = Tissue.random(16, seed=2)
    path = tissue_to_gsd(a, tmp_path / "a.gsd")
    with gsd_hoomd.open(str(path), "r") as t:
        f = t[0]
    pos, img = f.particles.position.copy(), f.particles.image.copy()
    pos[0, :2], img[0, :2] = [0.25, -0.5], 0
    f.particles.position, f.particles.image = pos, img
    with gsd_hoomd.open(str(tmp_path / "b.gsd"), "w") as t:
        t.append(f)
    b = tissue_from_gsd(tmp_path / "b.gsd")
    L = a.box_size
    assert np.allclose(b.positions[0], [0.25 + L / 2, -0.5 + L / 2], atol=1e-6)
    assert np.allclose(b.positions[1:], a.positions[1:], atol=2e-6 * L)
    assert np.array_equal(tissue_from_gsd(path).positions, a.positions)


@pytest.mark.parametrize("short", [40, 45])  # last frame at the final state / one frame added
def test_task_round_trip_run_export_gsd_continue_is_bit_identical(tmp_path, short):
    """run -> spvmpi export -> gsd.hoomd -> tissue_from_gsd + rng_from_gsd -> continue: the
    final state equals, bit for bit, that of a run of the longer production that never left."""
    from spvmpi.ensemble import jobspec, runner, taskfile
    from spvmpi.io.gsd import rng_from_gsd

    def job(prod, out):
        return jobspec.parse({"n_cells": [16], "p0": 3.8, "J": 1.0, "seed": 9, "equilibration_steps": 10,
                              "production_steps": prod, "series_every": 5, "observables": ["phi", "msd", "msd_theta"],
                              "frames": {"every": 20}, "output": str(tmp_path / out)})

    def run(spec):
        res = runner.run_job(spec, use_mpi=False, progress=False, install_signals=False)
        assert res["status"] == "complete"
        return taskfile.task_path(res["run_dir"], jobspec.expand(spec)[0].task_id)

    short_file, long_file = run(job(short, "short")), run(job(100, "long"))
    assert export_main([str(short_file.parent.parent), "--out", str(tmp_path / "gsd")]) == 0
    gsd_file = tmp_path / "gsd" / f"{short_file.stem}.gsd"
    frames = read_task(short_file)["frames"]
    with gsd_hoomd.open(str(gsd_file), "r") as traj:
        steps = [int(f.configuration.step) for f in traj]
        assert traj[-1].log["spvmpi/rng_state"].size and not traj[0].log["spvmpi/rng_state"].size
    assert steps[:len(frames["step"])] == list(frames["step"] + 10) and steps[-1] == 10 + short
    assert len(steps) == len(frames["step"]) + (short % 20 != 0)
    tissue, rng = tissue_from_gsd(gsd_file), rng_from_gsd(gsd_file)
    assert tissue.step == 10 + short and rng is not None
    tissue.advance(ModelParams(p0=3.8, J=1.0), 100 - short, dt=0.01, rng=rng)
    want = taskfile.read_state(long_file)
    got = tissue.state()
    assert set(got) == set(want) - {"rng_state"}
    for k in got:
        assert np.array_equal(got[k], want[k]), k
    assert json.loads(want["rng_state"]) == rng.bit_generator.state
