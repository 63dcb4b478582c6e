"""The verification and second-order table of docs/direct.md ("What solved guarantees").

Solves every shipped config that solves, by collocation and by multiple shooting, and prints one
Markdown row per solve: status, each verification value, the second-order verdict, the smallest
reduced-Hessian eigenvalue, the tangent-space dimension and the certificate's time next to the
solve's. Then the in-plane roundhouse target (the embedded planar kick, a saddle) with and
without the saddle escape.

    PYTHONPATH=. python scripts/verify_table.py
"""

from __future__ import annotations

import math

from kickocp.config import load_config, with_values
from kickocp.direct import solve

CONFIGS = ["planar_front_kick", "planar_front_kick_region", "planar_front_kick_thesis", "roundhouse_kick"]


def row(name, method, r):
    s = r.summary
    c, so = s["verification"]["checks"], s["second_order"]
    return (f"| {name} | {method} | {s['status']} | {c['max_defect']['value']:.2e} | {c['boundary_residual']['value']:.1e} "
            f"| {c['bounds']['value']:.1e} | {c['constraints']['value']:.1e} | {c['path_between_nodes']['value']:.1e} "
            f"| {so['verdict']} | {so['min_eigenvalue']:.4g} | {so['tangent_dimension']} | {so['time_s']:.2f} "
            f"| {s['solve_time_s']:.2f} |")


def main():
    print("| config | method | status | max defect | boundary | bounds | constraints | between nodes "
          "| second order | min eigenvalue | tangent dim | certificate (s) | solve (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in CONFIGS:
        for method in ("collocation", "ms"):
            r = solve(with_values(load_config(f"configs/{name}.toml"), {"method": {"name": method}}))
            print(row(name, method, r), flush=True)
    in_plane = {"target": {"hip_axis": [0.0, 1.0, 0.0], "hip_angle": math.pi / 2}}
    for escapes in (0, 3):
        r = solve(with_values(load_config("configs/roundhouse_kick.toml"), {**in_plane, "verify": {"max_escapes": escapes}}))
        so = r.summary["second_order"]
        print(f"in-plane target, max_escapes = {escapes}: {r.status}, cost {r.cost:.10g}, t1 {r.final_time:.6g}, "
              f"{so['verdict']} (min eigenvalue {so['min_eigenvalue']:.4g}); escaped: "
              + ", ".join(f"{e['cost']:.10g} (eigenvalue {e['min_eigenvalue']:.4g}) -> {e['reached_cost']:.10g}"
                          for e in r.summary.get("escaped_saddles", [])), flush=True)


if __name__ == "__main__":
    main()
