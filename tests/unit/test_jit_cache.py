"""The engine's JIT cache follows its sources (spvmpi.engine.jit): after an edit of one engine
module, a cached kernel of *another* module that calls it is recompiled, where Numba's own
cache (keyed on the caller's file alone) would keep running the old callee.

Each case copies the package source to a tmp dir, adds two tiny modules (a callee and a cached
caller in another file), imports and calls the caller in a fresh subprocess, edits the callee,
and calls again in a second subprocess. Only ``spvmpi.engine.jit`` is compiled, never the
engine's own kernels, so each subprocess takes about a second.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import spvmpi

PKG = Path(spvmpi.__file__).resolve().parent

CALLEE = """from spvmpi.engine.jit import kernel


@kernel
def rate():
    return {value}
"""
CALLER = """from spvmpi.engine.jit import kernel
from spvmpi.engine._probe_callee import rate


@kernel
def doubled():
    return 2.0 * rate()
"""
PLAIN_CALLEE = CALLEE.replace("from spvmpi.engine.jit import kernel", "from numba import njit") \
    .replace("@kernel", "@njit(cache=True)")
PLAIN_CALLER = CALLER.replace("from spvmpi.engine.jit import kernel", "from numba import njit") \
    .replace("@kernel", "@njit(cache=True)")


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "src"
    shutil.copytree(PKG, root / "spvmpi", ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return root


def _call(root: Path, cache: Path | None = None) -> float:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    env["PYTHONPATH"] = str(root)
    code = ("import spvmpi.engine._probe_caller as c, spvmpi.engine.jit as j; "
            "assert j.__file__.startswith(%r), j.__file__; print(c.doubled())" % str(root))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return float(out.stdout.split()[-1])


def _case(root: Path, callee: str, caller: str, cache: Path | None = None) -> tuple[float, float]:
    engine = root / "spvmpi" / "engine"
    (engine / "_probe_callee.py").write_text(callee.format(value="1.5"))
    (engine / "_probe_caller.py").write_text(caller)
    first = _call(root, cache)
    (engine / "_probe_callee.py").write_text(callee.format(value="4.0"))  # same size, other value
    return first, _call(root, cache)


@pytest.mark.parametrize("cache", ["in_tree", "NUMBA_CACHE_DIR"])
def test_an_edited_engine_module_recompiles_a_cached_caller_in_another_module(tmp_path, cache):
    root = _copy(tmp_path)
    first, second = _case(root, CALLEE, CALLER, tmp_path / "cache" if cache != "in_tree" else None)
    assert (first, second) == (3.0, 8.0)
    if cache == "in_tree":  # the older sources' folder was removed, the current one is there
        folders = sorted(p.name for p in (root / "spvmpi" / "engine" / "__pycache__").glob("spvmpi-engine-*"))
        assert len(folders) == 1
    else:
        assert len(list((tmp_path / "cache").glob("spvmpi-engine-*"))) == 2


def test_numbas_own_cache_keeps_the_old_callee_the_problem_the_guard_solves(tmp_path):
    """The control: plain ``njit(cache=True)`` in the same two files gives the stale 3.0 after
    the edit (Numba's documented limitation). Should a Numba version fix it, this test says so."""
    root = _copy(tmp_path)
    first, second = _case(root, PLAIN_CALLEE, PLAIN_CALLER)
    if second == 8.0:
        pytest.skip("this Numba invalidates caches across files by itself")
    assert (first, second) == (3.0, 3.0)


def test_the_digest_covers_every_engine_source(tmp_path):
    from spvmpi.engine import jit

    root = _copy(tmp_path)
    engine = root / "spvmpi" / "engine"
    before = jit.sources_digest(engine)
    assert before == jit.sources_digest(engine)
    for name in ("kinematics.py", "steps.py", "dynamics.py"):
        p = engine / name
        p.write_text(p.read_text() + "\n# edited\n")
        after = jit.sources_digest(engine)
        assert after != before
        before = after
