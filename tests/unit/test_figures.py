"""Figures for notebooks: no backend change on import, drawing into given axes, errors drawn,
titles with the parameters, font sizes from rcParams, unambiguous file names."""
import os
import subprocess
import sys

import matplotlib
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from spvmpi.analysis import figures as F

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_import_keeps_backend_and_pyplot_unloaded():
    code = ("import sys, matplotlib; b = matplotlib.get_backend(); "
            "import spvmpi.analysis.figures; "
            "assert matplotlib.get_backend() == b, (b, matplotlib.get_backend()); "
            "assert 'matplotlib.pyplot' not in sys.modules; print(b)")
    env = dict(os.environ, MPLBACKEND="svg")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "svg"


def _curves(n=3, sem=True):
    t = np.geomspace(0.01, 100, 25)
    return [dict(label=f"p0={3.5 + 0.1 * i:g}", t=t, value=(1 + i) * t, Dr=0.5,
                 sem=0.1 * (1 + i) * t if sem else None) for i in range(n)]


def _series():
    J = np.array([0.0, 1.0, 2.0])
    return [dict(label="N=100, p0=3.7", N=100, J=J, phi=np.array([0.1, 0.5, 0.9]),
                 phi_err=np.array([0.01, 0.05, 0.02]), chi=np.array([1.0, 3.0, 0.5]),
                 chi_err=np.array([0.1, 0.5, 0.1]))]


def _diagram():
    lab = np.array([["stationary solid", "stationary liquid"], ["flocking solid", "flocking liquid"]])
    return dict(N=100, p0=np.array([3.6, 4.0]), J=np.array([0.0, 2.0]), label=lab,
                solid_liquid=[dict(J=0.0, p0_c=3.8, err=0.05), dict(J=2.0, p0_c=None, err=None)],
                flocking_line=[dict(p0=3.6, J_c=1.0, err=0.2, at_edge=False)])


CASES = {
    "phase_diagram": (1, lambda ax: F.draw_phase_diagram(_diagram(), ax=ax)),
    "msd": (1, lambda ax: F.draw_msd(_curves(), D0=1.0, ax=ax, N=100, J=2.0)),
    "vicsek": (2, lambda ax: F.draw_vicsek(_series(), ax=ax)),
    "cage": (2, lambda ax: F.draw_cage(_curves(), [3.5, 3.6, 3.7], [0.1, 0.5, 1.0], ax=ax,
                                       inv_tau_err=[0.01, 0.05, 0.1], N=100, J=0.0)),
    "overlap_alpha2": (2, lambda ax: F.draw_overlap_alpha2(_curves(), _curves(), ax=ax, N=100, J=2.0)),
    "msd_theta_chi4": (2, lambda ax: F.draw_msd_theta_chi4(_curves(), _curves(), ax=ax, N=100, J=2.0)),
    "maps": (3, lambda ax: F.draw_maps(np.ones((4, 4, 2)), 1.0, np.arange(-2.0, 3.0),
                                       np.eye(5), title="N = 100, J = 2", ax=ax)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_draws_into_given_axes(name):
    n, draw = CASES[name]
    fig = Figure()
    axs = fig.subplots(1, n, squeeze=False)[0]
    got = draw(axs[0] if n == 1 else list(axs))
    assert got is fig
    for a in axs:
        assert a.lines or a.collections or a.images
    assert "N = 100" in " ".join(a.get_title() for a in axs)
    # without ax: a new plain Figure (no pyplot figure manager)
    assert isinstance(draw(None), Figure)


def test_errors_are_drawn_as_bands_and_bars():
    fig = F.draw_msd(_curves(2), N=100, J=1.0)
    bands = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    assert len(bands) == 2
    assert not [c for c in F.draw_msd(_curves(2, sem=False)).axes[0].collections
                if isinstance(c, PolyCollection)]
    fig = F.draw_vicsek(_series())
    assert fig.axes[0].containers and fig.axes[0].containers[0].has_yerr
    assert "J = 1" in F.draw_msd(_curves(1), N=100, J=1.0).axes[0].get_title()


def test_font_sizes_follow_rcparams():
    with matplotlib.rc_context({"legend.fontsize": 13.0, "axes.titlesize": 17.0}):
        ax = F.draw_msd(_curves(2), N=100, J=1.0).axes[0]
        assert {t.get_fontsize() for t in ax.get_legend().get_texts()} == {13.0}
        assert ax.title.get_fontsize() == 17.0


def test_wrong_number_of_axes_is_refused():
    fig = Figure()
    with pytest.raises(ValueError, match="sequence of 2 Axes"):
        F.draw_vicsek(_series(), ax=fig.subplots())


def test_file_names_cannot_be_misread(tmp_path):
    assert F.stem("maps", N=100, p0=3.7, J=1.0) == "maps_N=100_p0=3.7_J=1"
    assert F.stem("maps", J=-0.5) == "maps_J=-0.5"
    w = F.plot_msd(_curves(), tmp_path / F.stem("msd", N=100, J=2.0), N=100, J=2.0)
    assert [p.name for p in w] == ["msd_N=100_J=2.png", "msd_N=100_J=2.pdf"]
    assert F.plot_vicsek([], tmp_path / "none") == []


def test_map_cells_on_a_non_uniform_grid_end_at_the_sampled_range():
    J = np.array([0.0, 0.5, 1.5, 4.0])  # the demo's J grid
    e = F.cell_edges(J)
    np.testing.assert_allclose(e, [0.0, 0.25, 1.0, 2.75, 4.0])
    assert np.all((e[:-1] <= J) & (J <= e[1:]))  # every value inside its own cell
    assert e[-1] - e[-2] == (J[-1] - J[-2]) / 2  # the last row is not stretched
    np.testing.assert_allclose(F.cell_edges([3.8]), [3.3, 4.3])
    with pytest.raises(ValueError, match="strictly increasing"):
        F.cell_edges([1.0, 1.0])


def test_one_phase_scheme_for_every_phase_diagram():
    from matplotlib.colors import to_hex

    fig = F.draw_phase_diagram(_diagram())
    ax = fig.axes[0]
    got = {c.get_label(): (to_hex(c.get_facecolor()[0]), c.get_paths()[0]) for c in ax.collections
           if c.get_label() in F.PHASES}
    assert set(got) == set(F.PHASES)
    markers = {name: s.marker for name, s in F.PHASES.items()}
    assert len(set(markers.values())) == 4 and len({s.colour for s in F.PHASES.values()}) == 4
    for name, (colour, _) in got.items():
        assert colour == F.PHASES[name].colour
    leg = ax.get_legend()  # outside the data: anchored right of the axes
    assert leg is not None and leg.get_bbox_to_anchor().x0 >= ax.get_window_extent().x1 - 1


def test_cage_plateau_on_log_axes_and_every_line_labelled():
    fig = F.draw_cage(_curves(), [3.5, 3.6, 3.7], [0.1, 0.5, 1.0], N=100, J=0.0)
    a1, a2 = fig.axes
    assert a1.get_xscale() == a1.get_yscale() == "log"  # the MSS_nn plateau
    labels = a2.get_legend_handles_labels()[1]
    assert any("tau_{free}" in s for s in labels) and any("p_0^*" in s for s in labels)
    assert "J = 0" in a2.get_title() and "N = 100" in a2.get_title()
    fig = F.draw_msd_theta_chi4(_curves(), _curves(), N=100, J=2.0)
    shown = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]  # one legend, both panels
    assert any("2D_rt" in s for s in shown) and any(s.startswith("p0=") for s in shown)
