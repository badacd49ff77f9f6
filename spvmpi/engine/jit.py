"""The Numba JIT flags of every kernel, in one place, and a cache that follows the engine's sources.

``@kernel`` (or ``@kernel(inline="always")``) is ``numba.njit`` with ``cache=True`` and
``error_model="numpy"`` (a division by zero gives inf/nan as in numpy, no Python exception
check in the loops).

Numba invalidates a cached function only when *its own* source file changes: a cached step loop
keeps calling the machine code of an older ``kinematics.py`` or ``steps.py`` it was compiled
with (Numba's documented cache limitation, "changes in other files are not recognised"). So
every kernel's cache goes to a folder named after a digest of all the engine's sources
(:func:`sources_digest`): an edit of any engine module gives a new folder, and every kernel
is compiled afresh from the current code. The folder is ``<base>/spvmpi-engine-<digest>``
with ``<base>`` the ``NUMBA_CACHE_DIR`` when set, else ``spvmpi/engine/__pycache__`` (where
older digests' folders are removed), else ``~/.cache/spvmpi`` when the package folder is
read-only. Only the cache location changes: the compiled code and its results are the same.
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
from pathlib import Path

import numba
from numba import njit

__all__ = ["kernel", "sources_digest", "cache_dir", "FLAGS"]

#: the flags of every kernel
FLAGS = {"cache": True, "error_model": "numpy"}
PREFIX = "spvmpi-engine-"
ENGINE = Path(__file__).resolve().parent


def sources_digest(folder: Path = ENGINE) -> str:
    """sha256 (first 16 hex digits) of the names and bytes of every ``*.py`` in ``folder``."""
    h = hashlib.sha256()
    for p in sorted(folder.glob("*.py")):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK)


@functools.lru_cache(maxsize=None)
def cache_dir() -> str:
    """The cache folder of this engine's sources (created; see the module docstring)."""
    name = PREFIX + sources_digest()
    user = os.environ.get("NUMBA_CACHE_DIR") or numba.config.CACHE_DIR
    if user:
        return str(Path(user) / name)
    own = ENGINE / "__pycache__"
    if _writable(own):
        for old in own.glob(PREFIX + "*"):  # older sources of this very tree
            if old.name != name:
                shutil.rmtree(old, ignore_errors=True)
        return str(own / name)
    return str(Path.home() / ".cache" / "spvmpi" / name)


def _compile(fn, options):
    """``njit`` with the flags, its cache locator pointed at :func:`cache_dir` while the
    dispatcher is made (Numba reads ``config.CACHE_DIR`` then and keeps the path)."""
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = cache_dir()
    try:
        return njit(**{**FLAGS, **options})(fn)
    finally:
        numba.config.CACHE_DIR = saved


def kernel(fn=None, **options):
    """``@kernel`` or ``@kernel(inline="always", ...)``: a jitted, cached engine kernel."""
    if fn is None:
        return lambda f: _compile(f, options)
    return _compile(fn, options)
