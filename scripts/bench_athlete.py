"""The athlete kicks' default solve against a plain CasADi Opti script, whole processes, one run.

    python scripts/bench_athlete.py [--repeat 3]
    python scripts/bench_athlete.py --converged [--repeat 2] [--configs athlete_front_kick ...]
    python scripts/bench_athlete.py --against OLD_TREE [--repeat 2] [--configs ...]

``--against``: each config's default from this tree and from OLD_TREE (e.g. ``git archive`` of the
commit before a change, unpacked), alternately in one run: before/after CPU times on the same load.

``--converged``: each config's default (the activation formulation, [mesh] refined to
mesh.tolerance) against the earlier default in the same run (the torque formulation on its one
N = 40 mesh: ``--set strength.formulation="torque" --set mesh.refine=false``), whole processes:
wall time, the meshes reached, all Ipopt iterations (starts, levels and the cross-check), the headline figure with
its error bar (docs/athlete.md "Converged"), and the process's CPU time (user + system, its
children's included): on a loaded machine the wall time is the load's, the CPU time about what the
same process takes idle (one thread of BLAS, OPENBLAS_NUM_THREADS=1 or kickocp.threads).

Planar max_speed (N = 40): ``python -m kickocp solve --config configs/athlete_front_kick.toml``
(the default start strategy) against scripts/peers/opti_athlete.py (the same discrete
problem: Radau-3, one torque per interval, the limits at the same points) from its two plain
guesses; the roundhouse max_speed likewise (the plain script collocates the quaternion as four
numbers, unit at the nodes); the min_time configs: the kickocp default only. Prints a
Markdown table (best wall time of the repeats, the cost and the iterations of the last run).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
CONFIGS = ("athlete_front_kick", "athlete_front_kick_min_time", "athlete_roundhouse_kick", "athlete_roundhouse_kick_min_time")


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(cmd, repeat, cpu=None, env=None, cwd=ROOT):
    """Best wall time of ``repeat`` runs of ``cmd`` and the last run's output; ``cpu`` (a list)
    gets each run's CPU time."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t, c = time.perf_counter(), _children_cpu()
        out = subprocess.run(cmd, capture_output=True, text=True, env=env or ENV, cwd=cwd)
        best = min(best, time.perf_counter() - t)
        if cpu is not None:
            cpu.append(_children_cpu() - c)
    return best, out


def kickocp_row(name, repeat, settings=(), tool="kickocp solve (default)", env=None, cwd=ROOT):
    with tempfile.TemporaryDirectory() as tmp:
        sets = [arg for kv in settings for arg in ("--set", kv)]
        cpu = []
        wall, _ = timed([sys.executable, "-m", "kickocp", "solve", "--config", f"configs/{name}.toml", "-q", "--out", tmp, *sets],
                        repeat, cpu, env, cwd)
        s = json.loads((Path(tmp) / "summary.json").read_text())
    levels = s.get("discretisation_error", {}).get("levels", [])
    errors = s.get("discretisation_error", {})
    crosses = errors.get("cross_checks", [errors["cross_check"]] if "cross_check" in errors else [])
    iterations = ((sum(e["iterations"] for e in s.get("starts", [])) or s["iterations"]) + sum(e["iterations"] for e in levels[1:])
                  + sum(c.get("iterations", 0) for c in crosses))
    return {"tool": tool, "config": name, "wall_s": wall, "cpu_s": min(cpu), "cost": s["cost"], "status": s["status"],
            "iterations": iterations, "summary": s}


OLD_DEFAULT = ('strength.formulation="torque"', "mesh.refine=false")


def _figure(s):
    k, e = s["kick"], s.get("discretisation_error", {})
    name = "final_time" if s["config"]["kick"]["objective"] == "min_time" else (
        "toe_speed_along_strike" if "toe_speed_along_strike" in k else "toe_speed_at_target")
    value = s["final_time"] if name == "final_time" else k[name]
    unit, digits = ("s", 6) if name == "final_time" else ("m/s", 4)
    bar = f" ± {e[name]['error']:.{digits}f}" if name in e else ""
    return f"{value:.{digits}f}{bar} {unit}"


