"""Curves of the planar athlete kick (docs/athlete.md): max_speed against the time budget, and
min_time against the target's distance (the target moved along the ray from the hip through
docs/model.md §7's target). Each point is a default solve (``kickocp.solve``, the auto start).

    python scripts/athlete_curves.py [--out docs/img]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from kickocp import solve
from kickocp.config import load_config, with_values
from kickocp.viz.style import new_figure, save, style

ROOT = Path(__file__).resolve().parents[1]
BUDGETS = (0.42, 0.45, 0.5, 0.55, 0.6)  # below min_time (0.4154 s) the target is out of reach: infeasible
DISTANCES = (0.9, 0.95, 1.0, 1.05, 1.1)  # nearer targets (0.6 to 0.8 m) failed from the default start


def budget_curve():
    base = load_config(ROOT / "configs" / "athlete_front_kick.toml")
    rows = []
    for budget in BUDGETS:
        r = solve(with_values(base, {"kick": {"final_time": [0.05, budget]}}))
        rows.append((budget, r.summary["kick"]["toe_speed_at_target"] if r.solved else np.nan, r.final_time, r.status))
        print(f"budget {budget:.2f} s: {r.status} toe {rows[-1][1]:.3f} m/s at t1 = {r.final_time:.4f} s", flush=True)
    return rows


def distance_curve():
    base = load_config(ROOT / "configs" / "athlete_front_kick_min_time.toml")
    direction = np.asarray(base["kick"]["target"], float)
    direction /= np.linalg.norm(direction)
    rows = []
    for d in DISTANCES:
        r = solve(with_values(base, {"kick": {"target": list(d * direction)}}))
        rows.append((d, r.final_time if r.solved else np.nan, r.summary["kick"]["toe_speed_at_target"], r.status))
        print(f"distance {d:.2f} m: {r.status} t1 = {r.final_time:.4f} s, toe {rows[-1][2]:.3f} m/s", flush=True)
    return rows


def figures(budget, distance, out: Path):
    with style():
        fig = new_figure(6.4, 3.4)
        ax1, ax2 = fig.subplots(1, 2)
        b = np.array([r[:3] for r in budget], float)
        ax1.plot(b[:, 0], b[:, 1], "o-", color="#c62828")
        ax1.set(xlabel="time budget [s]", ylabel="toe speed at the target [m/s]", title="max_speed")
        d = np.array([r[:3] for r in distance], float)
        ax2.plot(d[:, 0], d[:, 1], "o-", color="#3b6fb6")
        ax2.set(xlabel="target distance from the hip [m]", ylabel="t1 [s]", title="min_time")
        fig.suptitle("Planar athlete front kick (reference athlete)")
    return save(fig, out / "athlete_curves.png", "png")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs" / "img"))
    a = ap.parse_args()
    print(figures(budget_curve(), distance_curve(), Path(a.out)))
