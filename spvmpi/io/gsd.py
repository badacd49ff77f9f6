"""GSD trajectories in and out (the HOOMD-blue schema, read by OVITO, freud and gsd.hoomd).

Written with the ``gsd`` library, never by hand. Conventions of each frame:

* ``configuration.step``: the engine step (``Tissue.step``; for a task frame the equilibration
  steps plus the production step stored in the task file, so log-spaced frames keep their true
  step numbers); ``configuration.dimensions = 2``; ``configuration.box = [L, L, 0, 0, 0, 0]``
  (HOOMD's 2D box: Lz = 0), L = ``box_size`` in units of √A0.
* ``particles.position``: wrapped centres in HOOMD's centred box [-L/2, L/2)², z = 0 (float32,
  as the schema stores them); ``particles.image``: the periodic images, so that
  position + L/2 + image·L is the unwrapped trajectory.
* ``particles.orientation``: the polarity n_i = (cos θ_i, sin θ_i) as the unit quaternion
  (cos θ/2, 0, 0, sin θ/2), a rotation by θ about z.
* ``log/particles/spvmpi/unwrapped_position`` (N, 2) and ``log/particles/spvmpi/theta`` (N,):
  the same data in float64, unwrapped (θ never reduced modulo 2π), bit for bit as spvmpi holds it.
* :func:`tissue_to_gsd` also stores ``log/spvmpi/state/<key>``: the full engine state
  (:meth:`Tissue.state`), so that :func:`tissue_from_gsd` continues bit for bit, and, when given
  a random generator, ``log/spvmpi/rng_state`` (its bit generator's state as UTF-8 JSON bytes,
  read by :func:`rng_from_gsd`). :func:`spvmpi.export.task_to_gsd` stores both in the frame of a done task's
  final state (its last frame, or one more frame at the final step when the schedule ends
  before it), so that an exported task continues exactly as the run would have.

Units: length √A0, time 1/(μ K_A A0) (a step lasts ``dt``, in ``log/spvmpi/dt`` when known).
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from spvmpi.engine.state import TissueState
from spvmpi.io.atomic import atomic_write

__all__ = ["frame_arrays", "write_frames", "tissue_to_gsd", "tissue_from_gsd", "read_frames",
           "read_configuration", "rng_from_gsd", "state_log", "user_order", "engine_state", "RNG"]

POS64 = "particles/spvmpi/unwrapped_position"
THETA64 = "particles/spvmpi/theta"
STATE = "spvmpi/state/"
#: shape of each state entry (gsd stores 1- and 2-dimensional arrays only)
STATE_SHAPE = "spvmpi/state_shape/"
RNG = "spvmpi/rng_state"


def _gsd_hoomd():
    import gsd.hoomd  # lazy: an optional tool-chain edge, not needed to run jobs

    return gsd.hoomd


def frame_arrays(unwrapped: np.ndarray, theta: np.ndarray, box_size: float) -> dict[str, np.ndarray]:
    """HOOMD particle arrays of one configuration: float32 positions (N, 3) in [-L/2, L/2)²,
    int32 images (N, 3) and orientation quaternions (N, 4) from unwrapped centres (N, 2) and
    polarity angles θ (N,)."""
    u = np.asarray(unwrapped, dtype=np.float64)
    L = float(box_size)
    img = np.floor(u / L)
    pos = (u - img * L - 0.5 * L).astype(np.float32)
    # float32 rounding can put a centre on the upper edge L/2: move it to the lower edge
    edge = pos >= np.float32(0.5 * L)
    pos[edge] -= np.float32(L)
    img[edge] += 1
    n = u.shape[0]
    position = np.zeros((n, 3), dtype=np.float32)
    position[:, :2] = pos
    image = np.zeros((n, 3), dtype=np.int32)
    image[:, :2] = img.astype(np.int32)
    half = 0.5 * np.asarray(theta, dtype=np.float64)
    orientation = np.zeros((n, 4), dtype=np.float32)
    orientation[:, 0] = np.cos(half)
    orientation[:, 3] = np.sin(half)
    return {"position": position, "image": image, "orientation": orientation}


def _frame(step: int, unwrapped, theta, box_size: float, log: Mapping[str, Any]):
    hoomd = _gsd_hoomd()
    f = hoomd.Frame()
    f.configuration.step = int(step)
    f.configuration.dimensions = 2
    f.configuration.box = [float(box_size), float(box_size), 0.0, 0.0, 0.0, 0.0]
    arr = frame_arrays(unwrapped, theta, box_size)
    f.particles.N = arr["position"].shape[0]
    f.particles.types = ["cell"]
    f.particles.typeid = np.zeros(f.particles.N, dtype=np.uint32)
    f.particles.position = arr["position"]
    f.particles.image = arr["image"]
    f.particles.orientation = arr["orientation"]
    f.log = {POS64: np.ascontiguousarray(unwrapped, dtype=np.float64),
             THETA64: np.ascontiguousarray(theta, dtype=np.float64)}
    f.log.update({k: np.atleast_1d(np.asarray(v)) for k, v in log.items()})
    return f


def _last_only(last_log: Mapping[str, Any], k: int, n: int) -> dict[str, Any]:
    """Entries of the last frame only. GSD readers give a frame without an entry frame 0's
    value, so frame 0 holds empty arrays of the same dtype (read as "absent")."""
    if k == n - 1:
        return dict(last_log)
    if k == 0:
        return {key: np.zeros((0,) + np.shape(v)[1:], np.asarray(v).dtype) for key, v in last_log.items()}
    return {}


def write_frames(path: str | Path, steps: Iterable[int], positions: np.ndarray, theta: np.ndarray,
              box_size: float, log: Mapping[str, Any] | None = None,
              last_log: Mapping[str, Any] | None = None) -> Path:
    """Write frames (``positions`` unwrapped (n_f, N, 2), ``theta`` (n_f, N)) at engine
    ``steps`` to a new GSD file, atomically (a reader never sees half a file). ``log``: extra
    per-frame log entries (the same in every frame); ``last_log``: more in the last frame only
    (empty in the others, :func:`_last_only`)."""
    steps = np.asarray(list(steps), dtype=np.int64)
    if positions.shape[0] != steps.size or theta.shape[0] != steps.size:
        raise ValueError(f"{steps.size} steps but {positions.shape[0]} position and "
                         f"{theta.shape[0]} theta frames")
    path = Path(path)
    with atomic_write(path) as tmp:
        with _gsd_hoomd().open(str(tmp), "w") as traj:
            for k, s in enumerate(steps):
                traj.append(_frame(s, positions[k], theta[k], box_size,
                                   {**(log or {}), **_last_only(last_log or {}, k, steps.size)}))
    return path


def state_log(state: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """An engine state's arrays (:meth:`TissueState.arrays`) as GSD log entries (1- or
    2-dimensional arrays, shapes beside them)."""
    log = {}
    for k, v in state.items():
        v = np.asarray(v)
        log[STATE + k] = v.reshape(v.shape[0], -1) if v.ndim > 2 else v
        log[STATE_SHAPE + k] = np.array(v.shape, dtype=np.int64)
    return log


def engine_state(arrays: Mapping[str, Any], n_cells: int | None = None) -> TissueState:
    """Stored engine-state arrays (a task file's /state, a GSD frame's log) as a validated
    :class:`~spvmpi.engine.state.TissueState` (ValueError naming what is wrong)."""
    return TissueState.from_arrays(arrays).validate(n_cells)


def user_order(state: TissueState) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped centres and θ of an engine state in the user's cell order."""
    u = state.x + float(state.box_size) * state.img
    order = np.empty_like(state.perm)
    order[state.perm] = np.arange(order.size)  # internal index of each user cell
    return u[order], state.theta[order]


