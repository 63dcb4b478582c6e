"""The figure of one closed-loop run: target path, toe paths, the successive plans fading in."""

from __future__ import annotations

import numpy as np

from ..spec import as_spec


def _axes_of(problem_name: str):
    """World axes drawn: forward (-e1) and up (e3); the roundhouse also forward and lateral (e2)."""
    if problem_name == "athlete_front_kick":
        return [((0, -1.0, "forward −e1 (m)"), (2, 1.0, "up e3 (m)"))]
    return [((0, -1.0, "forward −e1 (m)"), (2, 1.0, "up e3 (m)")), ((0, -1.0, "forward −e1 (m)"), (1, 1.0, "lateral e2 (m)"))]


def plot_run(fh, setup, runs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    views = _axes_of(as_spec(setup.cfg).problem)
    fig, axes = plt.subplots(1, len(views), figsize=(6.5 * len(views), 5.5), squeeze=False)
    toe_fn = setup.nlp.toe_position
    rti = runs["rti"]
    plans = rti.plans
    plan_toe = [np.asarray(toe_fn.map(len(p.states))(p.states.T)).T for p in plans]
    for ax, ((i, si, li), (j, sj, lj)) in zip(axes[0], views):
        for n, toe in enumerate(plan_toe):
            ax.plot(si * toe[:, i], sj * toe[:, j], color="tab:blue", lw=0.6, alpha=0.08 + 0.5 * n / max(1, len(plan_toe)))
        for name, style in (("open_loop", dict(color="tab:gray", ls="--", label="open loop (first plan, blind)")),
                            ("full_resolve", dict(color="tab:green", ls=":", label="full Ipopt re-solve")),
                            ("rti", dict(color="tab:blue", lw=2, label="real-time iteration"))):
            if name in runs:
                run = runs[name]
                toe = np.asarray(toe_fn.map(len(run.t))(run.state.T)).T
                ax.plot(si * toe[:, i], sj * toe[:, j], **style)
                ax.plot(si * toe[-1, i], sj * toe[-1, j], "o", color=style["color"], ms=4)
        target = rti.target
        ax.plot(si * target[:, i], sj * target[:, j], color="tab:red", lw=1.5, label="target path")
        ax.plot(si * target[-1, i], sj * target[-1, j], "x", color="tab:red", ms=9, mew=2, label="target at impact")
        ax.set_xlabel(li)
        ax.set_ylabel(lj)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize=8)
    fig.suptitle(f"{as_spec(setup.cfg).problem}: target {runs['path'].description}\nclosed-loop miss {1e3 * rti.miss_m:.1f} mm, "
                 f"open loop {1e3 * runs['open_loop'].miss_m:.1f} mm (the plans fade in: latest darkest)", fontsize=9)
    fig.tight_layout()
    fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
