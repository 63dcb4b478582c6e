"""The athlete roundhouse's wind-up (docs/athlete.md, "Why the roundhouse swings out first"):
the toe's motion along the strike direction, read off a solved result (or solved here).

    python scripts/roundhouse_windup.py [RESULT_DIR]   # default: solve configs/athlete_roundhouse_kick.toml

Prints the toe's most negative velocity along the strike (and when), its farthest excursion
against the strike direction (and when), and its speed along the strike at the target; the
toe velocity is the model's own (kickocp.kicks.athlete.toe_functions) at the result's nodes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from kickocp import load, load_config, solve
from kickocp.kicks.athlete import strike_direction, toe_functions
from kickocp.kicks.athlete_limits import build_model

ROOT = Path(__file__).resolve().parents[1]


def windup(result) -> dict:
    cfg = result.summary["config"]
    model = build_model(cfg)
    position, velocity = toe_functions(model)
    state = np.asarray(result["state"], float)
    p = np.asarray(position.map(len(state))(state.T)).T
    v = np.asarray(velocity.map(len(state))(state.T)).T
    d = strike_direction(cfg)
    t, along, reach = np.asarray(result["t"], float), v @ d, (p - p[0]) @ d
    i, j = int(np.argmin(along)), int(np.argmin(reach))
    return {"min_speed_along_strike": float(along[i]), "time_of_min_speed": float(t[i]),
            "max_excursion_against_strike": float(-reach[j]), "time_of_max_excursion": float(t[j]),
            "speed_along_strike_at_target": float(along[-1]), "final_time": float(t[-1]),
            "max_behind_hip": float(np.max(p[:, 0])), "time_behind_hip": float(t[int(np.argmax(p[:, 0]))])}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    result = load(argv[0]) if argv else solve(load_config(ROOT / "configs" / "athlete_roundhouse_kick.toml"))
    w = windup(result)
    print(f"toe velocity along the strike: min {w['min_speed_along_strike']:.2f} m/s at t = {w['time_of_min_speed']:.3f} s;"
          f" {w['speed_along_strike_at_target']:.2f} m/s at the target (t1 = {w['final_time']:.3f} s)")
    print(f"toe excursion against the strike: {w['max_excursion_against_strike']:.3f} m at t = {w['time_of_max_excursion']:.3f} s;"
          f" farthest behind the hip {w['max_behind_hip']:.3f} m at t = {w['time_behind_hip']:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