def tissue_to_gsd(tissue, path: str | Path, rng: np.random.Generator | None = None) -> Path:
    """One-frame GSD file of a :class:`~spvmpi.Tissue`, with its full engine state in the log
    (``spvmpi/state/...``) so that :func:`tissue_from_gsd` continues it bit for bit; with
    ``rng``, also its random stream (:func:`rng_from_gsd`)."""
    log = state_log(tissue.state().arrays())
    if rng is not None:
        log[RNG] = np.frombuffer(json.dumps(rng.bit_generator.state).encode(), dtype=np.uint8)
    return write_frames(path, [tissue.step], tissue.unwrapped_positions[None], tissue.theta[None],
                     tissue.box_size, log)


def rng_from_gsd(path: str | Path, frame: int = -1) -> np.random.Generator | None:
    """The random generator stored with a frame's engine state (:func:`tissue_to_gsd` with
    ``rng``, or a done task's final frame from :func:`spvmpi.export.task_to_gsd`), or None."""
    log = _frame_at(path, frame)[0].log or {}
    if RNG not in log or np.size(log[RNG]) == 0:
        return None
    st = json.loads(np.asarray(log[RNG], dtype=np.uint8).tobytes().decode())
    bg = getattr(np.random, st["bit_generator"])()
    bg.state = st
    return np.random.Generator(bg)


