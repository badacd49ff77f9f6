"""Synthetic trajectories and task files with known statistics, for tests and memory probes.

Nothing here simulates the SPV model. The generators produce processes whose observables are
known exactly (free active Brownian particles, Brownian particles, particles caged in harmonic
traps), and :func:`write_task_file` writes them in the task-file layout of docs/ARCHITECTURE.md
so the loaders and the pipeline can be exercised without the engine.
Units: length sqrt(A0), time 1/(mu K_A A0); steps are integers, time = step * dt.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
    "abp_frames", "abp_msd_discrete", "abp_msd", "brownian_frames", "caged_frames", "domain_frames",
    "brownian_angles", "random_phi_series", "switching_phi_series", "write_task_file", "write_synthetic_run",
]


def abp_frames(n_cells: int, frame_steps, dt: float, v0: float, Dr: float, rng,
               box: float | None = None, chunk: int = 2048):
    """Free active Brownian particles, integrated exactly as the Euler scheme of the paper:

    r_{k+1} = r_k + v0 n(theta_k) dt,   theta_{k+1} = theta_k + sqrt(2 Dr dt) xi_k,

    with uniform random initial positions in [0, box)^2 (box = sqrt(N)) and angles. Returns
    unwrapped positions (n_f, N, 2) and unwrapped angles (n_f, N) at ``frame_steps``.
    """
    frame_steps = np.asarray(frame_steps, dtype=np.int64)
    box = np.sqrt(n_cells) if box is None else box
    r = rng.uniform(0, box, (n_cells, 2))
    th = rng.uniform(0, 2 * np.pi, n_cells)
    pos = np.empty((frame_steps.size, n_cells, 2))
    ang = np.empty((frame_steps.size, n_cells))
    s = 0
    f = 0
    sig = np.sqrt(2 * Dr * dt)
    while f < frame_steps.size and frame_steps[f] == 0:
        pos[f], ang[f] = r, th
        f += 1
    last = int(frame_steps[-1]) if frame_steps.size else 0
    while s < last:
        m = min(chunk, last - s)
        dth = sig * rng.standard_normal((m, n_cells))
        thetas = th[None, :] + np.concatenate([np.zeros((1, n_cells)), np.cumsum(dth, axis=0)[:-1]])
        dr = v0 * dt * np.stack([np.cos(thetas), np.sin(thetas)], axis=-1)
        rr = r[None] + np.cumsum(dr, axis=0)               # positions after steps s+1..s+m
        th_after = thetas + dth                             # angles after steps s+1..s+m
        while f < frame_steps.size and frame_steps[f] <= s + m:
            k = frame_steps[f] - s - 1
            pos[f], ang[f] = rr[k], th_after[k]
            f += 1
        r, th = rr[-1], th_after[-1]
        s += m
    return pos, ang


def abp_msd_discrete(n_steps, dt: float, v0: float, Dr: float) -> np.ndarray:
    """Exact MSD of the discrete scheme of :func:`abp_frames` after n steps (one particle):

    MSD(n) = v0^2 dt^2 [n + 2 sum_{m=1}^{n-1} (n - m) rho^m],  rho = exp(-Dr dt),

    from <n_k . n_l> = rho^|k-l|. Tends to :func:`abp_msd` as dt -> 0.
    """
    n = np.asarray(n_steps, dtype=np.float64)
    rho = np.exp(-Dr * dt)
    s = rho * (n * (1 - rho) - (1 - rho ** n)) / (1 - rho) ** 2
    return v0 * v0 * dt * dt * (n + 2 * s)


def abp_msd(t, v0: float, Dr: float) -> np.ndarray:
    """Continuous-time MSD of a free ABP in 2-D: (2 v0^2/Dr^2)(Dr t - 1 + exp(-Dr t))."""
    t = np.asarray(t, dtype=np.float64)
    return 2 * v0 * v0 / (Dr * Dr) * (Dr * t - 1 + np.exp(-Dr * t))


def brownian_frames(n_cells: int, frame_steps, dt: float, D: float, rng, box: float | None = None,
                    drift=(0.0, 0.0)):
    """Independent 2-D Brownian particles with diffusivity D (exact Gaussian increments between
    frames, variance 2 D dt_frame per component) plus a common drift velocity ``drift``.
    Returns unwrapped positions (n_f, N, 2); uniform random start in [0, box)^2."""
    frame_steps = np.asarray(frame_steps, dtype=np.int64)
    box = np.sqrt(n_cells) if box is None else box
    r0 = rng.uniform(0, box, (n_cells, 2))
    dts = np.diff(np.concatenate([[0], frame_steps])) * dt
    inc = rng.standard_normal((frame_steps.size, n_cells, 2)) * np.sqrt(2 * D * dts)[:, None, None]
    inc += np.asarray(drift)[None, None, :] * dts[:, None, None]
    return r0[None] + np.cumsum(inc, axis=0)


def domain_frames(n_side: int, frame_steps, dt: float, D_block: float, jitter: float, rng,
                  rigid: bool = False):
    """A square lattice of n_side² cells (spacing 1, box n_side) whose cells never leave their
    lattice sites relative to their neighbours: each frame's position is the site plus an
    independent Gaussian jitter (sd ``jitter`` per component) plus a block displacement along x.
    ``rigid``: every cell moves by the same Brownian path X(t) (diffusivity ``D_block``), a
    translation of the whole lattice; otherwise the lower half (y < n_side/2) moves by +X/2 and
    the upper half by −X/2, a polar domain sliding against the rest with the centre of mass at
    rest (each cell's CM-frame MSD grows as 2 (D_block/4) t i.e. MSD = 4 (D_block/4) t).
    Returns unwrapped positions (n_f, N, 2)."""
    frame_steps = np.asarray(frame_steps, dtype=np.int64)
    g = np.arange(n_side) + 0.5
    sites = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    dts = np.diff(np.concatenate([[0], frame_steps])) * dt
    X = np.cumsum(rng.standard_normal(frame_steps.size) * np.sqrt(2 * D_block * dts))
    sign = np.ones(sites.shape[0]) if rigid else np.where(sites[:, 1] < n_side / 2, 0.5, -0.5)
    pos = sites[None] + jitter * rng.standard_normal((frame_steps.size,) + sites.shape)
    pos[:, :, 0] += X[:, None] * sign[None, :]
    return pos


def caged_frames(n_cells: int, frame_steps, dt: float, k: float, T: float, rng,
                 box: float | None = None, drift=(0.0, 0.0)):
    """Cells caged around fixed sites of a jittered square lattice (a synthetic solid):
    each coordinate is an Ornstein-Uhlenbeck process dx = -k x dt + sqrt(2 T) dW around its site,
    sampled exactly at the frames, plus a common drift. Plateau MSD -> 4 T/k (finite).
    Returns unwrapped positions (n_f, N, 2). ``n_cells`` must be a perfect square."""
    frame_steps = np.asarray(frame_steps, dtype=np.int64)
    m = int(round(np.sqrt(n_cells)))
    if m * m != n_cells:
        raise ValueError("caged_frames needs a square number of cells")
    box = float(m) if box is None else box
    h = box / m
    g = (np.arange(m) + 0.5) * h
    sites = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    sites += rng.uniform(-0.1 * h, 0.1 * h, sites.shape)
    x = rng.standard_normal((n_cells, 2)) * np.sqrt(T / k)
    out = np.empty((frame_steps.size, n_cells, 2))
    prev = 0
    for f, s in enumerate(frame_steps):
        tau = (s - prev) * dt
        a = np.exp(-k * tau)
        x = a * x + np.sqrt(T / k * (1 - a * a)) * rng.standard_normal((n_cells, 2))
        out[f] = sites + x + np.asarray(drift) * s * dt
        prev = s
    return out


def brownian_angles(n_cells: int, frame_steps, dt: float, Dr: float, rng):
    """Free rotational diffusion sampled exactly at the frames: theta(n_f, N), variance of an
    increment over a time tau = 2 Dr tau; uniform random start."""
    frame_steps = np.asarray(frame_steps, dtype=np.int64)
    dts = np.diff(np.concatenate([[0], frame_steps])) * dt
    inc = rng.standard_normal((frame_steps.size, n_cells)) * np.sqrt(2 * Dr * dts)[:, None]
    return rng.uniform(0, 2 * np.pi, n_cells)[None] + np.cumsum(inc, axis=0)


def switching_phi_series(n_cells: int, n_samples: int, rng, ordered_fraction: float,
                         dwell: float = 50.0, kappa: float = 20.0):
    """phi series that switches between a disordered state (random orientations) and an ordered
    one (von Mises, concentration kappa) as a two-state Markov chain with mean dwell ``dwell``
    samples and stationary ordered fraction ``ordered_fraction``. Var(phi) is maximal at
    fraction 1/2, so chi_phi(J) peaks where the fraction crosses 1/2 (a synthetic flocking
    transition with autocorrelated phi)."""
    f = float(np.clip(ordered_fraction, 0.0, 1.0))
    dis = random_phi_series(n_cells, n_samples, rng)
    ordd = random_phi_series(n_cells, n_samples, rng, kappa=kappa)
    if f in (0.0, 1.0):
        return ordd if f == 1.0 else dis
    p_on, p_off = 1.0 / (dwell * (1 - f)) * f, 1.0 / dwell   # leave disordered / ordered
    p_on = min(p_on, 1.0)
    state = np.empty(n_samples, bool)
    u = rng.random(n_samples)
    s = rng.random() < f
    for k in range(n_samples):
        state[k] = s
        s = (u[k] >= p_off) if s else (u[k] < p_on)
    return np.where(state, ordd, dis)


def random_phi_series(n_cells: int, n_samples: int, rng, order: float = 0.0, kappa: float = 0.0):
    """phi series of N independent orientations per sample (no time correlation).

    ``order`` = 0: uniform angles (phi -> sqrt(pi/(4N))). ``kappa`` > 0 draws angles from a von
    Mises distribution of concentration kappa around 0, giving a flocking-like phi.
    """
    if kappa > 0:
        th = rng.vonmises(0.0, kappa, (n_samples, n_cells))
    else:
        th = rng.uniform(0, 2 * np.pi, (n_samples, n_cells))
    return np.hypot(np.cos(th).sum(axis=1), np.sin(th).sum(axis=1)) / n_cells


def write_task_file(path, attrs: dict, series: dict | None = None, frames: dict | None = None):
    """Write one task file in the layout of docs/ARCHITECTURE.md.

    ``series``: {"step": int64 (n_s,), "phi": ..., "q": ..., ...};
    ``frames``: {"step": int64 (n_f,), "positions": (n_f, N, 2), "theta": (n_f, N)}.
    """
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as h:
        for k, v in attrs.items():
            h.attrs[k] = v
        if series is not None:
            g = h.create_group("series")
            for k, v in series.items():
                dt = np.int64 if k == "step" else np.float64
                g.create_dataset(k, data=np.asarray(v, dtype=dt), dtype=dt)
        if frames is not None:
            g = h.create_group("frames")
            g.create_dataset("step", data=np.asarray(frames["step"], np.int64), dtype=np.int64)
            if "positions" in frames:
                g.create_dataset("positions", data=np.asarray(frames["positions"], np.float64),
                                 dtype=np.float64)
            if "theta" in frames:
                g.create_dataset("theta", data=np.asarray(frames["theta"], np.float64),
                                 dtype=np.float64)


def synthetic_attrs(task_id, idx, p0, J, n, replica, dt, prod, obs):
    return dict(task_id=task_id, grid_index=np.asarray(idx, np.int64), p0=float(p0), J=float(J),
                v0=1.0, Dr=0.5, KA=1.0, KP=1.0, A0=1.0, mu=1.0, n_cells=int(n),
                box_size=float(np.sqrt(n)), dt=float(dt), scheme="euler", equilibration_steps=0,
                production_steps=int(prod), replica=int(replica), seed_entropy=12345,
                spawn_key=np.asarray([replica], np.int64), spvmpi_version="synthetic",
                numpy_version=np.__version__, numba_version="", h5py_version="",
                wall_time_s=0.0, cell_steps_per_s=0.0, flips=0, substeps=0, rebuilds=0,
                status="done", reason="", observables=list(obs))


def write_synthetic_run(run_dir, p0s=(3.6, 3.9), Js=(0.0, 2.0), n_cells=64, replicas=2,
                        frame_steps=None, n_series=2000, dt=0.01, seed=0, with_frames=True,
                        p0_melt=3.8, J_flock=1.0):
    """Write a run folder of synthetic tasks whose phases are known by construction.

    For p0 < ``p0_melt`` the cells are caged (solid: OU in traps, q = 3.70); otherwise they
    diffuse (liquid: Brownian, D = 0.2, q = 3.95). The phi series switches between random and
    ordered orientations (:func:`switching_phi_series`) with ordered fraction
    1/(1 + exp(-(J - J_flock)/0.3)), so chi_phi peaks at J = ``J_flock``; for J > J_flock all
    cells also share a drift of speed 0.3 along a random direction (removed by the CM frame).
    Angles are Brownian with D_r = 0.5. Returns the list of written paths.
    """
    rng = np.random.default_rng(seed)
    run_dir = Path(run_dir)
    if frame_steps is None:
        from .schedule import frame_schedule
        frame_steps = frame_schedule(20000, 2000, 2000, 5)
    frame_steps = np.asarray(frame_steps, np.int64)
    paths = []
    tid = 0
    for ip, p0 in enumerate(p0s):
        for iJ, J in enumerate(Js):
            for rep in range(replicas):
                solid = p0 < p0_melt
                flock = J > J_flock
                ang = rng.uniform(0, 2 * np.pi)
                drift = (0.3 * np.cos(ang), 0.3 * np.sin(ang)) if flock else (0.0, 0.0)
                frac = 1.0 / (1.0 + np.exp(-(J - J_flock) / 0.3))
                phi = switching_phi_series(n_cells, n_series, rng, frac)
                series = dict(step=np.arange(1, n_series + 1, dtype=np.int64) * 10, phi=phi,
                              q=(3.70 if solid else 3.95) + 0.01 * rng.standard_normal(n_series),
                              energy=n_cells * (0.1 + 0.01 * rng.standard_normal(n_series)),
                              speed=0.5 + 0.01 * rng.standard_normal(n_series))
                frames = None
                if with_frames:
                    if solid:
                        pos = caged_frames(n_cells, frame_steps, dt, k=1.0, T=0.005, rng=rng,
                                           drift=drift)
                    else:
                        pos = brownian_frames(n_cells, frame_steps, dt, 0.2, rng, drift=drift)
                    th = brownian_angles(n_cells, frame_steps, dt, 0.5, rng)
                    frames = dict(step=frame_steps, positions=pos, theta=th)
                name = f"t{tid:05d}"
                path = run_dir / "tasks" / f"{name}.h5"
                obs = ["phi", "q", "energy", "speed"] + (["msd", "msd_theta", "mss_nn", "overlap"]
                                                        if with_frames else [])
                write_task_file(path, synthetic_attrs(name, (ip, iJ), p0, J, n_cells, rep, dt,
                                             int(frame_steps[-1]), obs), series, frames)
                paths.append(path)
                tid += 1
    return paths
