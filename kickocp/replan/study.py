"""How often it hits: many seeded target paths, closed loop and open loop, on Dask.

The sweep engine (:mod:`kickocp.studies.engine`) schedules solves along a continuation forest;
these runs are independent, so this is a plain map over chunks of seeds on the same kind of
local cluster (:func:`~kickocp.studies.engine.open_client`). Each worker process builds the
setup (the offline plan, the NLP, the compiled functions) once and keeps it for every chunk it
gets; run ``seed`` uses target path ``replan.seed + seed``, so the rows do not depend on the
number of workers or on which worker ran what.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from ..folders import digest
from ..spec import RunSpec, as_spec
from ..result import _atomic_write, _jsonable

CHUNK = 10  # runs per task: a run takes ~0.1-1 s, a task's round trip a few ms
LATE = 0.15  # s: the budget's end over which the target's least distance from reach is recorded (no kick from rest arrives sooner: docs/replan.md)
_SETUPS: dict[str, object] = {}


def _setup_for(cfg: dict):
    key = digest(cfg)
    if key not in _SETUPS:
        from .setup import build_setup

        _SETUPS.clear()
        _SETUPS[key] = build_setup(cfg)
    return _SETUPS[key]


def run_seeds(cfg: dict, seeds: list[int]) -> list[dict]:
    """One row per seed: the closed loop's and the open loop's miss and toe speed."""
    from .episode import run_once

    from .setup import workspace

    setup = _setup_for(cfg)
    reach = workspace(setup.cfg, setup.problem)  # no margin: where the toe can be at all
    budget = float(setup.problem.final_time.upper[0])
    late = np.arange(budget - LATE, budget + 1e-12, 1e-3)
    rows = []
    for seed in seeds:
        runs = run_once(setup, seed=setup.cfg.replan.seed + seed, baselines=False)
        rti, ol, path = runs["rti"], runs["open_loop"], runs["path"]
        toe = np.asarray(setup.nlp.toe_position(rti.state[-1])).ravel()
        last_seen = path(rti.plans[-1].t0)  # where the target was at the last measurement
        rows.append({"run": seed, "miss_m": rti.miss_m, "toe_speed": rti.toe_speed,
                     # the miss's parts: the target's move during the last hold (no controller
                     # measuring once a period sees it) and the toe's distance to the target last seen
                     "target_last_hold_m": float(np.linalg.norm(path(rti.impact_time) - last_seen)),
                     "miss_last_seen_m": float(np.linalg.norm(toe - last_seen)),
                     "softened_periods": rti.softened, "projected_periods": rti.projected,
                     "limits_honoured": rti.limits_honoured, "latency_p99_ms": float(np.percentile(1e3 * rti.latency_s, 99)),
                     "cpu_p99_ms": float(np.percentile(1e3 * rti.cpu_s, 99)), "replans": len(rti.plans),
                     "open_loop_miss_m": ol.miss_m, "open_loop_toe_speed": ol.toe_speed,
                     # where the target was at impact, from the hip: beyond the leg's reach no control hits it
                     "target_from_hip_m": float(np.linalg.norm(path(rti.impact_time))),
                     # its distance from the workspace (.reach) at impact, and the least over the
                     # budget's last LATE s (had the kick struck at another time)
                     "target_outside_reach_m": reach.distance(path(rti.impact_time)),
                     "least_outside_reach_late_m": min(reach.distance(path(t)) for t in late)})
    return rows


def distribution(values) -> dict:
    v = np.asarray(values, float)
    return {"p5": float(np.percentile(v, 5)), "p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)),
            "max": float(v.max()), "mean": float(v.mean())}


def figures_of(cfg: dict, rows: list[dict]) -> dict:
    spec = as_spec(cfg)
    radius = spec.replan.hit_radius
    miss = np.array([r["miss_m"] for r in rows])
    open_miss = np.array([r["open_loop_miss_m"] for r in rows])
    from .targets import target_path

    return _jsonable({
        "kickocp_replan_study": 1, "problem": spec.problem, "runs": len(rows), "hit_radius_m": radius,
        "target_motion": target_path(spec, 0.0).description.rsplit(",", 1)[0] + ", seeds "
                         f"{spec.replan.seed}..{spec.replan.seed + len(rows) - 1}",
        "hit_rate": float(np.mean(miss < radius)), "miss_m": distribution(miss),
        # had the toe been exactly at the target last seen, the miss would be the target's move
        # during the last hold: the rate at which that alone stays inside the hit radius
        "hit_rate_if_at_last_seen": float(np.mean(np.array([r["target_last_hold_m"] for r in rows]) < radius)),
        "target_last_hold_m": distribution([r["target_last_hold_m"] for r in rows]),
        "miss_last_seen_m": distribution([r["miss_last_seen_m"] for r in rows]),
        "runs_softened": float(np.mean([r["softened_periods"] > 0 for r in rows])),
        "toe_speed": distribution([r["toe_speed"] for r in rows]),
        "limits_honoured_rate": float(np.mean([r["limits_honoured"] for r in rows])),
        "latency_p99_ms": distribution([r["latency_p99_ms"] for r in rows]),
        "cpu_p99_ms": distribution([r["cpu_p99_ms"] for r in rows]),
        **_reach_figures(spec, rows, miss < radius),
        "open_loop": {"hit_rate": float(np.mean(open_miss < radius)), "miss_m": distribution(open_miss),
                      "toe_speed": distribution([r["open_loop_toe_speed"] for r in rows])},
        "units": {"miss_m": "m", "toe_speed": "m/s", "latency_p99_ms": "ms"},
        "load_average": list(os.getloadavg())})


def _reach_figures(cfg: RunSpec, rows: list[dict], hits) -> dict:
    """How many runs ended with the target out of reach: farther than the hit radius from every
    point the toe can occupy (the workspace of :mod:`.reach`: the knee range's shell and, on the
    planar kick, the hip range; a necessary condition for a hit, whatever the time or strength)
    at the closed loop's impact, and the hit rate of the others; the shell alone as before."""
    if not rows or "target_from_hip_m" not in rows[0]:
        return {}
    from ..kicks.athlete_limits import segment_parameters
    from ..kicks.athlete_reach import reach_shell

    spec = as_spec(cfg)
    legs = segment_parameters(spec)
    r_min, r_max = reach_shell(legs.thigh.length, legs.distal.length, spec.athlete.knee_range)
    distance = np.array([r["target_from_hip_m"] for r in rows])
    hits = np.asarray(hits)
    in_shell = (distance >= r_min) & (distance <= r_max)
    out = {"reach_m": [r_min, r_max], "out_of_shell_rate": float(np.mean(~in_shell)),
           "hit_rate_within_shell": float(np.mean(hits[in_shell])) if in_shell.any() else None}
    if "target_outside_reach_m" in rows[0]:
        radius = spec.replan.hit_radius
        inside = np.array([r["target_outside_reach_m"] for r in rows]) < radius
        late = np.array([r["least_outside_reach_late_m"] for r in rows]) < radius
        out.update({"reach_criterion": f"the target within the hit radius of the workspace at impact",
                    "out_of_reach_rate": float(np.mean(~inside)),
                    "hit_rate_within_reach": float(np.mean(hits[inside])) if inside.any() else None,
                    "runs_within_reach": int(inside.sum()),
                    # out of reach at impact but within it at some ms of the budget's last LATE s
                    "out_of_reach_at_impact_only": int(np.sum(~inside & late))})
    return out