def _has_orientation(traj, k: int) -> bool:
    """True when frame ``k`` stores polarities: its own ``particles/orientation`` chunk or frame
    0's (which gsd.hoomd gives to later frames without one); else the reader would fill in the
    identity quaternion, θ = 0 for every cell. (gsd.hoomd writes no chunk whose every value is
    the default, so a frame whose cells all have θ = 0 reads as one without orientations.)"""
    return bool(traj.file.chunk_exists(k, "particles/orientation")
                or traj.file.chunk_exists(0, "particles/orientation"))


def _frame_at(path: str | Path, frame: int):
    """Frame ``frame`` of a GSD file (negative counts from the end), its index k >= 0 and
    whether it stores orientations."""
    with _gsd_hoomd().open(str(path), "r") as traj:
        n = len(traj)
        if not -n <= frame < n:
            raise ValueError(f"frame must be in [{-n}, {n}) for {path} ({n} frames), got {frame}")
        k = frame % n
        return traj[k], k, _has_orientation(traj, k)


def _box_side(f, path) -> float:
    """Side L of the frame's box, which must be the 2D square periodic box [L, L, 0, 0, 0, 0]."""
    box = [float(b) for b in f.configuration.box]
    Lx, Ly, Lz = box[:3]
    if Lz != 0 or any(b != 0 for b in box[3:]):
        raise ValueError(f"box of {path} must be 2D (Lz = 0, tilts xy = xz = yz = 0), got {box}")
    if Lx != Ly or not Lx > 0:
        raise ValueError(f"box of {path} must be square (Lx = Ly > 0), got {box}")
    return Lx


def read_frames(path: str | Path) -> dict[str, np.ndarray]:
    """All frames of a GSD file: ``step`` (n_f,), ``positions`` unwrapped (n_f, N, 2) float64 and
    ``theta`` (n_f, N), from the float64 log when present and matching the particles, else from
    position, image and orientation (float32 precision). ValueError for a frame that is not a
    valid 2D tissue (:func:`read_configuration`' rules)."""
    steps, pos, th = [], [], []
    with _gsd_hoomd().open(str(path), "r") as traj:
        for k, f in enumerate(traj):
            steps.append(int(f.configuration.step))
            p, t = _unwrapped_theta(f, _box_side(f, path), _has_orientation(traj, k),
                                    f"{path} frame {k}")
            pos.append(p)
            th.append(t)
    return {"step": np.asarray(steps, np.int64), "positions": np.asarray(pos),
            "theta": np.asarray(th)}


def _matches(f, unwrapped, theta, L: float) -> bool:
    """True when the frame's particles are those of the float64 data (not edited since)."""
    p = f.particles
    if p.N != len(unwrapped):
        return False
    here = frame_arrays(unwrapped, theta, L)
    return bool(np.array_equal(here["position"], p.position) and np.array_equal(here["image"], p.image))


