"""spvmpi: the polar self-propelled Voronoi model of confluent tissues.

Giavazzi et al. 2018, "Flocking transitions in confluent tissues". Units: length √A0,
time 1/(μ K_A A0).

``Tissue`` (and with it Numba) is imported on first use, so that the command line can set
thread caps and the JIT cache folder before Numba starts. ``write_gsd(tissue, path)`` /
``read_gsd(path)`` write a tissue as a one-frame GSD file and read it back, bit for bit
(:mod:`spvmpi.io.gsd`).
"""
from importlib.metadata import PackageNotFoundError, version as _version
from pathlib import Path as _Path

# The theory and analysis subpackages live in the top-level folders theory/ and analysis/ of the
# source tree; an install maps them into this package (pyproject.toml, package-dir). When this
# package is imported from a source checkout (for example `python -m pytest` in the repository
# root, which puts the root first on sys.path), the root is added to the search path of this
# package so that spvmpi.theory and spvmpi.analysis resolve to those folders there too.
_tree = _Path(__file__).resolve().parent.parent
if not (_Path(__file__).parent / "theory").is_dir() and (_tree / "pyproject.toml").is_file() \
        and (_tree / "theory" / "__init__.py").is_file():
    __path__.append(str(_tree))

try:
    __version__ = _version("spvmpi")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.1.0+src"

from spvmpi.engine.params import ModelParams  # noqa: E402  (no Numba)

__all__ = ["ModelParams", "Tissue", "SimulationError", "write_gsd", "read_gsd", "results", "curves",
           "__version__"]


def __getattr__(name):
    if name in ("Tissue", "SimulationError"):
        from spvmpi.engine import tissue

        return getattr(tissue, name)
    if name in ("write_gsd", "read_gsd"):  # spvmpi.io.gsd: a tissue to a GSD file and back
        from spvmpi.io import gsd

        return {"write_gsd": gsd.tissue_to_gsd, "read_gsd": gsd.tissue_from_gsd}[name]
    if name in ("results", "curves"):  # pandas is imported only when a table is made
        from spvmpi import tables

        return getattr(tables, name)
    raise AttributeError(f"module 'spvmpi' has no attribute {name!r}")