def study(cfg: dict, runs: int, workers: int, out=None, log=None) -> dict:
    from ..studies.engine import open_client

    seeds = list(range(runs))
    chunks = [seeds[i:i + CHUNK] for i in range(0, runs, CHUNK)]
    client, cluster = open_client("", workers)
    try:
        futures = client.map(run_seeds, [cfg] * len(chunks), chunks, pure=False)
        rows = [row for chunk in client.gather(futures) for row in chunk]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r["run"])
    figures = figures_of(cfg, rows)
    if out is not None:
        write(Path(out), rows, figures, cfg)
    return figures


def write(out: Path, rows: list[dict], figures: dict, cfg: dict):
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "replan_study.json", lambda fh: fh.write((json.dumps(figures, indent=2) + "\n").encode()))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    _atomic_write(out / "runs.csv", lambda fh: fh.write(text.getvalue().encode()))
    _atomic_write(out / "replan_study.png", lambda fh: plot(fh, rows, figures, cfg))


def plot(fh, rows, figures, cfg):
    spec = as_spec(cfg)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    miss = 1e3 * np.array([r["miss_m"] for r in rows])
    open_miss = 1e3 * np.array([r["open_loop_miss_m"] for r in rows])
    top = max(open_miss.max(), miss.max(), 1e-3)
    bins = np.linspace(0, top, 40)
    a.hist(open_miss, bins=bins, color="tab:gray", alpha=0.7, label=f"open loop: {100 * figures['open_loop']['hit_rate']:.0f} % hits")
    a.hist(miss, bins=bins, color="tab:blue", alpha=0.8, label=f"closed loop: {100 * figures['hit_rate']:.0f} % hits")
    a.axvline(1e3 * spec.replan.hit_radius, color="tab:red", ls="--", label="hit radius")
    a.set_xlabel("miss at impact (mm)")
    a.set_ylabel("runs")
    a.legend(fontsize=8)
    speeds = [r["toe_speed"] for r in rows], [r["open_loop_toe_speed"] for r in rows]
    b.hist(speeds[1], bins=30, color="tab:gray", alpha=0.7, label="open loop")
    b.hist(speeds[0], bins=30, color="tab:blue", alpha=0.8, label="closed loop")
    b.set_xlabel("toe speed at impact (m/s)")
    b.set_ylabel("runs")
    b.legend(fontsize=8)
    fig.suptitle(f"{spec.problem}: {figures['runs']} seeded random target paths", fontsize=10)
    fig.tight_layout()
    fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
