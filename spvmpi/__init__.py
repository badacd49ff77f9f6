"""spvmpi: the polar self-propelled Voronoi model of confluent tissues.

Giavazzi et al. 2018, "Flocking transitions in confluent tissues". Units: length √A0,
time 1/(μ K_A A0).

``Tissue`` (and with it Numba) is imported on first use, so that the command line can set
thread caps and the JIT cache folder before Numba starts. ``write_gsd(tissue, path)`` /
``read_gsd(path)`` write a tissue as a one-frame GSD file and read it back, bit for bit
(:mod:`spvmpi.io.gsd`).
"""
from spvmpi.engine.params import ModelParams  # (no Numba)
from spvmpi.version import __version__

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
