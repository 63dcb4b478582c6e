"""Energy error against step size on the chaotic planar case (thesis Figs 3.1/3.2).

The planar leg is released from rest with the whole leg horizontal (hip_angle = pi/2,
knee_angle = 0) and falls without torques over t in [0, 100]. For each integrator and step the
table gives the largest |H(t) - H(0)|, the error at t = 100 (a drifting method ends near its
maximum, a symplectic one need not), the observed order between consecutive steps
(log2 of the ratio of the maxima: the steps halve), and with ``--times`` the wall time of each
integration (not in the doc: it varies with the machine's load).

    PYTHONPATH=$PWD python scripts/energy_table.py [--t-end 100] [--steps 0.04 0.02 ...] [--times] [--plot F.png]

Prints a Markdown table (the one in docs/simulate.md; tests/test_doc_numbers.py regenerates and
compares it); ``--plot`` also draws the maxima against
the step on log-log axes (docs/img/energy_error.png).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from kickocp.models import PlanarFrontKick
from kickocp.simulate import ConstantTorque, simulate

METHODS = ("rk4", "midpoint", "gauss4", "gauss6")


COLUMNS = ("integrator", "step", "max abs(H error)", "abs(H error) at t_end", "observed order")


def rows(t_end=100.0, steps=(0.04, 0.02, 0.01, 0.005, 0.0025), methods=METHODS, cvodes=(1e-10, 1e-12)):
    """One dict per table row: integrator, step, max_error, final_error, order, wall_time_s."""
    model, zero = PlanarFrontKick(), ConstantTorque([0.0, 0.0])
    start = np.array([math.pi / 2, 0.0, 0.0, 0.0])
    out = []
    for name in methods:
        previous = None
        for h in steps:
            sim = simulate(model, start, zero, t_end, h, name)
            if sim.failure:
                out.append({"integrator": name, "step": h, "failure": sim.failure, "wall_time_s": sim.wall_time_s})
                previous = None
                continue
            err = float(np.max(np.abs(sim.energy_error)))
            order = None if previous is None else math.log(previous[1] / err) / math.log(previous[0] / h)
            out.append({"integrator": name, "step": h, "max_error": err, "final_error": abs(float(sim.energy_error[-1])),
                        "order": order, "wall_time_s": sim.wall_time_s})
            previous = (h, err)
    for tol in cvodes:
        # Output every 0.01 (the tolerance, not the output grid, sets CVODES's accuracy).
        sim = simulate(model, start, zero, t_end, 0.01, "cvodes", tolerance=tol)
        out.append({"integrator": f"cvodes, tol {tol:g}", "step": None, "max_error": float(np.max(np.abs(sim.energy_error))),
                    "final_error": abs(float(sim.energy_error[-1])), "order": None, "wall_time_s": sim.wall_time_s})
    return out


def markdown(table, times=False) -> str:
    """The Markdown table docs/simulate.md prints (``times``: a wall-time column, not in the doc)."""
    header = COLUMNS + (("wall time (s)",) if times else ())
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in table:
        step = "adaptive" if r["step"] is None else f"{r['step']:g}"
        if "failure" in r:
            cells = [r["integrator"], step, f"failed: {r['failure']}", "", ""]
        else:
            order = "" if r["order"] is None else f"{r['order']:.2f}"
            cells = [r["integrator"], step, f"{r['max_error']:.2e}", f"{r['final_error']:.2e}", order]
        if times:
            cells.append(f"{r['wall_time_s']:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=100.0)
    parser.add_argument("--steps", type=float, nargs="+", default=[0.04, 0.02, 0.01, 0.005, 0.0025])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--cvodes", type=float, nargs="*", default=[1e-10, 1e-12], help="CVODES tolerances for reference rows")
    parser.add_argument("--times", action="store_true", help="add each integration's wall time (varies with the load)")
    parser.add_argument("--plot", metavar="FILE", help="also write the error-vs-step figure")
    args = parser.parse_args(argv)

    print(f"Chaotic planar case, leg released horizontal from rest, t in [0, {args.t_end:g}]\n")
    table = rows(args.t_end, args.steps, args.methods, args.cvodes)
    print(markdown(table, args.times))
    if args.plot:
        curves = {}
        for r in table:
            if r["step"] is not None and "failure" not in r:
                curves.setdefault(r["integrator"], []).append((r["step"], r["max_error"]))
        plot(curves, args.t_end, args.plot)


def plot(curves, t_end, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, points in curves.items():
        h, err = np.array(points).T
        ax.loglog(h, err, "o-", label=name)
    from matplotlib.ticker import FixedLocator, NullFormatter

    steps = sorted({h for points in curves.values() for h, _ in points})
    ax.xaxis.set_major_locator(FixedLocator(steps))  # the measured steps, labelled plainly:
    ax.set_xticklabels([f"{h:g}" for h in steps])  # log-axis minor labels overlapped each other
    ax.xaxis.set_minor_formatter(NullFormatter())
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
