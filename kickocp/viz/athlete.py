"""Figures of the athlete kicks (docs/model.md §7): toe speed over time, torques against their limits.

* :func:`toe_speed_figure`: |v_toe| (and, with a strike direction, v·d) over time, the impact at t1;
* :func:`envelope_figure`: each joint component's (ω, τ) path at the torque samples inside its
  limit envelope τ ≤ T0⁺ min(1, 1 − ω/ω_max⁺), −τ ≤ T0⁻ min(1, 1 + ω/ω_max⁻) (the limits as the
  config sets them; the axes in units of T0 and ω_max would hide which is which, so N m and rad/s);
* :func:`sensitivity_figure`: the headline figure's change per 1 % more of each strength parameter
  (summary ``sensitivities``, kickocp.athlete_sensitivity), ranked bars.
"""

from __future__ import annotations

import numpy as np

from .style import COLORS, CYCLE, LABELS, control_series, new_figure, styled
from .kinematics import geometry
from .style import status_note as _status_note


@styled
def toe_speed_figure(result, title="Toe speed"):
    t, v = np.asarray(result["t"]), np.asarray(result["toe_velocity"])
    fig = new_figure(6.4, 3.6)
    ax = fig.add_subplot()
    ax.plot(t, np.linalg.norm(v, axis=1), color=COLORS["foot"], label="|v toe|")
    d = geometry(result)["strike_direction"]
    if d:
        d = np.asarray(d, float)
        ax.plot(t, v @ d, color=COLORS["foot"], linestyle="--", label="along the strike direction")
    ax.axvline(t[-1], color=COLORS["target"], linewidth=0.8, label="at the target")
    ax.set(xlabel=LABELS["t"], ylabel="toe speed [m/s]", title=title)
    ax.legend(loc="upper left")
    _status_note(fig, result)
    return fig


@styled
def envelope_figure(result, title="Joint torques against their limit envelopes"):
    joints = geometry(result)["limits"]
    tc, u, _ = control_series(result)
    t, rates = np.asarray(result["t"]), np.asarray(result["velocities"])
    if "torque" in result.arrays:  # strength.formulation = "activation": the controls are activations
        tc, u = t, np.asarray(result["torque"])
    omega = np.column_stack([np.interp(tc, t, r) for r in rates.T])  # joint speeds at the torque samples
    fig = new_figure(3.2 * len(joints), 3.4)
    axes = fig.subplots(1, len(joints), squeeze=False)[0]
    for ax, joint, color in zip(axes, joints, CYCLE):
        pos, neg = joint["positive"], joint["negative"]
        span = 1.15 * max(pos["omega_max"], neg["omega_max"], np.max(np.abs(omega[:, joint["velocity"]])))
        w = np.linspace(-span, span, 401)
        upper = pos["T0"] * np.minimum(1.0, 1 - w / pos["omega_max"]) if pos["velocity"] else np.full_like(w, pos["T0"])
        lower = -neg["T0"] * np.minimum(1.0, 1 + w / neg["omega_max"]) if neg["velocity"] else np.full_like(w, -neg["T0"])
        ax.plot(w, upper, color="0.35", linewidth=1.0, label="limits")
        ax.plot(w, lower, color="0.35", linewidth=1.0)
        ax.plot(omega[:, joint["velocity"]], u[:, joint["control"]], ".-", color=color, markersize=3, linewidth=0.8,
                label="the kick")
        ax.set(xlabel=f"{joint['name']} speed [rad/s]", ylabel=f"{joint['name']} torque [N m]",
               title=f"{pos['name'].replace('_', ' ')} (+)")
    axes[0].legend(loc="lower left")
    fig.suptitle(title)
    _status_note(fig, result)
    return fig


@styled
def sensitivity_figure(result, title="What the kick hinges on: 1 % more strength"):
    sens = result.summary["sensitivities"]
    rows = sens["parameters"][::-1]  # the largest at the top
    fig = new_figure(6.4, 0.35 * len(rows) + 1.4)
    ax = fig.add_subplot()
    values = [r["figure_per_percent"] for r in rows]
    ax.barh([r["parameter"].removeprefix("strength.") for r in rows], values,
            color=[COLORS["foot"] if v >= 0 else "0.5" for v in values])
    ax.axvline(0.0, color="0.3", linewidth=0.8)
    ax.set(xlabel=f"{sens['figure'].replace('_', ' ')} [{sens['unit']}]", title=title)
    _status_note(fig, result)
    return fig
