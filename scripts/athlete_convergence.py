"""The convergence tables of docs/athlete.md and docs/direct.md ("Converged solves").

    python scripts/athlete_convergence.py [--configs athlete_front_kick ...] [--toy] [--deep] [--continuous]
    python scripts/athlete_convergence.py --configs athlete_roundhouse_kick --results DIR --no-earlier
    python scripts/athlete_convergence.py --sensitivities --configs athlete_roundhouse_kick athlete_roundhouse_kick_min_time [--results DIR]

For each athlete config: its converged default solve (kickocp.solve: the activation formulation,
[mesh] refined), one row per mesh level (N, the headline figure, its cost, status, iterations,
time), then the error bars; and the earlier default (torque formulation, no refinement) at
N = 40, 80, 160 beside it. ``--continuous``: the continuous optimum's evidence, the levels
refined on to N = 1280 (one control per interval), each level's mesh with the controls at the
collocation points (the cross-check), and multiple shooting (RK4, 8 steps per interval) at 160 and 320.
``--results DIR``: the default solves saved in DIR/<config name> (``kickocp solve --out``) instead of
solving (the times are the saved run's); ``--no-earlier``: without the earlier default's rows;
``--sensitivities``: only each default's strength sensitivities (the roundhouse's: one mesh, the torque formulation). ``--toy``: the minimum-time double integrator of
tests/test_mesh_levels.py (t* = 2), levels N = 5, 15, 45.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from kickocp import solve  # noqa: E402
from kickocp.config import load_config, resolve, with_values  # noqa: E402
from kickocp.mesh_levels import headline_figures, solve_converged  # noqa: E402
from kickocp.result import load  # noqa: E402


def _headline_name(s):
    if s["config"]["kick"]["objective"] == "min_time":
        return "final_time"
    return "toe_speed_along_strike" if s["config"]["kick"]["strike_direction"] else "toe_speed_at_target"


def athlete_rows(name, results=None, earlier=True):
    cfg = load_config(ROOT / "configs" / f"{name}.toml")
    t = time.perf_counter()
    result = load(results / name) if results else solve(cfg)
    wall = result.summary["discretisation_error"]["time_s"] if results else time.perf_counter() - t
    s, e = result.summary, result.summary["discretisation_error"]
    figure = _headline_name(s)
    print(f"\n{name}: {s['status']}, {wall:.1f} s in all (levels {e['time_s']:.1f} s)\n")
    print(f"| N | {figure.replace('_', ' ')} | cost | status | iterations | time (s) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for level in e["levels"]:
        defect = f", defect {level['max_defect']:.1e}" if "max_defect" in level else ""
        print(f"| {level['N']} | {level[figure]:.6f} | {level['cost']:.8f} | {level['status']}{defect} | {level['iterations']} "
              f"| {level['time_s']:.2f} |")
    for cross in e.get("cross_checks", [e["cross_check"]] if "cross_check" in e else []):
        value = f"{cross[figure]:.6f}" if figure in cross else "-"
        print(f"| {cross['N']} (controls at the {cross['controls']}: the cross-check) | {value} | "
              f"{cross.get('cost', float('nan')):.8f} | {cross['status']} | {cross['iterations']} | {cross['time_s']:.2f} |")
    for key in dict.fromkeys(("cost", "final_time", figure, *headline_figures(result))):  # the toe speed of a min_time too
        est = e[key]
        print(f"\n{key}: {est['value']:.8f} ± {est['error']:.2e} (relative {est['relative']:.1e}; {est['method']})", end="")
    print()
    print(sensitivity_table(s))
    if not earlier:
        return
    print(f"\nthe earlier default (torque formulation, one mesh) for {name}:\n")
    print(f"| N | {figure.replace('_', ' ')} | cost | status |")
    print("| --- | --- | --- | --- |")
    for N in (40, 80, 160):
        old = solve(with_values(cfg, {"strength": {"formulation": "torque"}, "mesh": {"refine": False}, "method": {"N": N}}))
        f = headline_figures(old)
        print(f"| {N} | {f[figure]:.6f} | {f['cost']:.8f} | {old.status} |", flush=True)


def sensitivity_table(s) -> str:
    """The summary's strength sensitivities, ranked (docs/athlete.md "What the kick hinges on")."""
    sens = s["sensitivities"]
    lines = [f"\n| parameter | value | {sens['figure'].replace('_', ' ')} ({sens['unit']}) |", "| --- | --- | --- |"]
    lines += [f"| {r['parameter']} | {r['value']:g} | {r['figure_per_percent']:+.5f} |" for r in sens["parameters"]]
    return "\n".join(lines)


