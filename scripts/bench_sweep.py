"""Benchmark of kickocp sweep: speed-up from 1 to 2 workers, and continuation against cold solves.

Runs ``kickocp sweep --config configs/planar_front_kick.toml --vary cost.a=0.5:2.0:16`` on a
local Dask cluster of 1 worker and of 2 workers (each ``--repeat`` times, alternating, best
taken), all in this one run, and prints the speed-up ratio: of the study alone (``study.json``'s
``elapsed_s``: first submit to last point, the cluster already up) and of the whole command
(cluster start-up and interpreter included), and the study's own ceiling (its 1-worker run's
per-worker build against the rest: Amdahl's bound on 2 workers). Then iterations per point: the study's
(continuation from a neighbour, roots cold) against a cold solve of every point from the default
guess. Beside them, after each pair of studies, the machine's own 2-process ceiling (a pure-Python
loop in two processes against one; the load average is printed with it): a ratio below about 2x
there means the cores were shared with other jobs, and the study's ratio is bounded by it.
Timings only; correctness is tested in tests/test_studies_*.py.

    python scripts/bench_sweep.py [--vary cost.a=0.5:2.0:16] [--repeat 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CONFIG = "configs/planar_front_kick.toml"


def run_study(vary: str, workers: int, out: Path, extra: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [sys.executable, "-m", "kickocp", "sweep", "--config", CONFIG, "--vary", vary, "--workers", str(workers),
           "--out", str(out), "-q", *extra]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"sweep failed ({p.returncode}): {p.stderr[-2000:]}")
    from kickocp.studies import table

    info = table.read_study(out)
    return {"workers": workers, "wall_s": wall, "study_s": info["elapsed_s"], "rows": table.read_csv(out)}


# The machine's own ceiling, measured beside the studies: the same pure-Python loop twice in one
# process against once in each of two processes started together. On an idle 2-core machine
# about 2x; with other jobs on the cores (and the kernel sharing CPU time between sessions, not
# processes: sched_autogroup) it falls towards 1x, and no study can beat it.
BURN = "s = 0\nfor i in range({n}): s += i * i\n"
BURN_N = 4_000_000


def parallel_ceiling() -> float:
    def run(copies: int, units: int) -> float:
        code = BURN.format(n=BURN_N) * units
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-S", "-c", code]) for _ in range(copies)]
        for proc in procs:
            proc.wait()
        return time.perf_counter() - t0

    return run(1, 2) / run(2, 1)


def cold_iterations(rows, keys, sets) -> list[int]:
    """Every point solved cold (from the default guess) by one DirectSolver, as a sweep's root is."""
    from kickocp import DirectSolver, apply_override, load_config
    from kickocp.studies.plan import _nested

    cfg = load_config(ROOT / CONFIG)
    for s in sets:
        cfg = apply_override(cfg, s)
    solver = DirectSolver(cfg)
    out = []
    for r in rows:
        result = solver.solve(warm=False, **_nested({k: r[k] for k in keys}))
        assert result.solved and abs(result.cost - r["cost"]) <= 1e-8 * abs(r["cost"]), (r, result.cost)
        out.append(result.summary["iterations"])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vary", default="cost.a=0.5:2.0:16")
    ap.add_argument("--repeat", type=int, default=2, help="runs per worker count, alternating; the best is reported")
    ap.add_argument("--json", help="also write the numbers here")
    ap.add_argument("--set", action="append", default=[], help="passed to kickocp sweep (--set method.N=20)")
    ap.add_argument("--figure", help="also draw the 1-worker study's curve to this PNG (docs/figures/study_cost_a.png)")
    args = ap.parse_args(argv)
    extra = [a for s in args.set for a in ("--set", s)]
    runs = {1: [], 2: []}
    ceilings, loads = [], [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            for workers in (1, 2):
                runs[workers].append(run_study(args.vary, workers, Path(tmp) / f"w{workers}-{k}", extra))
            ceilings.append(parallel_ceiling())
            loads.append(os.getloadavg()[0])
        if args.figure:
            from kickocp.studies import table
            from kickocp.studies.plot import curve_figure
            from kickocp.viz.style import save

            study = Path(tmp) / "w1-0"
            key = args.vary.split("=", 1)[0]
            save(curve_figure(table.read_study(study), table.read_csv(study), key), Path(args.figure), "png")
    best = {w: {"study_s": min(r["study_s"] for r in rs), "wall_s": min(r["wall_s"] for r in rs), "rows": rs[0]["rows"]}
            for w, rs in runs.items()}
    rows1, rows2 = best[1]["rows"], best[2]["rows"]
    identical = [r["cost"] for r in rows1] == [r["cost"] for r in rows2]
    keys = [args.vary.split("=", 1)[0]]
    cont = [r["iterations"] for r in rows1]
    warm = [r["iterations"] for r in rows1 if r["start"] == "warm"]
    cold = cold_iterations(rows1, keys, args.set)
    report = {
        "command": f"kickocp sweep --config {CONFIG} --vary {args.vary}", "points": len(rows1),
        "solved": sum(r["status"] == "solved" for r in rows1), "cores": os.cpu_count(),
        "study_s": {w: best[w]["study_s"] for w in (1, 2)}, "wall_s": {w: best[w]["wall_s"] for w in (1, 2)},
        "speedup_study": best[1]["study_s"] / best[2]["study_s"], "speedup_wall": best[1]["wall_s"] / best[2]["wall_s"],
        "costs_identical_1_vs_2_workers": identical,
        "iterations_per_point_continuation": sum(cont) / len(cont), "iterations_per_warm_point": sum(warm) / max(1, len(warm)),
        "iterations_per_point_cold": sum(cold) / len(cold), "roots": sum(r["start"] == "cold" for r in rows1),
        "retried_cold": sum(r["start"] == "retried cold" for r in rows1), "repeat": args.repeat,
        "ceiling_speedup": max(ceilings), "load_average": max(loads),
    }
    # The study's own ceiling: each worker pays the solver's build once (the 1-worker study's
    # build_time_s, its one worker's), a second worker halves only the rest (Amdahl; generous:
    # the first certificate's set-up, the chains' lengths and Dask's round trips left out)
    build = sum(r.get("build_time_s") or 0.0 for r in rows1)
    t1 = report["study_s"][1]
    report["build_s"], report["ceiling_build"] = build, t1 / (build + (t1 - build) / 2)
    print(f"{report['command']}: {report['solved']}/{report['points']} solved, {report['cores']} cores, best of {args.repeat}")
    print(f"  study time  1 worker {report['study_s'][1]:.3f} s   2 workers {report['study_s'][2]:.3f} s   "
          f"speed-up {report['speedup_study']:.2f}x")
    print(f"  whole command  1 worker {report['wall_s'][1]:.2f} s   2 workers {report['wall_s'][2]:.2f} s   "
          f"speed-up {report['speedup_wall']:.2f}x (cluster start-up included)")
    print(f"  the machine's own ceiling in this run: {report['ceiling_speedup']:.2f}x (a pure-Python loop in 2 processes "
          f"against 1, best of {args.repeat}; load average up to {report['load_average']:.1f})")
    print(f"  the study's own ceiling: {report['ceiling_build']:.2f}x (each worker builds its solver, "
          f"{report['build_s']:.3f} s of the 1-worker study's {t1:.3f} s; a second worker halves only the rest)")
    print(f"  costs on 1 and 2 workers bit-identical: {identical}")
    print(f"  iterations per point (a warm point's: its Newton steps, or Ipopt's iterations where Ipopt solved it): "
          f"continuation {report['iterations_per_point_continuation']:.2f} "
          f"({report['roots']} cold roots, warm points {report['iterations_per_warm_point']:.2f}, "
          f"{report['retried_cold']} retried cold); cold solves {report['iterations_per_point_cold']:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    main()