def _check_centres(u: np.ndarray, L: float, where: str) -> None:
    """ValueError unless every centre is finite and no two coincide in the periodic box (the
    Voronoi tessellation of coincident centres has an empty cell)."""
    bad = ~np.isfinite(u).all(axis=1)
    if bad.any():
        raise ValueError(f"{where}: centre of cell {int(np.argmax(bad))} is not finite "
                         f"({u[bad][0].tolist()}); every position must be a finite number")
    wrapped = np.mod(u, L)
    wrapped[wrapped >= L] -= L
    _, first, counts = np.unique(wrapped, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        i = int(first[np.argmax(counts > 1)])
        raise ValueError(f"{where}: {int(counts.max())} cells share the centre {wrapped[i].tolist()} "
                         "(in the periodic box); centres must be distinct")


def _unwrapped_theta(f, L: float, has_orientation: bool, where: str,
                     theta_seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped centres and θ of a frame: the float64 log when it matches the particles,
    else position + image and the orientation quaternion (float32 precision). A frame without
    orientations is refused unless ``theta_seed`` is given: then θ is drawn uniform in [0, 2π)
    from ``numpy.random.default_rng(theta_seed)``."""
    log = f.log or {}
    if POS64 in log and THETA64 in log:
        u, th = np.asarray(log[POS64], np.float64), np.asarray(log[THETA64], np.float64)
        if _matches(f, u, th, L):
            _check_centres(u, L, where)
            return u, th
    p = f.particles
    u = (np.asarray(p.position, np.float64)[:, :2] + 0.5 * L
         + L * np.asarray(p.image, np.float64)[:, :2])
    _check_centres(u, L, where)
    if has_orientation:
        q = np.asarray(p.orientation, np.float64)
        return u, 2.0 * np.arctan2(q[:, 3], q[:, 0])
    if theta_seed is None:
        raise ValueError(f"{where} stores no particle orientations (the polarities θ); write them "
                         "(particles/orientation) or pass theta_seed to draw uniform random angles")
    return u, np.random.default_rng(theta_seed).uniform(0.0, 2.0 * math.pi, u.shape[0])


def read_configuration(path: str | Path, frame: int = -1, theta_seed: int | None = None) -> dict[str, Any]:
    """One frame of a GSD file without the engine: ``step``, ``box_size`` L (√A0), ``n_cells``,
    ``positions`` unwrapped (N, 2) float64 and ``theta`` (N,) (:func:`read_frames`' rules).
    ValueError, naming what is wrong, for a frame index out of range, a box that is not the 2D
    square box (Lz = 0, no tilt), a centre that is not finite or coincides with another, or a
    frame without orientations (unless ``theta_seed``: uniform random θ from that seed)."""
    f, k, has_orientation = _frame_at(path, frame)
    L = _box_side(f, path)
    u, th = _unwrapped_theta(f, L, has_orientation, f"{path} frame {k}", theta_seed)
    return {"step": int(f.configuration.step), "box_size": L, "n_cells": int(f.particles.N),
            "positions": u, "theta": th}


def _state_of(f) -> TissueState | None:
    """The engine state stored in a frame's log, or None when absent or when the frame's
    particles no longer match it (edited in another program: the particles win); ValueError
    for a stored state that is not a valid :class:`TissueState`."""
    log = f.log or {}
    if STATE + "x" not in log or np.size(log[STATE + "x"]) == 0:  # empty: another frame's state
        return None
    state = engine_state({
        k[len(STATE):]: np.asarray(v).reshape(np.asarray(log[STATE_SHAPE + k[len(STATE):]]))
        for k, v in log.items() if k.startswith(STATE)}, int(f.particles.N))
    u, th = user_order(state)
    return state if _matches(f, u, th, float(state.box_size)) else None


def tissue_from_gsd(path: str | Path, frame: int = -1, theta_seed: int | None = None):
    """A :class:`~spvmpi.Tissue` from one frame of a GSD file (default the last).

    A frame written by :func:`tissue_to_gsd` restores the full engine state (bit-identical
    continuation, same ``step``), unless its particles were changed since. Any other frame (a
    task export, a HOOMD or hand-made file, an edited frame) gives a fresh tissue of its centres,
    polarities and square box, with ``step`` set to the frame's step; its unwrapped trajectory
    restarts from the wrapped centres. Refused with a ValueError naming what is wrong (the
    :func:`read_configuration` rules): a 3D or non-square box, non-finite or coincident
    centres, no orientations (unless ``theta_seed`` asks for uniform random θ).
    """
    from spvmpi.engine.tissue import Tissue

    f, k, has_orientation = _frame_at(path, frame)
    L = _box_side(f, path)
    state = _state_of(f)
    if state is not None:
        return Tissue.from_state(state)
    u, th = _unwrapped_theta(f, L, has_orientation, f"{path} frame {k}", theta_seed)
    t = Tissue(u, L, theta=th)
    t.step = int(f.configuration.step)
    return t
