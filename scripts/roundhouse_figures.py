"""3-D pictures of saved roundhouse results: leg poses and the foot path (thesis Fig. 3.6).

    PYTHONPATH=$PWD python scripts/roundhouse_figures.py OUT.png RESULT_DIR:label [RESULT_DIR:label ...]

One panel per result: thigh (hip to knee) and shank (knee to foot) at 9 instants, faded to dark
with time, and the whole foot path. e3 is up; the hip is at the origin.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kickocp import load  # noqa: E402


def panel(ax, result, label):
    knee, foot = result["knee_position"], result["foot_position"]
    n = len(knee)
    for k, shade in zip(np.linspace(0, n - 1, 9).astype(int), np.linspace(0.25, 1.0, 9)):
        color = plt.cm.viridis(shade)
        ax.plot([0, knee[k, 0]], [0, knee[k, 1]], [0, knee[k, 2]], color=color, lw=3)
        ax.plot([knee[k, 0], foot[k, 0]], [knee[k, 1], foot[k, 1]], [knee[k, 2], foot[k, 2]], color=color, lw=2)
    ax.plot(foot[:, 0], foot[:, 1], foot[:, 2], "r-", lw=1, label="foot path")
    ax.scatter([0], [0], [0], color="k")
    s = result.summary
    ax.set_title(f"{label}\ncost {s['cost']:.5f}, t1 {s['final_time']:.3f}", fontsize=9)
    ax.set_xlabel("e1")
    ax.set_ylabel("e2")
    ax.set_zlabel("e3")
    ax.set_xlim(-2, 2)
    ax.set_ylim(-2, 2)
    ax.set_zlim(-2, 2)
    ax.view_init(elev=20, azim=-60)


def main(argv):
    out, specs = argv[0], argv[1:]
    fig = plt.figure(figsize=(4.2 * len(specs), 4.4))
    for i, spec in enumerate(specs):
        directory, _, label = spec.partition(":")
        panel(fig.add_subplot(1, len(specs), i + 1, projection="3d"), load(directory), label or directory)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1:])
