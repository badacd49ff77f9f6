"""End to end: synthetic task files in the documented layout -> analyze_run -> json, md, figures."""

import json
import time

import h5py
import numpy as np
import pytest

from spvmpi.analysis.load import RunError, iter_tasks, open_run
from spvmpi.analysis.pipeline import AnalysisConfig, analyze_run, main
from spvmpi.analysis.schedule import frame_schedule
from spvmpi.analysis.synthetic import write_synthetic_run


def small_run(tmp_path, **kw):
    args = dict(p0s=(3.6, 4.0), Js=(0.0, 1.0, 2.0), n_cells=36, replicas=2,
                frame_steps=frame_schedule(4000, 1000, 1000, 4), n_series=600, seed=3)
    args.update(kw)
    return write_synthetic_run(tmp_path / "run", **args)


def test_loader_streams_attrs_and_arrays(tmp_path):
    paths = small_run(tmp_path, p0s=(3.6,), Js=(0.0,), replicas=1)
    run = open_run(tmp_path / "run")
    assert len(run) == 1 and run.summary is None
    (tmp_path / "run" / "summary.json").write_text(json.dumps({"n_tasks": 1}))
    assert open_run(tmp_path / "run").summary == {"n_tasks": 1}
    h = next(iter_tasks(tmp_path / "run"))
    assert h.path == paths[0] and h.ok
    assert h.attrs["n_cells"] == 36 and h.attrs["p0"] == 3.6
    # attribute conversion is taskfile's: numeric arrays stay arrays, string arrays become lists
    assert isinstance(h.attrs["grid_index"], np.ndarray) and isinstance(h.attrs["observables"], list)
    assert h.contents() == {"series": ["energy", "phi", "q", "speed", "step"],
                            "frames": ["positions", "step", "theta"]}
    st = h.frame_steps()
    assert st.dtype == np.int64 and st[0] == 0
    fr = h.frames(("theta",))
    assert set(fr) == {"step", "theta"} and fr["theta"].shape == (st.size, 36)
    assert h.series(["phi"]).keys() == {"step", "phi"}


def test_run_errors(tmp_path):
    with pytest.raises(RunError, match="does not exist"):
        open_run(tmp_path / "nope")
    (tmp_path / "empty" / "tasks").mkdir(parents=True)
    with pytest.raises(RunError, match="no task files"):
        open_run(tmp_path / "empty")
    (tmp_path / "notasks").mkdir()
    with pytest.raises(RunError, match="no tasks/ folder"):
        open_run(tmp_path / "notasks")


