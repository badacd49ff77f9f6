"""spvmpi: the polar self-propelled Voronoi model of confluent tissues.

Giavazzi et al. 2018, "Flocking transitions in confluent tissues". Units: length √A0,
time 1/(μ K_A A0).
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("spvmpi")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.1.0+src"

from .params import ModelParams  # noqa: E402
from .tissue import Tissue  # noqa: E402

__all__ = ["ModelParams", "Tissue", "__version__"]
