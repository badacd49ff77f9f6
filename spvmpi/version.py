"""The installed spvmpi's version: from the package metadata (setuptools-scm: the git tag, else
0.1.devN+g<commit>), ``0.1.0+src`` when running from a source tree that was never installed."""
from importlib.metadata import PackageNotFoundError, version as _version

__all__ = ["__version__"]

try:
    __version__ = _version("spvmpi")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.1.0+src"
