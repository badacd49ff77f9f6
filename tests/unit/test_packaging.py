"""The install puts theory and analysis inside the spvmpi namespace (issue 12).

No top-level ``theory`` or ``analysis`` package is installed, so a user's own ``analysis/``
folder in the working directory cannot shadow the package's analysis.
"""
from __future__ import annotations

import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def test_distribution_installs_no_top_level_theory_or_analysis():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        pytest.skip("tomllib needs Python >= 3.11")
    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    assert all(name == "spvmpi" or name.startswith("spvmpi.") for name in declared), declared
    top_level = metadata.distribution("spvmpi").read_text("top_level.txt")
    if top_level is not None:  # the installed (or freshly built) metadata
        assert set(top_level.split()) == {"spvmpi"}


def test_subpackages_resolve_inside_the_namespace():
    import spvmpi.analysis
    import spvmpi.theory

    assert Path(spvmpi.theory.__file__).parent.name == "theory"
    assert Path(spvmpi.analysis.__file__).parent.name == "analysis"


def test_analyze_ignores_a_users_own_analysis_package(tmp_path):
    """`spvmpi analyze` from a folder holding an unrelated (broken) analysis/ package."""
    user = tmp_path / "work"
    (user / "analysis").mkdir(parents=True)
    (user / "analysis" / "__init__.py").write_text("raise ImportError('the user\\'s own analysis package')\n")
    (user / "theory").mkdir()
    (user / "theory" / "__init__.py").write_text("raise ImportError('the user\\'s own theory package')\n")
    job = user / "tiny.toml"
    job.write_text((REPO / "jobs" / "test_tiny.toml").read_text()
                   .replace('n_cells = [16, 25]', 'n_cells = [16]')
                   .replace('output = "runs/test_tiny"', 'output = "run"'))
    run = subprocess.run([sys.executable, "-m", "spvmpi", "run", "tiny.toml", "--no-mpi", "--quiet"],
                         cwd=user, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    out = subprocess.run([sys.executable, "-m", "spvmpi", "analyze", "run"],
                         cwd=user, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "not available" not in out.stderr
    assert (user / "run" / "analysis").is_dir()
    theory = subprocess.run([sys.executable, "-m", "spvmpi", "theory", "--format", "json"],
                            cwd=user, capture_output=True, text=True, timeout=600)
    assert theory.returncode == 0, theory.stderr
    assert theory.stdout.lstrip().startswith("[")
