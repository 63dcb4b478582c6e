"""Measure start strategies of the athlete kicks (docs/athlete.md): which start reaches which optimum.

For each config: the plain guess; a grid of wind-up families (knee chamber depth x hip backswing
x guessed t1); for max_speed also a start from the min_time optimum; each by collocation and by
multiple shooting. Prints one line per solve (cost, t1, toe speed, iterations, solve time) and
the distinct optima (costs within 1e-6 relative are one optimum). ``--styles`` (roundhouse): the
kick styles of the default strategy (kickocp.athlete_starts.ROUNDHOUSE_STYLES), each by itself.

    python scripts/athlete_starts.py configs/athlete_front_kick.toml [--quick]
    python scripts/athlete_starts.py configs/athlete_roundhouse_kick.toml --styles --methods collocation
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

from kickocp.athlete_starts import ROUNDHOUSE_STYLES
from kickocp.config import load_config, with_values
from kickocp.kicks import build_model
from kickocp.kicks.athlete_guess import athlete_guess
from kickocp.direct import guess_from_result, solve

CHAMBERS = (0.3, 1.2, 2.0)
BACKSWINGS = (0.0, 0.5)
TIMES = (0.3, 0.45)


def _line(tag, r, seconds):
    s = r.summary
    k = s.get("kick", {})
    speed = k.get("toe_speed_along_strike", k.get("toe_speed_at_target", float("nan")))
    return {"start": tag, "status": s["status"], "cost": s["cost"], "t1": s["final_time"], "speed": speed,
            "iterations": s["iterations"], "seconds": round(seconds, 2)}


def run(path, methods=("collocation", "ms"), quick=False, styles=False):
    base = load_config(path)
    # docs/athlete.md's table of optima: the torque formulation on the config's one mesh.
    base = with_values(base, {"kick": {"start": "guess"}, "strength": {"formulation": "torque"}, "mesh": {"refine": False}})
    rows = []
    for method in methods:
        cfg = with_values(base, {"method": {"name": method}})
        model = build_model(cfg)
        if styles:
            for name, _, chamber, t1, via in ROUNDHOUSE_STYLES:
                t0 = time.perf_counter()
                r = solve(cfg, guess=athlete_guess(model, cfg, chamber=chamber, t1=t1, via=via))
                rows.append({"method": method, **_line(name, r, time.perf_counter() - t0)})
                print(json.dumps(rows[-1]), flush=True)
            continue
        grid = [(1.2, 0.0, 0.0)] if quick else itertools.product(CHAMBERS, BACKSWINGS, TIMES)
        for chamber, back, t1 in grid:
            t0 = time.perf_counter()
            r = solve(cfg, guess=athlete_guess(model, cfg, chamber=chamber, backswing=back, t1=t1 or None))
            rows.append({"method": method, **_line(f"chamber {chamber} back {back} t1 {t1}", r, time.perf_counter() - t0)})
            print(json.dumps(rows[-1]), flush=True)
        if cfg["kick"]["objective"] == "max_speed":
            t0 = time.perf_counter()
            first = solve(with_values(cfg, {"kick": {"objective": "min_time"}}), guess=athlete_guess(model, cfg))
            r = solve(cfg, guess=guess_from_result(first)) if first.solved else first
            rows.append({"method": method, **_line("from min_time", r, time.perf_counter() - t0)})
            print(json.dumps(rows[-1]), flush=True)
    optima = {}
    for row in rows:
        if row["status"] != "solved":
            continue
        key = next((c for c in optima if abs(c - row["cost"]) <= 1e-6 * max(1.0, abs(c))), None)
        optima.setdefault(key if key is not None else row["cost"], []).append(f"{row['method']}: {row['start']}")
    print("distinct optima (cost: starts):")
    for cost in sorted(optima):
        print(f"  {cost:.8g}: {len(optima[cost])} starts, e.g. {optima[cost][0]}")
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("config")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--methods", default="collocation,ms")
    ap.add_argument("--styles", action="store_true", help="the roundhouse's kick styles of the default strategy")
    a = ap.parse_args()
    run(a.config, tuple(a.methods.split(",")), a.quick, a.styles)
