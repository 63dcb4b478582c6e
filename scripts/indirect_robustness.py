"""Robustness of Pontryagin shooting: random cold starts versus the direct warm start.

For each config, the warm start (direct solve -> NLP multipliers) is run once, then ``--starts``
cold starts per shooting variant, drawn with a fixed seed:

* single shooting: λ(0) ~ U[-s, s]^n independently (``--scale s``, default 5; n the costate
  size: 4 planar, 8 roundhouse, right-trivialized on the hip rotor), t1 ~ U[1, 4] (``--t1-range``);
* multiple shooting (M segments): the same λ(0) and t1 draws, the interior node states from the
  problem's default initial guess (smooth lift, knee flexing) at s = k/M, the node costates
  ~ U[-s, s]^n.

Each start runs the same Newton method (natural monotonicity line search, ``--max-newton``
steps) with tangential arrival added when the extremal reaches the knee bound the wrong way,
exactly as ``kickocp solve --method indirect`` does. A start "reaches the optimum" when it
converges to the warm start's extremal (|Δλ(0)|, |Δt1| < 1e-6); converged starts elsewhere are
other extremals (their cost and feasibility are counted). ``--perturb σ`` draws the starts about
the warm start's extremal instead (λ*(0) + σ N(0, I), t1* (1 + σ N(0, 1))). Prints a Markdown table; ``--json``
writes the raw numbers.

    PYTHONPATH=$PWD python scripts/indirect_robustness.py --json results/indirect_robustness.json
    PYTHONPATH=$PWD python scripts/indirect_robustness.py --config configs/roundhouse_kick.toml --nodes 1
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import kickocp
from kickocp.indirect.method import bound_violation, shoot, shooting_problem, solve_indirect
from kickocp.indirect.pmp import pmp_system
from kickocp.kicks import build_problem


def cold_start(shooting, problem, rng, segments, scale=5.0, t1_range=(1.0, 4.0)):
    nl = shooting.pmp.nl  # costate size: nx, or 8 for the roundhouse's 9 state coordinates
    lam0 = rng.uniform(-scale, scale, nl)
    T = rng.uniform(*t1_range)
    nodes = [np.concatenate([problem.guess.state_at(np.array([k / segments]))[0], rng.uniform(-scale, scale, nl)])
             for k in range(1, segments)]
    return shooting.layout.pack(lam0, T, nodes)


def run_start(cfg, problem, z0, x1_guess):
    shooting, report, contacts = shoot(cfg, problem, z0, x1_guess)
    out = {"converged": bool(report.converged), "iterations": report.iterations, "message": report.message}
    if report.converged:
        lam0, T, _ = shooting.layout.split(report.z)
        t, y = shooting.dense(report.z, 400)
        u = np.asarray(shooting.pmp.control.map(len(t))(y[:, : problem.nx].T, y[:, problem.nx :].T)).T
        out.update(costate_initial=np.asarray(lam0).tolist(), final_time=float(T), cost=float(shooting.cost(report.z)),
                   contacts=[c.name for c in contacts],
                   bound_violation=bound_violation(problem, t, y[:, : problem.nx], u)[0])
    return out


def study(path, starts, seed, segment_options, max_newton, scale=5.0, t1_range=(1.0, 4.0), perturb=None):
    cfg = kickocp.load_config(path)
    cfg["method"]["name"] = "indirect"
    cfg["indirect"]["max_newton"] = max_newton
    warm = solve_indirect(kickocp.resolve(cfg))
    ref_lam, ref_T = np.array(warm.summary["costate_initial"]), warm.final_time
    problem = build_problem(cfg)
    rows = []
    for segments in segment_options:
        c = kickocp.resolve({**cfg, "indirect": {**cfg["indirect"], "nodes": segments}})
        warm_m = solve_indirect(c) if segments != 1 else warm
        x1_guess = problem.guess.state_at(np.array([1.0]))[0]
        template = shooting_problem(c, pmp_system(problem), x1_guess)
        rng = np.random.default_rng(seed)
        results = []
        t0 = time.perf_counter()
        for _ in range(starts):
            if perturb is None:
                z0 = cold_start(template, problem, rng, segments, scale, t1_range)
            else:  # a neighbourhood of the optimum instead: how large is Newton's basin?
                if segments != 1:
                    raise SystemExit("--perturb is for single shooting (--nodes 1)")
                z0 = template.layout.pack(ref_lam + perturb * rng.standard_normal(len(ref_lam)),
                                          ref_T * (1 + perturb * rng.standard_normal()))
            results.append(run_start(c, problem, z0, x1_guess))
        elapsed = time.perf_counter() - t0
        conv = [r for r in results if r["converged"]]
        same = [r for r in conv if np.max(np.abs(np.array(r["costate_initial"]) - ref_lam)) < 1e-6 and abs(r["final_time"] - ref_T) < 1e-6]
        other = [r for r in conv if r not in same]
        rows.append({
            "config": path, "segments": segments, "starts": starts, "seed": seed,
            "costate_range": [-scale, scale], "t1_range": list(t1_range), "perturb": perturb,
            "warm_converged": warm_m.solved, "warm_iterations": warm_m.summary["newton_iterations"],
            "warm_cost": warm_m.cost, "cold_converged": len(conv), "cold_reached_optimum": len(same),
            "cold_other_extremals": len(other),
            "other_costs": sorted(round(r["cost"], 6) for r in other),
            "other_feasible": sum(r["bound_violation"] <= 1e-8 for r in other),
            "cold_median_iterations": float(np.median([r["iterations"] for r in conv])) if conv else None,
            "cold_time_s": elapsed, "results": results,
        })
        print(f"{path} M={segments}: warm {warm_m.summary['newton_iterations']} its; cold {len(conv)}/{starts} converged, "
              f"{len(same)} to the optimum ({elapsed:.0f} s)", flush=True)
    return rows


def table(rows) -> str:
    lines = ["| config | shooting | warm start: Newton its | cold: converged | cold: reached the optimum | cold: other extremals (feasible) | cold: median its |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        kind = "single" if r["segments"] == 1 else f"multiple, M = {r['segments']}"
        med = "-" if r["cold_median_iterations"] is None else f"{r['cold_median_iterations']:g}"
        warm = f"{r['warm_iterations']}" + ("" if r["warm_converged"] else " (failed)")
        lines.append(f"| {r['config'].split('/')[-1]} | {kind} | {warm} | {r['cold_converged']}/{r['starts']} | "
                     f"{r['cold_reached_optimum']}/{r['starts']} | {r['cold_other_extremals']} ({r['other_feasible']}) | {med} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", action="append", help="config file (repeatable; default: both planar configs)")
    parser.add_argument("--starts", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--nodes", type=int, nargs="+", default=[1, 4], help="shooting segments to try")
    parser.add_argument("--max-newton", type=int, default=40)
    parser.add_argument("--scale", type=float, default=5.0, help="cold costates ~ U[-scale, scale]")
    parser.add_argument("--t1-range", type=float, nargs=2, default=[1.0, 4.0], help="cold t1 ~ U[a, b]")
    parser.add_argument("--perturb", type=float, help="instead: λ(0) = λ*(0) + σ N(0, I), t1 = t1* (1 + σ N(0, 1)) about the warm start's extremal")
    parser.add_argument("--json", help="write the raw numbers here")
    args = parser.parse_args(argv)
    configs = args.config or ["configs/planar_front_kick.toml", "configs/planar_front_kick_thesis.toml"]
    rows = [row for path in configs for row in study(path, args.starts, args.seed, args.nodes, args.max_newton, args.scale,
                                                     tuple(args.t1_range), args.perturb)]
    print(table(rows))
    if args.json:
        from pathlib import Path

        from kickocp.result import _atomic_write, _jsonable

        text = json.dumps(_jsonable(rows), indent=1) + "\n"
        _atomic_write(Path(args.json), lambda fh: fh.write(text.encode()))


if __name__ == "__main__":
    main()
