"""Registry of named results: every derived expression with its model, assumptions, the paper's
printed forms and the sympy verdicts.

Each derivation module declares its own results in a small ``declare()`` function (keyword
`Result` records next to the derivations); this module only lists the modules, in a fixed order.
`all_results()` returns every result, `get(name)` one, `names()` the keys. The printed forms are
the transcriptions of theory.printed (re-exported here under their old names).

Adding a result: add a `Result(name=..., ...)` to the ``declare()`` of its module; adding a topic:
give the new module a ``declare()`` and add it to TOPICS.
"""
from __future__ import annotations

import functools
import importlib

from spvmpi.theory.printed import *  # noqa: F401,F403  (re-export of the transcriptions)
from spvmpi.theory.result import Result

#: Modules (under spvmpi.theory) whose declare() contributes results, in output order.
TOPICS = ("abp", "tethered", "temperature", "flocking", "transitions", "polygon", "euler",
          "cage", "selfconsistent", "normal_modes", "onset", "caged_modes")


@functools.lru_cache(maxsize=None)
def all_results() -> tuple[Result, ...]:
    """All named results (derived on first call, then cached); names are unique."""
    out = []
    for topic in TOPICS:
        out.extend(importlib.import_module(f"spvmpi.theory.{topic}").declare())
    names_ = [r.name for r in out]
    dup = sorted({n for n in names_ if names_.count(n) > 1})
    if dup:
        raise RuntimeError(f"duplicate result names: {dup}")
    return tuple(out)


def get(name: str) -> Result:
    for r in all_results():
        if r.name == name:
            return r
    raise KeyError(name)


def names() -> tuple[str, ...]:
    return tuple(r.name for r in all_results())
