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
  read by :func:`rng_from_gsd`). :func:`task_to_gsd` stores both in the frame of a done task's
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

__all__ = ["frame_arrays", "write_gsd", "task_to_gsd", "tissue_to_gsd", "tissue_from_gsd",
           "read_frames", "read_configuration", "rng_from_gsd"]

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


def write_gsd(path: str | Path, steps: Iterable[int], positions: np.ndarray, theta: np.ndarray,
              box_size: float, log: Mapping[str, Any] | None = None,
              last_log: Mapping[str, Any] | None = None) -> Path:
    """Write frames (``positions`` unwrapped (n_f, N, 2), ``theta`` (n_f, N)) at engine
    ``steps`` to a new GSD file, atomically (a reader never sees half a file). ``log``: extra
    per-frame log entries (the same in every frame); ``last_log``: more in the last frame only
    (empty in the others, :func:`_last_only`)."""
    from spvmpi.ensemble.taskfile import atomic_write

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


def task_to_gsd(task_path: str | Path, out_path: str | Path) -> Path | None:
    """One GSD file with every frame of a task file (``RUN_DIR/tasks/<id>.h5``, layout in
    docs/ARCHITECTURE.md). Returns None (writes nothing) when the task has no frames with both
    positions and θ. Frame k is at engine step ``equilibration_steps + frames/step[k]``; the
    production step, dt and the model parameters go in the log (``spvmpi/...``)."""
    from spvmpi.ensemble.taskfile import read_task

    task = read_task(task_path)
    fr, at = task["frames"], task["attrs"]
    if not fr or "positions" not in fr or "theta" not in fr or len(fr["step"]) == 0:
        return None
    eq = int(at.get("equilibration_steps", 0))
    log = {f"spvmpi/{k}": np.float64(at[k]) for k in ("dt", "p0", "J", "v0", "Dr", "KA", "KP",
                                                      "A0", "mu") if k in at}
    log["spvmpi/equilibration_steps"] = np.int64(eq)
    steps = np.asarray(fr["step"], dtype=np.int64) + eq
    pos, th = fr["positions"], fr["theta"]
    box = float(at.get("box_size", math.sqrt(int(at["n_cells"]))))
    last = None
    state = task.get("state")
    if state is not None and at.get("status") == "done":
        state = dict(state)
        rng = str(state.pop("rng_state"))
        st = TissueState.from_arrays(state).validate(int(at["n_cells"]))
        last = {**_state_log(state), RNG: np.frombuffer(rng.encode(), dtype=np.uint8)}
        if int(st.step) != steps[-1]:  # the schedule ends before the final state
            u, t = _user_order(st)
            steps, pos, th = np.append(steps, int(st.step)), np.concatenate([pos, u[None]]), \
                np.concatenate([th, t[None]])
    return write_gsd(out_path, steps, pos, th, box, log, last)


