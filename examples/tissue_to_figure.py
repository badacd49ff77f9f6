"""From a tissue to a figure with the Python API (no job file, no run folder).

Makes a random tissue, lets it relax, records log-spaced frames, and draws its mean-square
displacement with the notebook figure functions; saves the final state as a GSD file that
OVITO, freud or gsd.hoomd open (and spvmpi continues bit for bit). Units: length √A0, time
1/(μ K_A A0).

    python examples/tissue_to_figure.py                 # N = 100, 20 000 steps (~20 s)
    python examples/tissue_to_figure.py --cells 16 --steps 400 --out /tmp/ex
"""
import argparse
from pathlib import Path


import spvmpi
from spvmpi.analysis.motion import msd
from spvmpi.analysis.figures import draw_msd
from spvmpi.analysis.schedule import frame_schedule
from spvmpi.io.gsd import tissue_to_gsd


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=100)
    ap.add_argument("--steps", type=int, default=20000, help="production steps (dt = 0.01)")
    ap.add_argument("--out", default="example_out", help="output folder")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    curves = []
    for p0 in (3.6, 3.9):  # solid-like and liquid-like shape index, J = 1
        params = spvmpi.ModelParams(p0=p0, J=1.0, v0=1.0, Dr=0.5)
        tissue = spvmpi.Tissue.random(args.cells, seed=1)
        tissue.advance(params, args.steps // 4, dt=0.01, seed=2)  # relax
        frames = frame_schedule(args.steps, args.steps // 4, args.steps // 2, 6) + tissue.step
        rec = tissue.advance(params, args.steps + 1, dt=0.01, seed=3, frame_steps=frames)
        c = msd(rec["frame_positions"], rec["frame_step"], dt=0.01)
        curves.append(dict(label=f"p0 = {p0:g}", t=c.t, value=c.value, sem=c.sem))
        print(f"p0 = {p0}: q = {tissue.shape_index():.3f}, MSD at the longest lag "
              f"{c.value[-1]:.3g} A0")
        tissue_to_gsd(tissue, out / f"tissue_p0={p0:g}.gsd")

    fig = draw_msd(curves, D0=1.0 ** 2 / (2 * 0.5), N=args.cells, J=1.0)
    fig.savefig(out / "msd.png", dpi=100)
    print(f"wrote {out / 'msd.png'} and {len(curves)} GSD files")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
