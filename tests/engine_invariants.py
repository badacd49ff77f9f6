"""The engine's invariants after any history, shared by the unit and physics tiers: an
assertion over the one checker, :func:`spvmpi.engine.invariants.check_invariants`."""
import spvmpi
from spvmpi.engine.invariants import canonical_triangles, check_invariants as _check, failed

__all__ = ["canonical_triangles", "check_invariants"]


def check_invariants(t, label, p=None, compare_fresh=True):
    """Every invariant of :func:`spvmpi.engine.invariants.check_invariants` holds (with the
    triangulation equal to a fresh build, unless ``compare_fresh`` is False)."""
    inv = _check(t, p or spvmpi.ModelParams(p0=3.8), compare_fresh=compare_fresh)
    bad = failed(inv)
    assert not bad, f"{label} (counters {t.counters}): violated {', '.join(f'{k} ({inv[k][1]})' for k in bad)}"
    return inv