def converged_table(configs, repeat):
    print("| config | solve | wall time (s, whole process) | CPU time (s) | meshes N | Ipopt iterations (all) | headline figure | status |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in configs:
        for settings, tool in (((), "converged (default)"), (OLD_DEFAULT, "torque formulation, N = 40 (earlier default)")):
            r = kickocp_row(name, repeat, settings, tool)
            s = r["summary"]
            levels = s.get("discretisation_error", {}).get("levels") or [{"N": s["N"]}]
            print(f"| {name} | {tool} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | {', '.join(str(level['N']) for level in levels)} "
                  f"| {r['iterations']} | {_figure(s)} | {r['status']} |", flush=True)


def against_table(configs, repeat, tree):
    """Each config's default solve from this tree and from ``tree`` (another checkout of kickocp: the
    code before a change, run in it, on its own configs), alternately, ``repeat`` times each: the
    CPU time of every run, the headline figure, the meshes. A loaded machine inflates both alike."""
    tree = Path(tree).resolve()  # its own working directory too: ``python -m`` puts that first on sys.path
    other = dict(os.environ, PYTHONPATH=str(tree) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    print("| config | code | CPU time (s, each run) | wall time (s, best) | meshes N | Ipopt iterations (all) | headline figure |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name in configs:
        runs = {"before": [], "after": []}
        for _ in range(repeat):
            for code, env, cwd in (("before", other, tree), ("after", ENV, ROOT)):
                runs[code].append(kickocp_row(name, 1, env=env, cwd=cwd))
        for code, rows in runs.items():
            s = rows[-1]["summary"]
            levels = s.get("discretisation_error", {}).get("levels") or [{"N": s["N"]}]
            cpu = " / ".join(f"{r['cpu_s']:.2f}" for r in rows)
            print(f"| {name} | {code} | {cpu} | {min(r['wall_s'] for r in rows):.2f} "
                  f"| {', '.join(str(level['N']) for level in levels)} | {rows[-1]['iterations']} | {_figure(s)} |", flush=True)


def opti_row(guess, repeat, roundhouse=False):
    cmd = [sys.executable, "scripts/peers/opti_athlete.py", "40", "--guess", guess] + (["--roundhouse"] if roundhouse else [])
    wall, out = timed(cmd, repeat)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return {"tool": f"plain Opti ({guess} guess)", "config": r["problem"], "wall_s": wall, "cost": r["cost"],
            "status": r["status"], "iterations": r["iterations"]}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--converged", action="store_true", help="the converged default against the earlier one")
    ap.add_argument("--configs", nargs="*", default=["athlete_front_kick", "athlete_front_kick_min_time"])
    ap.add_argument("--against", metavar="TREE", help="this tree's default solves against another checkout's, alternately")
    a = ap.parse_args(argv)
    if a.against:
        return against_table(a.configs, a.repeat, a.against)
    if a.converged:
        return converged_table(a.configs, a.repeat)
    rows = [kickocp_row("athlete_front_kick", a.repeat), opti_row("rest", a.repeat), opti_row("line", a.repeat)]
    rows += [kickocp_row(name, 1) for name in CONFIGS[1:3]]
    rows += [opti_row("rest", 1, roundhouse=True), opti_row("line", 1, roundhouse=True)]
    rows += [kickocp_row(CONFIGS[3], 1)]
    print("| config | tool | wall time (s, whole process) | cost | status | Ipopt iterations (all starts) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['config']} | {r['tool']} | {r['wall_s']:.2f} | {r['cost']:.8f} | {r['status']} | {r['iterations']} |")


if __name__ == "__main__":
    main()