def _state_log(state: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """An engine state's arrays (:meth:`TissueState.arrays`) as GSD log entries (1- or
    2-dimensional arrays, shapes beside them)."""
    log = {}
    for k, v in state.items():
        v = np.asarray(v)
        log[STATE + k] = v.reshape(v.shape[0], -1) if v.ndim > 2 else v
        log[STATE_SHAPE + k] = np.array(v.shape, dtype=np.int64)
    return log


def _user_order(state: TissueState) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped centres and θ of an engine state in the user's cell order."""
    u = state.x + float(state.box_size) * state.img
    order = np.empty_like(state.perm)
    order[state.perm] = np.arange(order.size)  # internal index of each user cell
    return u[order], state.theta[order]


def tissue_to_gsd(tissue, path: str | Path, rng: np.random.Generator | None = None) -> Path:
    """One-frame GSD file of a :class:`~spvmpi.Tissue`, with its full engine state in the log
    (``spvmpi/state/...``) so that :func:`tissue_from_gsd` continues it bit for bit; with
    ``rng``, also its random stream (:func:`rng_from_gsd`)."""
    log = _state_log(tissue.state().arrays())
    if rng is not None:
        log[RNG] = np.frombuffer(json.dumps(rng.bit_generator.state).encode(), dtype=np.uint8)
    return write_gsd(path, [tissue.step], tissue.unwrapped_positions[None], tissue.theta[None],
                     tissue.box_size, log)


def rng_from_gsd(path: str | Path, frame: int = -1) -> np.random.Generator | None:
    """The random generator stored with a frame's engine state (:func:`tissue_to_gsd` with
    ``rng``, or a done task's final frame from :func:`task_to_gsd`), or None."""
    log = _frame_at(path, frame).log or {}
    if RNG not in log or np.size(log[RNG]) == 0:
        return None
    st = json.loads(np.asarray(log[RNG], dtype=np.uint8).tobytes().decode())
    bg = getattr(np.random, st["bit_generator"])()
    bg.state = st
    return np.random.Generator(bg)


def _frame_at(path: str | Path, frame: int):
    with _gsd_hoomd().open(str(path), "r") as traj:
        n = len(traj)
        if not -n <= frame < n:
            raise ValueError(f"frame must be in [{-n}, {n}) for {path} ({n} frames), got {frame}")
        return traj[frame]


def _box_side(f, path) -> float:
    Lx, Ly = float(f.configuration.box[0]), float(f.configuration.box[1])
    tilt = np.asarray(f.configuration.box[3:], dtype=np.float64)
    if Lx != Ly or np.any(tilt != 0) or not Lx > 0:
        raise ValueError(f"box of {path} must be square and untilted (Lx = Ly > 0, tilts 0), "
                         f"got {list(f.configuration.box)}")
    return Lx


def read_frames(path: str | Path) -> dict[str, np.ndarray]:
    """All frames of a GSD file: ``step`` (n_f,), ``positions`` unwrapped (n_f, N, 2) float64 and
    ``theta`` (n_f, N), from the float64 log when present and matching the particles, else from
    position, image and orientation (float32 precision)."""
    steps, pos, th = [], [], []
    with _gsd_hoomd().open(str(path), "r") as traj:
        for f in traj:
            steps.append(int(f.configuration.step))
            p, t = _unwrapped_theta(f, _box_side(f, path))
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


def _unwrapped_theta(f, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped centres and θ of a frame: the float64 log when it matches the particles,
    else position + image and the orientation quaternion (float32 precision)."""
    log = f.log or {}
    if POS64 in log and THETA64 in log:
        u, th = np.asarray(log[POS64], np.float64), np.asarray(log[THETA64], np.float64)
        if _matches(f, u, th, L):
            return u, th
    p = f.particles
    u = (np.asarray(p.position, np.float64)[:, :2] + 0.5 * L
         + L * np.asarray(p.image, np.float64)[:, :2])
    q = np.asarray(p.orientation, np.float64)
    return u, 2.0 * np.arctan2(q[:, 3], q[:, 0])


def read_configuration(path: str | Path, frame: int = -1) -> dict[str, Any]:
    """One frame of a GSD file without the engine: ``step``, ``box_size`` L (√A0), ``n_cells``,
    ``positions`` unwrapped (N, 2) float64 and ``theta`` (N,) (:func:`read_frames`' rules).
    ValueError for a frame index out of range or a box that is not square and untilted."""
    f = _frame_at(path, frame)
    L = _box_side(f, path)
    u, th = _unwrapped_theta(f, L)
    return {"step": int(f.configuration.step), "box_size": L, "n_cells": int(f.particles.N),
            "positions": u, "theta": th}


def _state_of(f) -> TissueState | None:
    """The engine state stored in a frame's log, or None when absent or when the frame's
    particles no longer match it (edited in another program: the particles win); ValueError
    for a stored state that is not a valid :class:`TissueState`."""
    log = f.log or {}
    if STATE + "x" not in log or np.size(log[STATE + "x"]) == 0:  # empty: another frame's state
        return None
    state = TissueState.from_arrays({
        k[len(STATE):]: np.asarray(v).reshape(np.asarray(log[STATE_SHAPE + k[len(STATE):]]))
        for k, v in log.items() if k.startswith(STATE)}).validate(int(f.particles.N))
    u, th = _user_order(state)
    return state if _matches(f, u, th, float(state.box_size)) else None


def tissue_from_gsd(path: str | Path, frame: int = -1):
    """A :class:`~spvmpi.Tissue` from one frame of a GSD file (default the last).

    A frame written by :func:`tissue_to_gsd` restores the full engine state (bit-identical
    continuation, same ``step``), unless its particles were changed since. Any other frame (a
    task export, a HOOMD or hand-made file, an edited frame) gives a fresh tissue of its centres, polarities and square box, with ``step`` set to the
    frame's step; its unwrapped trajectory restarts from the wrapped centres.
    """
    from spvmpi.engine.tissue import Tissue

    f = _frame_at(path, frame)
    L = _box_side(f, path)
    state = _state_of(f)
    if state is not None:
        return Tissue.from_state(state)
    u, th = _unwrapped_theta(f, L)
    t = Tissue(u, L, theta=th)
    t.step = int(f.configuration.step)
    return t