def toy():
    from test_mesh_levels import double_integrator

    cfg = resolve({"method": {"N": 5, "controls": "intervals"}, "verify": {"second_order": False},
                   "mesh": {"refine": True, "tolerance": 1e-3, "factor": 3, "max_N": 135}})
    r = solve_converged(cfg, problem=double_integrator())
    e = r.summary["discretisation_error"]
    print("| N | t1 (s) | t1 − 2 (s) |\n| --- | --- | --- |")
    for level in e["levels"]:
        print(f"| {level['N']} | {level['final_time']:.6f} | {level['final_time'] - 2:.2e} |")
    t1 = e["final_time"]
    print(f"\nt1 = {t1['value']:.6f} ± {t1['error']:.2e} s ({t1['method']}); extrapolated {t1['extrapolated']:.7f}")


def deep(name="athlete_front_kick", max_N=640):
    """The levels past the default's stop (mesh.tolerance 1e-9, up to max_N, certificate off)."""
    cfg = with_values(load_config(ROOT / "configs" / f"{name}.toml"),
                      {"mesh": {"tolerance": 1e-9, "max_N": max_N}, "verify": {"second_order": False}})
    r = solve(cfg)
    figure = _headline_name(r.summary)
    print(f"| N | {figure.replace('_', ' ')} | change from the coarser level | cost | status | iterations | time (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    prev = None
    for level in r.summary["discretisation_error"]["levels"]:
        change = "-" if prev is None else f"{level[figure] - prev:+.2e}"
        print(f"| {level['N']} | {level[figure]:.6f} | {change} | {level['cost']:.8f} | {level['status']} "
              f"| {level['iterations']} | {level['time_s']:.1f} |")
        prev = level[figure]


def continuous(name="athlete_front_kick", max_N=1280):
    """docs/athlete.md "The continuous optimum": one control per interval to N = 1280, each from the
    one before; the same meshes with a control per collocation point and by multiple shooting."""
    from kickocp.mesh_levels import NEAR_OPTIMUM, _solve_level, refined_guess
    from kickocp.direct import guess_from_result

    cfg = with_values(load_config(ROOT / "configs" / f"{name}.toml"), {"verify": {"second_order": False}})
    r = solve(with_values(cfg, {"mesh": {"cross_check": False, "max_N": 160}}))  # the table starts at N = 160
    figure = _headline_name(r.summary)
    level = with_values(r.summary["config"], {"mesh": {"refine": False}, "method": {"N": r.summary["N"]},
                                              "solver": {"ipopt": {**cfg["solver"]["ipopt"], **NEAR_OPTIMUM}}})
    r.summary["config"] = level
    digits = 7 if figure == "final_time" else 6
    print("| N | one control per interval | a control per collocation point | multiple shooting, RK4 x 8 |")
    print("| --- | --- | --- | --- |")
    N = r.summary["N"]
    while True:
        cells = [f"{headline_figures(r)[figure]:.{digits}f} ({r.status}, defect {r.summary['max_defect']:.1e})"]
        for changes in ({"method": {"controls": "points"}}, {"method": {"name": "ms", "substeps": 8}}):
            if changes["method"].get("name") == "ms" and N > 320:
                cells.append("-")
                continue
            other, _, _ = _solve_level(with_values(level, changes), None, guess_from_result(r), False)
            cells.append(f"{headline_figures(other)[figure]:.{digits}f} ({other.status})")
        print(f"| {N} | " + " | ".join(cells) + " |", flush=True)
        if N * 2 > max_N:
            break
        N *= 2
        level = with_values(level, {"method": {"N": N}})
        r, _, _ = _solve_level(level, None, refined_guess(r, 2), False)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--configs", nargs="*", default=["athlete_front_kick", "athlete_front_kick_min_time"])
    ap.add_argument("--toy", action="store_true")
    ap.add_argument("--deep", action="store_true", help="levels up to N = 640 past the default's stop")
    ap.add_argument("--continuous", action="store_true", help="the continuous optimum's evidence, N up to 1280")
    ap.add_argument("--results", type=Path, help="read the default solves saved in RESULTS/<config name>")
    ap.add_argument("--no-earlier", action="store_true", help="without the earlier default (torque formulation) rows")
    ap.add_argument("--sensitivities", action="store_true", help="only the defaults' strength sensitivity tables")
    a = ap.parse_args(argv)
    if a.sensitivities:
        for name in a.configs:
            s = (load(a.results / name) if a.results else solve(load_config(ROOT / "configs" / f"{name}.toml"))).summary
            print(f"\n{name} ({s['status']}; {s['sensitivities']['time_s']:.1f} s for the table):")
            print(sensitivity_table(s))
        return None
    if a.toy:
        return toy()
    if a.continuous:
        for name in a.configs:
            print(f"\n{name}:\n")
            continuous(name)
        return None
    if a.deep:
        for name in a.configs:
            deep(name)
        return None
    for name in a.configs:
        athlete_rows(name, a.results, not a.no_earlier)


if __name__ == "__main__":
    main()
