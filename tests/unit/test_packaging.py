"""The install puts theory and analysis inside the spvmpi namespace (issue 12).

No top-level ``theory`` or ``analysis`` package is installed, so a user's own ``analysis/``
folder in the working directory cannot shadow the package's analysis.
"""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _source_packages() -> list[str]:
    """Every package of the source tree under its installed name: spvmpi/ and its subfolders
    with an __init__.py, theory/ and analysis/ (and their subfolders) inside spvmpi."""
    out = []
    for folder, name in (("spvmpi", "spvmpi"), ("theory", "spvmpi.theory"), ("analysis", "spvmpi.analysis")):
        root = REPO / folder
        out += [".".join([name, *p.parent.relative_to(root).parts]) for p in sorted(root.rglob("__init__.py"))]
    return out


def test_distribution_installs_no_top_level_theory_or_analysis():
    top_level = metadata.distribution("spvmpi").read_text("top_level.txt")
    if top_level is not None:  # the installed (or freshly built) metadata
        assert set(top_level.split()) == {"spvmpi"}


def test_every_package_of_the_source_tree_is_discovered_and_importable():
    """setup.py finds the packages (none listed by hand): each folder of the tree is there
    under its installed name, spvmpi.studies.accuracy included."""
    names = _source_packages()
    assert {"spvmpi.studies.accuracy", "spvmpi.io", "spvmpi.refine", "spvmpi.theory"} <= set(names)
    missing = [n for n in names if importlib.util.find_spec(n) is None]
    assert not missing, missing


def test_the_source_root_is_no_second_copy_of_the_package():
    """No search-path addition makes the package importable twice (spvmpi.spvmpi.engine was)."""
    import spvmpi

    assert importlib.util.find_spec("spvmpi.spvmpi") is None
    assert all(Path(p).resolve() != REPO for p in spvmpi.__path__)


@pytest.mark.skipif(os.environ.get("SPVMPI_TEST_INSTALLED") != "1", reason="CI (.ci/run) tests the installed wheel")
def test_the_suite_runs_against_the_installed_copy():
    import spvmpi
    import spvmpi.analysis
    import spvmpi.theory

    for mod in (spvmpi, spvmpi.theory, spvmpi.analysis):
        assert REPO not in Path(mod.__file__).resolve().parents, (mod.__name__, mod.__file__)
    assert all(Path(p or ".").resolve() != REPO for p in sys.path), "the source root is on sys.path"


def test_readme_test_command_is_the_one_ci_runs():
    readme = (REPO / "README.md").read_text()
    command = "pip install '.[test]' && python -P -m pytest -q"
    assert command in readme and command in (REPO / ".ci" / "run").read_text()


def test_python_versions_claimed_are_those_tested():
    """requires-python starts at 3.11 (CI's version; tomllib is in its standard library, so no
    tomli fallback is needed nor declared)."""
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert project["requires-python"].startswith(">=3.11")
    assert not any(d.startswith("tomli") for d in project["dependencies"])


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
