"""Load a run into pandas and draw its (p0, J) phase diagram.

One row per state point (replica means, errors across replicas) from ``spvmpi.results``; the
order parameter φ as a map over (p0, J), and φ against J with error bars, for the largest N.

    mpirun -n 2 python -m spvmpi run jobs/demo.toml      # makes runs/demo (a few minutes)
    python examples/phase_diagram_pandas.py runs/demo --out example_out
"""
import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import spvmpi
from spvmpi.analysis.figures import cell_edges, legend_outside


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", nargs="+", help="one or more run folders")
    ap.add_argument("--out", default="example_out", help="output folder")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    points = spvmpi.results(args.run_dir, per="point")
    N = points["N"].max()
    pts = points[points["N"] == N]
    print(pts[["p0", "J", "n_replicas", "phi", "phi_err", "q", "q_err"]].to_string(index=False))
    phi = pts.pivot_table(index="J", columns="p0", values="phi")

    fig = Figure(figsize=(9, 3.8), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    # cells bounded by the midpoints of the (non-uniform) grid, none beyond the sampled range;
    # the state points themselves marked
    im = a1.pcolormesh(cell_edges(phi.columns), cell_edges(phi.index), phi.values, shading="flat",
                       vmin=0, vmax=1)
    P0, JJ = np.meshgrid(phi.columns, phi.index)
    a1.plot(P0.ravel(), JJ.ravel(), "k.", ms=3)
    fig.colorbar(im, ax=a1, label=r"$\varphi$")
    a1.set_xlabel("$p_0$")
    a1.set_ylabel(r"$J$ [$\mu K_A A_0$]")
    a1.set_title(f"order parameter, N = {N} (dots: state points)")
    for p0, g in pts.groupby("p0"):
        g = g.sort_values("J")
        a2.errorbar(g["J"], g["phi"], yerr=g["phi_err"], fmt="o-", ms=3, label=f"p0 = {p0:g}")
    a2.axhline(np.sqrt(np.pi / (4 * N)), ls=":", color="k", label=r"$\sqrt{\pi/4N}$")
    a2.set_xlabel(r"$J$ [$\mu K_A A_0$]")
    a2.set_ylabel(r"$\varphi$")
    a2.set_title(f"N = {N}")
    legend_outside(a2)
    fig.savefig(out / "phase_diagram.png", dpi=100)
    points.to_csv(out / "points.csv", index=False)
    print(f"wrote {out / 'phase_diagram.png'} and {out / 'points.csv'} ({len(points)} points)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
