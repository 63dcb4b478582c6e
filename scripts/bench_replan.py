"""Benchmark of kickocp replan (issue 21's targets; docs/replan.md prints its tables).

    OPENBLAS_NUM_THREADS=1 python scripts/bench_replan.py [--runs 200] [--workers 2] [--no-peer]

Per controller step, in the same run: kickocp's real-time iteration (preparation + feedback),
its full Ipopt re-solve, and the do-mpc peer (scripts/peers/dompc_replan.py: do-mpc's MPC, Ipopt
to convergence on its collocation NLP of the same kick). Wall time and the thread's CPU time
(on a shared machine CPU time is what the controller itself spent; the load average is printed).
Then the closed-loop figures of the shipped configs and, with --runs, the random-target study.
Targets (issue 21): front kick at 5 ms: p99 <= 5 ms; roundhouse at 10 ms: p99 <= 10 ms; >= 5x
faster per step than do-mpc; front jump: closed-loop miss <= 1 cm, open loop >= 5 cm, toe speed
within 5 % of the offline optimum; front random 200 runs: hit rate >= 95 %.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

from kickocp.config import load_config  # noqa: E402
from kickocp.replan.episode import run_once  # noqa: E402
from kickocp.replan.run import summary  # noqa: E402
from kickocp.replan.setup import build_setup  # noqa: E402


def ms(seconds) -> dict:
    v = 1e3 * np.asarray(seconds, float)
    return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "max": float(v.max())}


def row(name, figures) -> str:
    return f"| {name} | {figures['p50']:.2f} | {figures['p99']:.2f} | {figures['max']:.2f} |"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=0, help="random-target study runs (0: skip)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-peer", action="store_true", help="skip do-mpc")
    parser.add_argument("--kicks", default="front,roundhouse")
    parser.add_argument("--json", default=str(ROOT / "results" / "bench_replan.json"),
                        help="where the figures go (scripts/replan_tables.py reads them)")
    args = parser.parse_args(argv)
    record = {"load_average_start": list(os.getloadavg()), "kicks": {}}
    print(f"load average at start: {', '.join(f'{v:.1f}' for v in os.getloadavg())} (2 cores)")
    configs = {"front": "configs/replan_front_jump.toml", "roundhouse": "configs/replan_roundhouse_jump.toml"}
    for kick in args.kicks.split(","):
        cfg = load_config(ROOT / configs[kick])
        start = time.perf_counter()
        setup = build_setup(cfg)
        print(f"\n## {kick}: {cfg['problem']}, period {1e3 * cfg['replan']['period']:g} ms, N = {cfg['replan']['N']} "
              f"(set up in {time.perf_counter() - start:.1f} s)")
        runs = run_once(setup)
        figures = summary(setup, runs)
        rti, full = runs["rti"], runs["full_resolve"]
        print("| per step (ms) | p50 | p99 | max |\n|---|---|---|---|")
        print(row("RTI wall (preparation + feedback)", ms(rti.latency_s)))
        print(row("RTI CPU", ms(rti.cpu_s)))
        print(row("RTI feedback only, wall", ms(rti.feedback_s)))
        print(row("full Ipopt re-solve wall", ms(full.latency_s)))
        print(row("full Ipopt re-solve CPU", ms(full.cpu_s)))
        peer = None
        if not args.no_peer:
            from peers.dompc_replan import run_peer

            peer = run_peer(setup, runs["path"])
            print(row("do-mpc (Ipopt, collocation) wall", ms(peer["step_s"])))
            print(row("do-mpc CPU", ms(peer["cpu_s"])))
        record["kicks"][kick] = {"config": configs[kick], "rti_wall_ms": ms(rti.latency_s), "rti_cpu_ms": ms(rti.cpu_s),
                                 "full_resolve_cpu_ms": ms(full.cpu_s),
                                 "full_over_rti_median_cpu": float(np.median(full.cpu_s) / np.median(rti.cpu_s)),
                                 **({"dompc_cpu_ms": ms(peer["cpu_s"]), "dompc_wall_ms": ms(peer["step_s"]),
                                     "dompc_over_rti_median_cpu": float(np.median(peer["cpu_s"]) / np.median(rti.cpu_s)),
                                     "dompc_miss_m": float(peer["miss_m"])} if peer else {})}
        p99 = np.percentile(rti.cpu_s, 99)
        print(f"\nRTI p99 CPU {1e3 * p99:.2f} ms against the period {1e3 * setup.period:g} ms; full re-solve / RTI "
              f"(median CPU): {np.median(full.cpu_s) / np.median(rti.cpu_s):.1f}x"
              + (f"; do-mpc / RTI (median CPU): {np.median(peer['cpu_s']) / np.median(rti.cpu_s):.1f}x"
                 f", do-mpc miss {1e3 * peer['miss_m']:.1f} mm" if peer else ""))
        print(f"miss: closed loop {1e3 * figures['miss_m']:.2f} mm, open loop {1e3 * figures['open_loop']['miss_m']:.2f} mm, "
              f"full re-solve {1e3 * figures['full_resolve']['miss_m']:.2f} mm")
        print(f"toe speed: closed loop {figures['toe_speed']:.3f} m/s, offline optimum for the final target "
              f"{figures['offline_optimum']['toe_speed']:.3f} m/s ({100 * figures['offline_optimum']['toe_speed_ratio']:.1f} %); "
              f"limits honoured: {figures['limits_honoured']} (largest excess {figures['max_limit_excess']:.1e} T0)")
    if args.runs:
        from kickocp.replan.study import study

        cfg = load_config(ROOT / "configs/replan_front_random.toml")
        start = time.perf_counter()
        f = study(cfg, args.runs, args.workers)
        print(f"\n## front random: {f['runs']} runs on {args.workers} workers in {time.perf_counter() - start:.0f} s")
        print(f"hit rate (miss < {1e3 * f['hit_radius_m']:.0f} mm): closed loop {100 * f['hit_rate']:.1f} %, "
              f"open loop {100 * f['open_loop']['hit_rate']:.1f} %; miss p50/p95 closed {1e3 * f['miss_m']['p50']:.2f}/"
              f"{1e3 * f['miss_m']['p95']:.2f} mm, open {1e3 * f['open_loop']['miss_m']['p50']:.1f}/"
              f"{1e3 * f['open_loop']['miss_m']['p95']:.1f} mm")
    print(f"\nload average at end: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")
    record["load_average_end"] = list(os.getloadavg())
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(record, indent=2) + "\n")
    print(f"written: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
