"""Measure the maximal-torus initial guess (thesis Eq. 3.1) against the default lift guess.

Run from the repository root: ``PYTHONPATH=$PWD python scripts/roundhouse_torus_benchmark.py``.
Prints a markdown table (iterations, Ipopt time, status, cost, t1 per config and guess); the
numbers in docs/roundhouse.md come from this script. Times are wall-clock on a shared machine.
Both guesses start the N = 60 NLP directly (``method.refine_from = 0``: the config's coarse start
would replace the lift guess by the N = 15 solution).
"""

from __future__ import annotations

import copy
import time

from kickocp import build_spec, load_config
from kickocp.kicks import build_problem
from kickocp.methods import solve
from kickocp.starts import torus_guess

VARIANTS = {
    "default": {},
    "radius 0.1": {"model": {"radius": 0.1}},
    "a = 2": {"cost": {"a": 2.0}},
    "b = 1": {"cost": {"b": 1.0}},
    "target angle 2.5": {"target": {"hip_angle": 2.5}},
    "target axis (0,1,2)": {"target": {"hip_axis": [0.0, 1.0, 2.0]}},
}


def merged(cfg, change):
    out = copy.deepcopy(cfg)
    for section, values in change.items():
        out[section].update(values)
    return out


def main():
    base = load_config("configs/roundhouse_kick.toml")
    base["method"]["refine_from"] = 0
    print("| config | guess | status | iterations | solve time (s) | cost | t1 |")
    print("|---|---|---|---|---|---|---|")
    for name, change in VARIANTS.items():
        cfg = merged(base, change)
        default = solve(cfg)
        t0 = time.perf_counter()
        guess, planar = torus_guess(build_spec(cfg))
        planar_time = time.perf_counter() - t0
        torus = solve(cfg, problem=build_problem(cfg), guess=guess)
        for label, r, extra in (("lift (default)", default, ""), ("torus", torus, f" + {planar_time:.1f} planar")):
            s = r.summary
            print(f"| {name} | {label} | {s['status']} | {s['iterations']} | {s['solve_time_s']:.1f}{extra} "
                  f"| {s['cost']:.8f} | {s['final_time']:.5f} |", flush=True)


if __name__ == "__main__":
    main()
