"""Equivalents of the thesis's chapter 3 figures (3.1-3.6) for saved results.

Each ``*_figure`` function takes loaded results and returns an Agg ``Figure``; the line data in
its axes are the plotted quantities (tests read them back). :func:`plot_results` writes them.
Figures that do not apply to a result (a torus for the roundhouse kick) are skipped, named.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .kinematics import has_eq3_1_map, is_planar_result, planar_angles, torus_map, track_from_result
from .style import COLORS, CYCLE, LABELS, control_series, new_figure, save, styled
from .style import status_note as _status_note
from .torus import ANGLE_NOTE, draw_curve, draw_torus

FORMATS = ("png", "pdf", "svg")


def label_of(result, name=None) -> str:
    s = result.summary
    text = name or s.get("problem", "result")
    if s.get("status") != "solved":
        text += f" [{str(s.get('status', '?')).upper()}]"
    return f"{text}: J = {s['cost']:.4g}, $t_1$ = {s['final_time']:.3g} s"


@styled
def torus_figure(result, title="Trajectory on the torus SO(2) x SO(2) (cf. thesis Fig. 3.1)"):
    fig = new_figure(5.6, 4.4)
    ax = fig.add_subplot(projection="3d")
    draw_torus(ax, COLORS["torus"])
    alpha, beta = planar_angles(result)
    draw_curve(ax, alpha, beta, COLORS["hip"], label=r"$(\alpha(t), \beta(t))$")
    ax.plot([], [], "o", color=COLORS["start"], label="start")
    ax.plot([], [], "s", color=COLORS["end"], label="end")
    ax.legend(loc="upper left")
    ax.set_title(title)
    fig.text(0.5, 0.02, ANGLE_NOTE, ha="center", fontsize=8)
    _status_note(fig, result)
    return fig


@styled
def overlay_figure(results, names=None, title="Trajectories on the torus (cf. thesis Fig. 3.3)"):
    fig = new_figure(6.0, 4.6)
    ax = fig.add_subplot(projection="3d")
    draw_torus(ax, COLORS["torus"])
    names = names or [None] * len(results)
    for k, (result, name) in enumerate(zip(results, names)):
        alpha, beta = planar_angles(result)
        draw_curve(ax, alpha, beta, CYCLE[k % len(CYCLE)], label=label_of(result, name), markers=(k == 0))
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    fig.text(0.5, 0.02, ANGLE_NOTE, ha="center", fontsize=8)
    return fig


@styled
def hamiltonian_figure(result, title="Hamiltonian along the trajectory (cf. thesis Fig. 3.2)"):
    t = np.asarray(result["t"])
    h = np.asarray(result["hamiltonian"]).reshape(-1)
    uncontrolled = not np.any(np.asarray(result["control"]))
    fig = new_figure(6.4, 5.0 if uncontrolled else 3.6)
    axes = fig.subplots(2 if uncontrolled else 1, 1, sharex=True, squeeze=False)[:, 0]
    axes[0].plot(t, h, color=COLORS["hip"], label="$H(t)$")
    axes[0].axhline(h[0], color=COLORS["target"], linestyle="--", linewidth=1.0, label="$H(0)$")
    axes[0].set(ylabel=LABELS["H"], title=title)
    axes[0].legend()
    if uncontrolled:  # no torques: H is conserved and its drift measures the integrator
        axes[1].plot(t, h - h[0], color=COLORS["knee"], label="$H(t) - H(0)$")
        axes[1].set(ylabel="energy error [J]")
        axes[1].legend()
    axes[-1].set_xlabel(LABELS["t"])
    _status_note(fig, result)
    return fig


@styled
def torques_figure(result, title="Joint torques (cf. thesis Fig. 3.5)"):
    tc, u, steps = control_series(result)
    names = [str(n) for n in result["control_names"]]
    fig = new_figure(6.4, 3.6)
    ax = fig.add_subplot()
    palette = [COLORS["hip"]] * 3 if names[0].startswith("hip") else CYCLE
    styles = ["-", "--", ":"]
    for k, name in enumerate(names):
        color = COLORS["knee"] if name.startswith("knee") else palette[k % len(palette)]
        ls = styles[k % 3] if name.startswith("hip") and len(names) > 2 else "-"
        label = name.replace("_", " ")
        if steps:
            t = np.append(tc, np.asarray(result["t"])[-1])
            ax.step(t, np.append(u[:, k], u[-1, k]), where="post", color=color, linestyle=ls, label=label)
        else:
            ax.plot(tc, u[:, k], color=color, linestyle=ls, label=label)
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    convention = (result.geometry or {}).get("torque_convention")
    if convention:  # the planar kick's two readings of the torques (docs/model.md §2)
        title += f"\n{convention} torque convention"
    ax.set(xlabel=LABELS["t"], ylabel=LABELS["torque"], title=title)
    ax.legend()
    _status_note(fig, result)
    return fig


def pose_indices(t, count: int = 9) -> np.ndarray:
    """Nodes nearest to ``count`` evenly spaced times from 0 to t1 (always first and last)."""
    targets = np.linspace(t[0], t[-1], count)
    return np.unique([int(np.argmin(np.abs(t - s))) for s in targets])


# Views of the kick diagram: (title, horizontal axis, vertical axis) as world directions.
PLANAR_VIEW = [("side view", np.array([-1.0, 0, 0]), np.array([0, 0, 1.0]))]
SPATIAL_VIEWS = [
    ("side view", np.array([-1.0, 0, 0]), np.array([0, 0, 1.0])),
    ("front view", np.array([0, 1.0, 0]), np.array([0, 0, 1.0])),
    ("top view", np.array([-1.0, 0, 0]), np.array([0, -1.0, 0])),
]
# Forward is -e1, up e3, +e2 the kicker's right (docs/athlete.md, "Conventions").
_AXIS_NAMES = {(-1, 0, 0): "forward", (1, 0, 0): "backward", (0, 1, 0): "lateral (+ right)",
               (0, -1, 0): "lateral (+ left)", (0, 0, 1): "up"}


def _axis_label(v) -> str:
    return _AXIS_NAMES.get(tuple(int(x) for x in v), str(v)) + " [m]"


def _view_limits(points, h, v, margin=0.08):
    """Horizontal and vertical limits of ``points`` seen along (h, v), padded by ``margin`` of the
    larger extent (so thin views keep some room)."""
    x, y = points @ h, points @ v
    pad = margin * max(np.ptp(x), np.ptp(y), 1e-9)
    return (x.min() - pad, x.max() + pad), (y.min() - pad, y.max() + pad)


@styled
def kick_diagram(result, poses: int = 9, title="Kick diagram: leg poses at even times and the foot path (cf. thesis Fig. 3.4)"):
    track = track_from_result(result)
    views = PLANAR_VIEW if track.planar else SPATIAL_VIEWS
    points = track.points()
    limits = [_view_limits(points, h, v) for _, h, v in views]
    # Equal aspect in every panel: each gets a width in proportion to its horizontal extent over
    # its vertical one, so no panel is squeezed into a strip beside a wide one.
    ratios = [(xl[1] - xl[0]) / (yl[1] - yl[0]) for xl, yl in limits]
    panel_height = 3.6
    fig = new_figure(min(max(panel_height * sum(ratios) + 1.2 * len(views), 6.0), 18.0), panel_height + 1.4)
    axes = fig.subplots(1, len(views), squeeze=False, gridspec_kw={"width_ratios": ratios})[0]
    indices = pose_indices(track.t, poses)
    chain = np.stack([track.hip, track.knee, track.foot], axis=1)  # (n, 3 joints, 3)
    for ax, (name, h, v), (xlim, ylim) in zip(axes, views, limits):
        for j, k in enumerate(indices):
            shade = 0.25 + 0.75 * j / max(len(indices) - 1, 1)
            ax.plot(chain[k] @ h, chain[k] @ v, "-o", color=COLORS["leg"], alpha=shade, markersize=3,
                    linewidth=1.4, label="leg at even times" if j == 0 else None)
        if track.ankle is not None:  # the athlete's pointed foot: a thick stroke, ankle to toe
            for j, k in enumerate(indices):
                shade = 0.25 + 0.75 * j / max(len(indices) - 1, 1)
                ends = np.stack([track.ankle[k], track.foot[k]])
                ax.plot(ends @ h, ends @ v, "-", color=COLORS["foot"], alpha=shade, linewidth=4.0,
                        solid_capstyle="round", label="pointed foot" if j == 0 else None)
        ax.plot(track.foot @ h, track.foot @ v, color=COLORS["foot"], linewidth=1.2, label="foot path")
        ax.set(xlabel=_axis_label(h), ylabel=_axis_label(v), title=name, xlim=xlim, ylim=ylim, aspect="equal")
    # Below the panels, outside every axes: a legend inside one would cover its data.
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3)
    fig.suptitle(title)
    # Room between the figure title and the panel titles (the default pad let the title overlap
    # the middle panel's "front view" by a few points).
    fig.get_layout_engine().set(h_pad=0.1)
    _status_note(fig, result)
    return fig


@styled
def kick3d_figure(track, poses: int = 9, title="The kick in space (cf. thesis Fig. 3.6)"):
    """The leg in 3-D from a :class:`LegTrack` (a roundhouse result, or a planar one mapped)."""
    fig = new_figure(6.0, 5.2)
    ax = fig.add_subplot(projection="3d")
    chain = np.stack([track.hip, track.knee, track.foot], axis=1)
    indices = pose_indices(track.t, poses)
    for j, k in enumerate(indices):
        shade = 0.25 + 0.75 * j / max(len(indices) - 1, 1)
        ax.plot(chain[k, :, 0], chain[k, :, 1], chain[k, :, 2], "-o", color=COLORS["leg"], alpha=shade,
                markersize=3, label="leg at even times" if j == 0 else None)
    if track.ankle is not None:  # the athlete's pointed foot
        for j, k in enumerate(indices):
            ends = np.stack([track.ankle[k], track.foot[k]])
            ax.plot(ends[:, 0], ends[:, 1], ends[:, 2], "-", color=COLORS["foot"], linewidth=4.0,
                    alpha=0.25 + 0.75 * j / max(len(indices) - 1, 1), label="pointed foot" if j == 0 else None)
    ax.plot(track.foot[:, 0], track.foot[:, 1], track.foot[:, 2], color=COLORS["foot"], label="foot path")
    ax.plot(track.knee[:, 0], track.knee[:, 1], track.knee[:, 2], color=COLORS["knee"], linewidth=1.0, label="knee path")
    points = track.points()
    centre, half = (points.max(0) + points.min(0)) / 2, (points.max(0) - points.min(0)).max() / 2 + 0.1
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half),
           zlim=(centre[2] - half, centre[2] + half), xlabel="backward [m]", ylabel="lateral (+ right) [m]", zlabel="up [m]")
    ax.set_box_aspect((1, 1, 1))
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.view_init(elev=20, azim=-35)
    ax.legend(loc="upper left")
    ax.set_title(title + (f"\n{track.label}" if track.label else ""))
    return fig


def figures_for(result):
    """(file stem, figure builder) for every figure that applies to one result."""
    planar = is_planar_result(result)
    out = []
    if planar:
        out.append(("fig3_1_torus", lambda: torus_figure(result)))
    out += [("fig3_2_hamiltonian", lambda: hamiltonian_figure(result)),
            ("fig3_4_kick_diagram", lambda: kick_diagram(result)),
            ("fig3_5_torques", lambda: torques_figure(result))]
    if planar:
        if has_eq3_1_map(result):  # Eq. 3.1 lifts the thesis's leg: an athlete's front kick has none
            out.append(("fig3_6_kick3d_eq3_1", lambda: kick3d_figure(torus_map(result))))
    else:
        out.append(("fig3_6_kick3d", lambda: kick3d_figure(track_from_result(result))))
    if "kick" in result.summary:  # an athlete kick (docs/model.md §7)
        from .athlete import envelope_figure, toe_speed_figure

        out += [("toe_speed", lambda: toe_speed_figure(result)), ("torque_envelopes", lambda: envelope_figure(result))]
        if "sensitivities" in result.summary:  # kickocp.athlete_sensitivity
            from .athlete import sensitivity_figure

            out.append(("strength_sensitivities", lambda: sensitivity_figure(result)))
    return out


def plot_results(results, names, out, formats=("png",), overlay=False, announce=print, dpi=None) -> list[Path]:
    """Write every applicable figure of every result (prefixed by its name when several)."""
    out = Path(out)
    written = []
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"unknown figure format {fmt!r} (known: {', '.join(FORMATS)})")

    def emit(stem, fig):
        for fmt in formats:
            written.append(save(fig, out / f"{stem}.{fmt}", fmt, dpi))

    for result, name in zip(results, names):
        prefix = f"{name}_" if len(results) > 1 else ""
        for stem, build in figures_for(result):
            emit(prefix + stem, build())
        if not is_planar_result(result):
            announce(f"{name}: no torus figures (3.1, 3.3) for a non-planar result")
    if overlay:
        planar = [(r, n) for r, n in zip(results, names) if is_planar_result(r)]
        if planar:
            emit("fig3_3_overlay", overlay_figure([r for r, _ in planar], [n for _, n in planar]))
        else:
            announce("--overlay: no planar results to overlay on the torus")
    return written
