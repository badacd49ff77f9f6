"""spvmpi: the polar self-propelled Voronoi model of confluent tissues.

Giavazzi et al. 2018, "Flocking transitions in confluent tissues". Units: length √A0,
time 1/(μ K_A A0).

``Tissue`` (and with it Numba) is imported on first use, so that the command line can set
thread caps and the JIT cache folder before Numba starts.
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("spvmpi")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.1.0+src"

from .params import ModelParams  # noqa: E402  (no Numba)

__all__ = ["ModelParams", "Tissue", "SimulationError", "__version__"]


def __getattr__(name):
    if name in ("Tissue", "SimulationError"):
        from . import tissue

        return getattr(tissue, name)
    raise AttributeError(f"module 'spvmpi' has no attribute {name!r}")
