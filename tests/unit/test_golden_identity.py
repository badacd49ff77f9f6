"""Golden trajectories: a short run of every registered scheme, its final state pinned as a
checksum recorded with the code before the layering refactor (main at 00e60f2, whose engine is
that of cf950e7 and of the existing run folders' task files).

The spec hash, task ids and seeds that name and seed existing run folders are pinned in
``tests/unit/test_identity_golden.py``; this file pins what the seeds produce: the same seeds
must give the same trajectory bit for bit, so no refactor of the engine (its kernels, their JIT
flags, their cache) can change the results of a run folder unnoticed. A deliberate change of
the dynamics must say so here (and in the run-folder format when old folders would be mixed).

The run: ``Tissue.random(16, seed=3)``, 40 steps of dt = 0.01 at p0 = 3.8, J = 1 (the paper's
v0 = 1, D_r = 0.5, K_P = 1), noise seed 5, series every 10 steps; the checksum is the first 16
hex digits of sha256 over the float64 bytes of the unwrapped positions (16, 2) then θ (16,).
Recorded on x86-64 with Numba 0.68 / LLVM of that release (floating-point results of the same
kernels can differ on another architecture).
"""
from __future__ import annotations

import hashlib

import numpy as np
import pytest

from spvmpi import ModelParams, Tissue
from spvmpi.engine.schemes import SCHEMES

#: scheme -> (checksum of the final state, counters after the 40 steps)
GOLDEN = {
    "euler": ("bfaff71e1a8b7e61", {"flips": 5, "substeps": 0, "rebuilds": 0, "split_steps": 0}),
    "exact_align": ("a02fff9c176593b9", {"flips": 5, "substeps": 0, "rebuilds": 0, "split_steps": 0}),
    "heun": ("5257e64eac699788", {"flips": 5, "substeps": 0, "rebuilds": 0, "split_steps": 0}),
}


def final_state_checksum(tissue: Tissue) -> str:
    data = np.ascontiguousarray(tissue.unwrapped_positions, np.float64).tobytes() \
        + np.ascontiguousarray(tissue.theta, np.float64).tobytes()
    return hashlib.sha256(data).hexdigest()[:16]


def test_every_registered_scheme_is_pinned():
    assert set(GOLDEN) >= set(SCHEMES), (
        f"pin the golden trajectory of {sorted(set(SCHEMES) - set(GOLDEN))} (run this file's "
        "recipe with the scheme and add its checksum)")


@pytest.mark.parametrize("scheme", sorted(GOLDEN))
def test_short_trajectory_is_bit_identical_to_the_recorded_one(scheme):
    t = Tissue.random(16, seed=3)
    t.advance(ModelParams(p0=3.8, J=1.0), 40, dt=0.01, seed=5, scheme=scheme, series_every=10)
    checksum, counters = GOLDEN[scheme]
    assert t.step == 40
    assert dict(t.counters) == counters
    assert final_state_checksum(t) == checksum
