"""A picture of the roundhouse max_speed problem's three local optima (docs/athlete.md).

Solves configs/athlete_roundhouse_kick.toml from the plain swing (t1 guessed 0.4 s), from the
quick swing (t1 0.3 s) and from the side chamber (the first kick style of
kickocp.athlete_starts.ROUNDHOUSE_STYLES: the best), and draws the kicks' toe paths and leg poses
in the top and front views with their costs: in the torque formulation on the config's one N = 40
mesh, where docs/athlete.md's table of optima was measured.

    python scripts/athlete_optima.py [--out docs/img/athlete_roundhouse_optima.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from kickocp.athlete_starts import ROUNDHOUSE_STYLES
from kickocp.config import load_config, with_values
from kickocp.kicks import build_model
from kickocp.kicks.athlete_guess import athlete_guess
from kickocp.direct import solve
from kickocp.viz.figures import pose_indices
from kickocp.viz.kinematics import track_from_result
from kickocp.viz.style import CYCLE, new_figure, save, style

ROOT = Path(__file__).resolve().parents[1]
#: The optima of the start strategy's table (docs/athlete.md): the torque formulation, one mesh.
TORQUES = {"strength": {"formulation": "torque"}, "mesh": {"refine": False}}
_SIDE = ROUNDHOUSE_STYLES[0]
STARTS = (("plain swing, t1 0.4 s", {}), ("quick swing, t1 0.3 s", {"t1": 0.3}),
          (_SIDE[0], {"chamber": _SIDE[2], "t1": _SIDE[3], "via": _SIDE[4]}))
VIEWS = (("top view", np.array([-1.0, 0, 0]), np.array([0, -1.0, 0]), "$-e_1$ [m]", "$-e_2$ [m]"),
         ("front view", np.array([0, -1.0, 0]), np.array([0, 0, 1.0]), "$-e_2$ [m]", "$e_3$ [m]"))


def main(out: Path):
    cfg = with_values(load_config(ROOT / "configs" / "athlete_roundhouse_kick.toml"), {"kick": {"start": "guess"}, **TORQUES})
    model = build_model(cfg)
    results = []
    for name, shape in STARTS:
        r = solve(cfg, guess=athlete_guess(model, cfg, **shape))
        print(f"{name}: {r.status} cost {r.cost:.8f} toe along the strike {r.summary['kick']['toe_speed_along_strike']:.3f} m/s")
        results.append((name, r))
    with style():
        fig = new_figure(9.0, 4.2)
        axes = fig.subplots(1, 2)
        for (name, r), color in zip(results, CYCLE):
            track = track_from_result(r)
            for ax, (title, h, v, xl, yl) in zip(axes, VIEWS):
                for k in pose_indices(track.t, 7):
                    chain = np.stack([track.hip[k], track.knee[k], track.foot[k]])
                    ax.plot(chain @ h, chain @ v, "-", color=color, alpha=0.35, linewidth=1.0)
                ax.plot(track.foot @ h, track.foot @ v, color=color,
                        label=f"{name}: J = {r.cost:.4f}, v·d = {r.summary['kick']['toe_speed_along_strike']:.3f} m/s")
                ax.set(title=title, xlabel=xl, ylabel=yl, aspect="equal")
        axes[0].legend(loc="lower left", fontsize=7)
        fig.suptitle("Roundhouse max_speed: three local optima (toe paths and leg poses)")
    print(save(fig, out, "png"))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs" / "img" / "athlete_roundhouse_optima.png"))
    main(Path(ap.parse_args().out))
