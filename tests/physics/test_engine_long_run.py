"""Long liquid run: 10^5 Euler steps of dt = 0.01 at p0 = 3.8, J = 1 (paper defaults otherwise),
N = 400, from random positions (the paper's protocol). The run is done in 5 segments of 2x10^4
steps; after each, the state must be finite and the kept triangulation must be Delaunay and equal
to a fresh one built from the positions, the areas must sum to L^2 (1e-9 relative) and the forces
to zero. The engine's repair counters are reported in every assertion message."""
import numpy as np

import spvmpi
from engine_invariants import check_invariants

N = 400
SEGMENTS = 5
SEGMENT_STEPS = 20_000


def test_long_liquid_run_keeps_a_valid_tessellation():
    p = spvmpi.ModelParams(p0=3.8, J=1.0)
    t = spvmpi.Tissue.random(N, seed=2024)
    rng = np.random.default_rng(2025)
    q_series = []
    for _ in range(SEGMENTS):
        rec = t.advance(p, SEGMENT_STEPS, dt=0.01, rng=rng, series_every=100,
                        series=("q", "energy", "speed", "phi"))
        msg = f"after {t.step} steps: counters {t.counters}"
        for k in ("q", "energy", "speed", "phi"):
            assert np.all(np.isfinite(rec[k])), f"{msg}: non-finite {k} series"
        q_series.append(rec["q"])
        assert np.all(np.isfinite(t.unwrapped_positions)), msg
        check_invariants(t, msg, p)
    # it was a liquid: many neighbour exchanges, and a shape index above the solid's 3.813
    assert t.counters["flips"] > 10 * SEGMENTS * SEGMENT_STEPS / 100, f"counters {t.counters}"
    q_late = np.concatenate(q_series[1:]).mean()
    assert q_late > 3.813, f"mean shape index {q_late:.4f}: not a liquid (counters {t.counters})"
