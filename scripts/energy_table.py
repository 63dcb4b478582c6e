"""Energy error against step size on the chaotic planar case (thesis Figs 3.1/3.2).

The planar leg is released from rest with the whole leg horizontal (hip_angle = pi/2,
knee_angle = 0) and falls without torques over t in [0, 100]. For each integrator and step the
table gives the largest |H(t) - H(0)|, the error at t = 100 (a drifting method ends near its
maximum, a symplectic one need not), the observed order between consecutive steps
(log2 of the ratio of the maxima: the steps halve), and the wall time of the integration.

    PYTHONPATH=$PWD python scripts/energy_table.py [--t-end 100] [--steps 0.04 0.02 ...] [--plot F.png]

Prints a Markdown table (the one in docs/simulate.md); ``--plot`` also draws the maxima against
the step on log-log axes (docs/img/energy_error.png).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from kickocp.models import PlanarFrontKick
from kickocp.simulate import ConstantTorque, simulate

METHODS = ("rk4", "midpoint", "gauss4", "gauss6")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=100.0)
    parser.add_argument("--steps", type=float, nargs="+", default=[0.04, 0.02, 0.01, 0.005, 0.0025])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--cvodes", type=float, nargs="*", default=[1e-10, 1e-12], help="CVODES tolerances for reference rows")
    parser.add_argument("--plot", metavar="FILE", help="also write the error-vs-step figure")
    args = parser.parse_args(argv)

    model, zero = PlanarFrontKick(), ConstantTorque([0.0, 0.0])
    start = np.array([math.pi / 2, 0.0, 0.0, 0.0])
    print(f"Chaotic planar case, leg released horizontal from rest, t in [0, {args.t_end:g}]\n")
    print("| integrator | step | max abs(H error) | abs(H error) at t_end | observed order | wall time (s) |")
    print("|---|---|---|---|---|---|")
    curves = {}
    for name in args.methods:
        previous = None
        for h in args.steps:
            sim = simulate(model, start, zero, args.t_end, h, name)
            if sim.failure:
                print(f"| {name} | {h:g} | failed: {sim.failure} | | | {sim.wall_time_s:.2f} |")
                previous = None
                continue
            err = float(np.max(np.abs(sim.energy_error)))
            order = "" if previous is None else f"{math.log(previous[1] / err) / math.log(previous[0] / h):.2f}"
            print(f"| {name} | {h:g} | {err:.2e} | {abs(sim.energy_error[-1]):.2e} | {order} | {sim.wall_time_s:.2f} |")
            previous = (h, err)
            curves.setdefault(name, []).append((h, err))
    for tol in args.cvodes:
        # Output every 0.01 (the tolerance, not the output grid, sets CVODES's accuracy).
        sim = simulate(model, start, zero, args.t_end, 0.01, "cvodes", tolerance=tol)
        err = float(np.max(np.abs(sim.energy_error)))
        print(f"| cvodes, tol {tol:g} | adaptive | {err:.2e} | {abs(sim.energy_error[-1]):.2e} | | {sim.wall_time_s:.2f} |")
    if args.plot:
        plot(curves, args.t_end, args.plot)


def plot(curves, t_end, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, points in curves.items():
        h, err = np.array(points).T
        ax.loglog(h, err, "o-", label=name)
    ax.set_xlabel("step size [s]")
    ax.set_ylabel(f"max |H(t) - H(0)| over [0, {t_end:g}] [J]")
    ax.set_title("Energy error of the uncontrolled planar leg")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