def test_main_bad_input_exit_code(tmp_path, capsys):
    assert main([str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert "error" in err and "does not exist" in err
    (tmp_path / "e" / "tasks").mkdir(parents=True)
    assert main([str(tmp_path / "e")]) == 2
    assert "no task files" in capsys.readouterr().err


def test_analyze_run_end_to_end(tmp_path):
    small_run(tmp_path)
    # one failed task is reported and skipped
    with h5py.File(tmp_path / "run" / "tasks" / "zz_failed.h5", "w") as h:
        h.attrs.update(dict(task_id="zz_failed", status="failed", reason="test", p0=3.6, J=0.0,
                            n_cells=36, dt=0.01))
    t0 = time.process_time()
    # PNG only to keep the test fast (matplotlib saves cost ~0.3 s each here); PDF output is
    # checked in test_figures_png_and_pdf
    assert main([str(tmp_path / "run"), "--formats", "png"]) == 0
    elapsed = time.process_time() - t0
    out = tmp_path / "run" / "analysis"
    res = json.loads((out / "analysis.json").read_text())
    assert res["n_tasks"] == 13 and res["n_failed"] == 1
    assert any("zz_failed" in n for n in res["notes"])
    pts = {(p["p0"], p["J"]): p for p in res["points"]}
    assert len(pts) == 6 and all(p["n_replicas"] == 2 for p in pts.values())
    # phases built into the synthetic data
    assert pts[(3.6, 0.0)]["phase"] == "stationary solid"
    assert pts[(4.0, 0.0)]["phase"] == "stationary liquid"
    assert pts[(3.6, 2.0)]["phase"] == "flocking solid"
    assert pts[(4.0, 2.0)]["phase"] == "flocking liquid"
    # the liquid diffuses with D = 0.2 -> D_self = 0.2 (1 - 1/36)/D0, D0 = 1; replica error
    liq = pts[(4.0, 0.0)]
    assert abs(liq["d_self"] - 0.2 * 35 / 36) < 4 * liq["d_self_err"] + 0.02
    assert pts[(3.6, 0.0)]["d_self"] < 1e-3
    dg = res["diagrams"]["36"]
    assert dg["solid_liquid"] and all(3.6 < r["p0_c"] < 4.0 for r in dg["solid_liquid"])
    assert len(dg["flocking_line"]) == 2
    for stem in ("phase_diagram_N36", "msd_N36", "vicsek", "cage_N36", "overlap_alpha2_N36",
                 "msd_theta_chi4_N36"):
        assert (out / f"{stem}.png").stat().st_size > 1000, stem
        assert not (out / f"{stem}.pdf").exists()
    maps = sorted(f.name for f in out.glob("maps_*.png"))
    assert maps and all(f.startswith("maps_N=36_p0=") and "-" not in f for f in maps), maps
    md = (out / "analysis.md").read_text()
    assert "flocking liquid" in md and "Transition lines" in md
    with h5py.File(out / "curves.h5") as h:
        g = h["N36_p0=4_J=0"]  # analysis.pipeline.point_name
        assert set(g) >= {"msd", "msd_theta", "alpha2", "mss_nn", "Q", "chi4"}
        assert g["mss_nn/lag_steps"][0] == 0
    # CPU time (wall time is inflated when other jobs share the 2 cores): about 4 s measured,
    # 3 s of it in matplotlib
    assert elapsed < 15


def test_series_only_run_degrades_gracefully(tmp_path):
    small_run(tmp_path, with_frames=False)
    res = analyze_run(tmp_path / "run", config=AnalysisConfig(n_boot=20, figure_formats=("png",)))
    assert any("no frames" in n for n in res["notes"])
    assert any("figure msd skipped" in n for n in res["notes"])
    pts = res["points"]
    assert all("d_self" not in p for p in pts) and all("phi" in p for p in pts)
    # without D_self the solid/liquid call falls back to q: p0 = 3.6 has q = 3.70 -> solid
    lab = {(p["p0"], p["J"]): p["phase"] for p in pts}
    assert lab[(3.6, 0.0)] == "stationary solid" and lab[(4.0, 2.0)] == "flocking liquid"
    assert (tmp_path / "run" / "analysis" / "vicsek.png").exists()


def test_figures_png_and_pdf(tmp_path):
    from spvmpi.analysis import figures

    t = np.geomspace(0.01, 100, 30)
    w = figures.plot_msd([dict(label="x", t=t, value=t, sem=None)], tmp_path / "m_p0-3.5")
    assert [p.name for p in w] == ["m_p0-3.5.png", "m_p0-3.5.pdf"]
    assert all(p.stat().st_size > 1000 for p in w)
    assert figures.plot_msd([], tmp_path / "none") == []
    assert figures.plot_maps(None, 1.0, None, None, tmp_path / "none") == []


@pytest.mark.parametrize("option, value", [("--delta", "-1"), ("--tau-alpha", "nan"),
                                           ("--D0", "inf"), ("--formats", "xyz"), ("--jobs", "0")])
def test_main_refuses_bad_option_values(tmp_path, capsys, option, value):
    small_run(tmp_path, p0s=(3.6,), Js=(0.0,), replicas=1)
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "run"), f"{option}={value}", "--no-figures"])
    assert exc.value.code == 2
    assert option in capsys.readouterr().err
    assert not (tmp_path / "run" / "analysis").exists()


def test_main_unwritable_output_is_one_line_exit_2(tmp_path, capsys):
    small_run(tmp_path, p0s=(3.6,), Js=(0.0,), replicas=1)
    assert main([str(tmp_path / "run"), "--out", "/dev/null/x", "--no-figures", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write" in err[0]


def test_parallel_analysis_equals_serial(tmp_path, capsys):
    """--jobs K analyses the files on K processes; the result does not depend on K."""
    small_run(tmp_path, replicas=2)
    run = tmp_path / "run"
    assert main([str(run), "--out", str(tmp_path / "a1"), "--no-figures", "--quiet"]) == 0
    assert main([str(run), "--out", str(tmp_path / "a2"), "--no-figures", "--jobs", "2"]) == 0
    out = capsys.readouterr()
    assert "analysed 12/12 task files" in out.err and "ETA" in out.err
    assert "12 of 12 task files" in out.out
    r1 = json.loads((tmp_path / "a1" / "analysis.json").read_text())
    r2 = json.loads((tmp_path / "a2" / "analysis.json").read_text())
    r1.pop("out_dir"), r2.pop("out_dir")
    assert r1 == r2
