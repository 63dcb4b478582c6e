"""The figure of a study: a curve against one varied key, a heat map over two.

Read from the study folder alone (study.json and study.csv). Points without a solution are
drawn as such, never interpolated over and never among the data: on a curve a vertical line at
their x through every panel (dotted: infeasible, dashed: failed or errored), in a heat map a cross.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..viz.style import COLORS, CYCLE, new_figure, save, styled
from . import table

QUANTITIES = {"cost": "cost $J$", "t1": "final time $t_1$ [s]", "toe_speed": "toe speed at the target [m/s]",
              "toe_speed_at_target": "toe speed at the target [m/s]", "strike_speed": "strike speed [m/s]",
              "max_toe_speed": "toe speed [m/s]", "peak_toe_speed": "peak toe speed [m/s]"}


def _quantities(rows) -> list[str]:
    named = list(QUANTITIES) + sorted({c for r in rows for c in r if "speed" in c and c not in QUANTITIES})
    present = [q for q in named if any(isinstance(r.get(q), (int, float)) for r in rows)]
    headline = [q for q in present if q not in ("cost", "t1")]
    return headline + [q for q in ("cost", "t1") if q in present]


def _number(v) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def _as_list(value):
    """A range as the table holds it (``"[0.05, 0.25]"``, read back from study.csv) as a list."""
    if isinstance(value, str) and value.startswith("["):
        try:
            return json.loads(value)
        except ValueError:
            return value
    return value


def _upper_of_ranges(rows, key):
    """A varied range whose lower end is the same at every point (a time budget [0.05, b]) is
    drawn against its upper end b, on a numeric axis, rather than as labels."""
    values = [_as_list(r[key]) for r in rows]
    if all(isinstance(v, (list, tuple)) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v)
           for v in values) and len({v[0] for v in values}) == 1:
        upper = RANGE_LABELS.get(key, "{key} upper b (lower {lower:g})").format(key=key, lower=values[0][0])
        return [{**r, upper: float(v[1])} for r, v in zip(rows, values)], upper
    return rows, key


#: Axis labels of a range drawn against its upper end b (``{lower}``: the fixed lower end).
RANGE_LABELS = {"kick.final_time": "time budget $t_1 \\leq b$ [s]   (kick.final_time = [{lower:g}, b])",
                "bounds.final_time": "upper bound b of $t_1$   (bounds.final_time = [{lower:g}, b])"}
# A panel spans at least this fraction of its values' magnitude: a 0.2 % change is not drawn as a cliff.
MIN_RELATIVE_SPAN = 0.02


def _honest_limits(ax, ys):
    """Widen the y axis to MIN_RELATIVE_SPAN of the values' magnitude where they vary less, and
    say the relative change in the panel."""
    ys = ys[np.isfinite(ys)]
    if ys.size < 2 or not (np.all(ys > 0) or np.all(ys < 0)):
        return
    lo, hi, mid = float(ys.min()), float(ys.max()), float(np.mean(ys))
    spread = (hi - lo) / abs(mid)
    if spread < MIN_RELATIVE_SPAN:
        half = MIN_RELATIVE_SPAN * abs(mid) / 2
        ax.set_ylim((lo + hi) / 2 - half, (lo + hi) / 2 + half)
    ax.text(0.01, 0.97, f"range {100 * spread:.2g} % of the mean", transform=ax.transAxes, fontsize=8,
            color="0.35", va="top", ha="left",
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 1.5})


@styled
def curve_figure(info, rows, key):
    quantities = _quantities(rows) or ["cost"]
    fig = new_figure(6.0, 1.0 + 2.0 * len(quantities))
    axes = fig.subplots(len(quantities), 1, sharex=True, squeeze=False)[:, 0]
    rows, key = _upper_of_ranges(rows, key)
    numeric = all(isinstance(r[key], (int, float)) for r in rows)
    order = sorted(rows, key=lambda r: (r[key] if numeric else str(r[key]), r["index"]))
    labels = sorted({str(r[key]) for r in rows}) if not numeric else None
    xs = np.array([r[key] if numeric else labels.index(str(r[key])) for r in order], float)
    solved = np.array([r["status"] == "solved" for r in order])
    kinds = np.array([table.outcome(r) for r in order])
    for ax, q, color in zip(axes, quantities, CYCLE):
        ys = np.array([_number(r.get(q)) for r in order])
        if info.get("starts"):  # every start a dot; the best per value joined
            ax.plot(xs[solved], ys[solved], "o", ms=3, color=color, alpha=0.5, label="solved starts")
            best = {}
            for x, y, ok in zip(xs, ys, solved):
                if ok and (x not in best or y < best[x]):
                    best[x] = y
            bx = sorted(best)
            ax.plot(bx, [best[x] for x in bx], "-", color=color, label="best start (by cost)")
        else:
            ax.plot(xs[solved], ys[solved], "o-", ms=3.5, color=color, label="solved")
        _honest_limits(ax, ys[solved])
        for kind, style, label in (("infeasible", ":", "infeasible (no solution exists)"),
                                   ("failed", "--", "failed (the solver stopped)"), ("error", "--", "error (did not run)")):
            for n, x in enumerate(xs[kinds == kind]):  # no y value: a line at its x, not a point among the data
                ax.axvline(x, color=COLORS["foot"], ls=style, lw=1.0, alpha=0.7, label=label if n == 0 else None)
        ax.set_ylabel(QUANTITIES.get(q, q))
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel(key)
    if labels is not None:
        axes[-1].set_xticks(range(len(labels)), labels)
    n = sum(solved)
    others = ", ".join(f"{int(np.sum(kinds == k))} {k}" for k in ("infeasible", "failed", "error") if np.any(kinds == k))
    axes[0].set_title(f"{n}/{len(order)} {'starts' if info.get('starts') else 'points'} solved"
                      + (f", {others}" if others else ""))
    return fig


@styled
def heatmap_figure(info, rows, keys, quantity="cost"):
    (k1, k2), shape = keys, info["shape"]
    grid = np.array(info["grid_points"], dtype=object).reshape(*shape, 2)
    values = np.full(shape, np.nan)
    failed = np.zeros(shape, bool)
    for r in rows:
        where = np.unravel_index(r["index"], shape)
        if r["status"] == "solved":
            values[where] = _number(r.get(quantity))
        else:
            failed[where] = True
    fig = new_figure(6.0, 4.6)
    ax = fig.add_subplot()
    image = ax.imshow(values.T, origin="lower", aspect="auto", cmap="viridis")
    for i, j in zip(*np.nonzero(failed)):
        ax.plot(i, j, "x", color=COLORS["foot"], ms=9)
    fig.colorbar(image, ax=ax, label=QUANTITIES.get(quantity, quantity))
    ticks = lambda n: np.unique(np.linspace(0, n - 1, min(n, 8)).round().astype(int))  # noqa: E731
    t1, t2 = ticks(shape[0]), ticks(shape[1])
    ax.set_xticks(t1, [f"{grid[i, 0, 0]:.4g}" if isinstance(grid[i, 0, 0], float) else str(grid[i, 0, 0]) for i in t1])
    ax.set_yticks(t2, [f"{grid[0, j, 1]:.4g}" if isinstance(grid[0, j, 1], float) else str(grid[0, j, 1]) for j in t2])
    ax.set_xlabel(k1)
    ax.set_ylabel(k2)
    ax.grid(False)
    n = int(np.isfinite(values).sum())
    ax.set_title(f"{QUANTITIES.get(quantity, quantity)} over {k1} x {k2} ({n}/{values.size} solved; x: failed)")
    return fig


@styled
def points_figure(info, rows):
    fig = new_figure(6.0, 3.4)
    ax = fig.add_subplot()
    solved = [r for r in rows if r["status"] == "solved"]
    ax.plot([r["index"] for r in solved], [_number(r["cost"]) for r in solved], "o", color=CYCLE[0], label="solved")
    ax.set_xlabel("point")
    ax.set_ylabel(QUANTITIES["cost"])
    ax.set_title(f"study over {', '.join(info['keys'])}: {len(solved)}/{len(rows)} solved")
    return fig


def study_figures(folder, out=None, formats=("png",), dpi=None) -> list[Path]:
    """Write the study's figure(s) to ``out`` (default ``<folder>/figures``); the paths written."""
    folder = Path(folder)
    info, rows = table.read_study(folder), table.read_csv(folder)
    if not rows:
        raise ValueError(f"study {folder} has no finished points yet: nothing to plot")
    keys = info["keys"]
    out = Path(out) if out else folder / "figures"
    figures = []
    if len(keys) == 1:
        figures.append(("study_curve", curve_figure(info, rows, keys[0])))
    elif len(keys) == 2 and info.get("shape") and not info.get("starts"):
        for q in [q for q in _quantities(rows) if q != "t1"] + ["t1"]:
            figures.append((f"study_heatmap_{q}", heatmap_figure(info, rows, keys, q)))
    else:
        figures.append(("study_points", points_figure(info, rows)))
    written = []
    for name, fig in figures:
        for fmt in formats:
            written.append(save(fig, out / f"{name}.{fmt}", fmt, dpi))
    return written
