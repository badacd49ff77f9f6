"""Shared pytest setup.

* Put the source tree of this checkout first on ``sys.path`` so ``import spvmpi`` tests the code
  next to these tests (not an installed copy from another checkout).
* Put ``tests/validation`` on the path: it holds ``engine_reference.py``, the independent
  (numpy/scipy) reference computations that the engine tests compare against; and ``tests``
  itself, for ``engine_invariants.py`` (the invariants every tier checks).
"""
import os
import sys

_TESTS = os.path.dirname(os.path.abspath(__file__))
_ROOT = os.path.dirname(_TESTS)
for _p in (os.path.join(_TESTS, "validation"), _TESTS, _ROOT):
    if _p not in sys.path:
        sys.path.insert(0, _p)
