"""The API reference (docs/api, Sphinx autodoc + napoleon) builds from the docstrings with
warnings as errors, and documents the user-facing API the README shows."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_api_reference_builds_without_warnings(tmp_path):
    out = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q",
                          "-b", "html", str(ROOT / "docs" / "api"), str(tmp_path)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    html = {p.stem: p.read_text() for p in tmp_path.glob("*.html")}
    for page, names in {"engine": ["Tissue.advance", "Tissue.cell_polygons", "ModelParams"],
                        "analysis": ["draw_tissue", "draw_phase_diagram", "write_movie"],
                        "tables": ["results", "curves"],
                        "theory": ["normal_modes.predict", "mode_sums"]}.items():
        for name in names:
            assert name in html[page], (page, name)
