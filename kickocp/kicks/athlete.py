"""Athlete kicks (docs/model.md §7): a human leg in SI units, strength limits, the toe at a target.

Two problems share this module: ``athlete_front_kick`` (the planar model) and
``athlete_roundhouse_kick`` (SO(3) x SO(2)). Both start at rest, hanging, and end with the toe
(the distal end of the shank-and-pointed-foot segment) at ``kick.target`` at a free t1 within
``kick.final_time``. Objectives (``kick.objective``), each plus ``ε ∫ Σ (τ_i/T0_i)² dt``:

* ``max_speed``: ``-|v_toe(t1)|``, or ``-v_toe(t1)·d`` with a strike direction d;
* ``min_time``: ``t1`` (``|v_toe(t1)| ≥ kick.min_speed``, or ``v·d ≥``, if that is positive);
* ``time_effort``: the thesis's ``∫ 1 + ½ Σ (τ_i/T0_i)² dt`` in SI units (torques over T0).
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from ..schema import ConfigError
from ..spec import RunSpec, as_spec
from ..problem import BoundarySet, Box, OptimalControlProblem, Parameters, PathConstraint
from .athlete_guess import athlete_guess
from .athlete_reach import check_reach
from .athlete_limits import (activation_torque, build_model, effort_scales, envelope_open, joints_of, limit_use,
                             strength_limits, torque_box, torque_velocity_constraint)
from ._family import Family
from .geometry import athlete_geometry
from .athlete_sections import SECTIONS
from .library import model_outputs

SPEED_FLOOR = 1e-12  # |v| as sqrt(v·v + floor): differentiable at rest (the guess), 1e-12 m/s off


# Per model (the strength sensitivities rebuild the problem 16 times on one model): the symbolic
# functions of its segments alone, built once. A few models at most are alive at a time.
@functools.lru_cache(maxsize=8)
def toe_functions(model):
    """World position and velocity of the toe as named functions of the state."""
    x = ca.SX.sym("x", model.nx)
    q = x[: model.nq]
    _, toe = model.world_points(q)
    qdot = model.configuration_rate(q, model.velocities(x))
    velocity = ca.mtimes(ca.jacobian(toe, q), qdot)
    return (ca.Function("toe_position", [x], [toe], ["x"], ["p"]),
            ca.Function("toe_velocity", [x], [velocity], ["x"], ["v"]))


_model_outputs = functools.lru_cache(maxsize=8)(model_outputs)


def strike_direction(cfg) -> np.ndarray | None:
    d = as_spec(cfg).kick.strike_direction
    return None if not d else np.asarray(d, float) / np.linalg.norm(d)


def athlete_kick(cfg: RunSpec, guess=None, model=None) -> OptimalControlProblem:
    """The problem of ``cfg``; ``guess`` instead of the plain swing (which solves an inverse
    kinematics NLP) and ``model`` instead of a new one of ``cfg``'s segments: the strength
    sensitivities rebuild the problem at other strengths, with the same guess and segments."""
    cfg = as_spec(cfg)
    planar = cfg.problem == "athlete_front_kick"
    k = cfg.kick
    if planar and abs(k.target[1]) > 0:
        raise ConfigError("kick.target: the planar front kick moves in the e1-e3 plane; its target needs e2 = 0")
    check_reach(cfg)  # an unreachable target: refused here, before any solve
    model = model if model is not None else build_model(cfg)
    joints, limits = joints_of(cfg.problem), strength_limits(cfg)
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    toe_position, toe_velocity = toe_functions(model)
    P = Parameters({"kick.target": list(k.target), "kick.effort_weight": k.effort_weight})
    scales = ca.DM(effort_scales(joints, limits))
    # strength.formulation = "activation": the controls are activations, the torque limits hold by construction.
    activation = cfg.strength.formulation == "activation"
    torque = activation_torque(model, joints, limits) if activation else None
    if activation and torque is None:
        raise ConfigError("strength.formulation = \"activation\" needs a limit (isometric or velocity) switched on")
    tau = u if torque is None else torque(x, u)
    effort = ca.sumsqr(tau / scales)
    objective = k.objective
    running_expr = (1 + effort / 2) if objective == "time_effort" else (P["kick.effort_weight"] * effort
                                                                          + (1 if objective == "min_time" else 0))
    running, running_p = P.function("running_cost", [x, u], running_expr, ["x", "u"], ["l"])
    v_end = toe_velocity(x)
    d = strike_direction(cfg)
    speed = ca.dot(v_end, ca.DM(d)) if d is not None else ca.sqrt(ca.dot(v_end, v_end) + SPEED_FLOOR)
    phi = -speed if objective == "max_speed" else ca.DM(0)
    terminal_cost, terminal_cost_p = P.function("terminal_cost", [x], phi, ["x"], ["phi"])
    end, end_p = P.function("terminal_set", [x], toe_position(x) - P["kick.target"], ["x"], ["residual"])
    target_text = ", ".join(f"{c:g}" for c in k.target)
    terminal = BoundarySet(end, f"toe at ({target_text}) m from the hip", free=tuple(model.momentum_names), parametric=end_p)
    terminal_constraints = []
    if objective == "min_time" and k.min_speed > 0:
        fn = ca.Function("impact_speed", [x], [speed], ["x"], ["c"])
        terminal_constraints.append(PathConstraint(fn, Box([k.min_speed], [np.inf]), ("impact_speed",)))

    a = cfg.athlete
    path = torque_velocity_constraint(model, joints, limits) if torque is None else envelope_open(model, joints, limits)
    if planar:
        state_bounds = Box([a.hip_range[0], a.knee_range[0], -np.inf, -np.inf],
                           [a.hip_range[1], a.knee_range[1], np.inf, np.inf])
        start = np.zeros(model.nx)
    else:
        lo, hi = np.full(model.nx, -np.inf), np.full(model.nx, np.inf)
        lo[4], hi[4] = a.knee_range
        state_bounds = Box(lo, hi)
        start = np.zeros(model.nx)
        start[0] = 1.0
        # The thigh axis -R e3 at most thigh_cone from hanging (-e3): (R e3)·e3 = 1 - 2(qx² + qy²).
        cone = ca.Function("thigh_cone", [x], [1 - 2 * (x[1] ** 2 + x[2] ** 2)], ["x"], ["c"])
        path.append(PathConstraint(cone, Box([math.cos(a.thigh_cone)], [np.inf]), ("thigh_cone",)))
    for i, (name, value) in enumerate(zip(model.state_names, start)):
        if not state_bounds.lower[i] <= value <= state_bounds.upper[i]:
            raise ConfigError(f"the anatomical range of {name} excludes the hanging start {name} = {value:g}")

    outputs = {**_model_outputs(model), "toe_position": toe_position, "toe_velocity": toe_velocity}
    problem = OptimalControlProblem(
        name=cfg.problem,
        dynamics=model.dynamics if torque is None else ca.Function(
            "dynamics", [x, u], [model.dynamics(x, tau)], ["x", "u"], ["xdot"]),
        running_cost=running,
        terminal_cost=terminal_cost,
        initial=BoundarySet.point(start, model.state_names),
        terminal=terminal,
        state_names=model.state_names,
        control_names=model.control_names,
        final_time=Box([k.final_time[0]], [k.final_time[1]]),
        state_bounds=state_bounds,
        control_bounds=torque_box(joints, limits, model.nu) if torque is None else Box(-np.ones(model.nu), np.ones(model.nu)),
        guess=guess if guess is not None else athlete_guess(model, cfg),
        path_constraints=path,
        terminal_constraints=terminal_constraints,
        outputs=outputs,
        parameters=P,
        parametric={"running_cost": running_p, "terminal_cost": terminal_cost_p},
        rotor_blocks=getattr(model, "rotor_blocks", ()),
    )
    problem.report = functools.partial(kick_report, cfg, model, problem)
    problem.geometry = athlete_geometry(cfg, model, joints, limits, problem.control_bounds)  # for the views (kickocp.kicks.geometry)
    problem.torque = torque  # activations -> torques (None: the controls are the torques)
    return problem


#: The report's samples of a trajectory, at least: 20 per interval at N = 40, fewer per interval on a
#: finer mesh (at least 4; N = 320: 4, against 20 before, where the re-integration was a fifth of a
#: converged level's cost outside Ipopt), which has the finer sampling of its own nodes.
REPORT_SAMPLES, MIN_SAMPLES_PER_INTERVAL = 800, 4


def kick_report(cfg, model, problem, arrays, per_interval: int | None = None) -> dict:
    """docs/model.md §7's figures of a trajectory (summary key ``kick``): speeds, times, limit use.

    Peaks and limit use are read off the trajectory at a fine sampling (each interval
    re-integrated from its node with its own controls, :mod:`kickocp.transcriptions._sampling`), not only at the
    points where the transcription enforced the limits: ``per_interval`` samples per interval
    (default: :data:`REPORT_SAMPLES` in all, at least :data:`MIN_SAMPLES_PER_INTERVAL` per interval).
    """
    from ..transcriptions import make_transcription
    from ..transcriptions._sampling import dense_trajectory

    cfg = as_spec(cfg)
    if per_interval is None:
        per_interval = max(MIN_SAMPLES_PER_INTERVAL, -(-REPORT_SAMPLES // max(len(arrays["t"]) - 1, 1)))
    transcription = make_transcription(cfg.method, problem, cfg.solver)
    try:
        t, state, control = dense_trajectory(problem, transcription, arrays, per_interval)
    except RuntimeError:  # a diverged failed iterate CVODES cannot integrate: the nodes alone
        t, state, per_interval = np.asarray(arrays["t"], float), np.asarray(arrays["state"], float), 0
        basis = transcription.control_basis()
        coeffs = np.asarray(arrays["interval_controls"], float)
        control = np.vstack([coeffs @ np.asarray(basis(0.0)).ravel(), coeffs[-1] @ np.asarray(basis(1.0)).ravel()])
    if getattr(problem, "torque", None) is not None:  # activations: the torques they give
        control = np.asarray(problem.torque.map(len(t))(state.T, np.asarray(control).T)).T
        # The torques at the nodes, each interval's activation from its start node (the last one's
        # at the end): the result's ``torque`` array (its ``control`` are the activations).
        nodes, a = np.asarray(arrays["state"], float), np.asarray(arrays["interval_controls"], float)[:, :, 0]
        a = np.vstack([a, a[-1:]])
        arrays["torque"] = np.asarray(problem.torque.map(len(nodes))(nodes.T, a.T)).T
    if model.nq == 5:  # CVODES between nodes keeps |w| = 1 to its tolerance; rounding removed
        state[:, :4] /= np.linalg.norm(state[:, :4], axis=1, keepdims=True)
    toe_position, toe_velocity = toe_functions(model)
    v = np.asarray(toe_velocity.map(len(t))(state.T)).T
    rates = np.asarray(model.velocities.map(len(t))(state.T)).T
    speed = np.linalg.norm(v, axis=1)
    nodes = np.asarray(arrays["state"], float)
    v_end = np.asarray(toe_velocity(nodes[-1])).ravel()
    d = strike_direction(cfg)
    knee_end = float(nodes[-1, model.nq - 1])
    hip_speed = np.linalg.norm(rates[:, : model.nv - 1], axis=1)
    return {
        "toe_speed_at_target": float(np.linalg.norm(v_end)),
        "toe_velocity_at_target": [float(c) for c in v_end],
        **({"toe_speed_along_strike": float(v_end @ d)} if d is not None else {}),
        "peak_toe_speed": float(speed.max()),
        "time_of_peak_toe_speed": float(t[int(np.argmax(speed))]),
        "time_of_impact": float(np.asarray(arrays["t"])[-1]),
        "peak_hip_speed": float(hip_speed.max()),
        "peak_knee_extension_speed": float(rates[:, -1].max()),
        "knee_angle_at_impact": knee_end,
        "knee_extension_at_impact_percent": float(100 * (math.pi - abs(knee_end)) / math.pi),
        "limit_use": limit_use(joints_of(cfg.problem), strength_limits(cfg), state, control, rates),
        "samples_per_interval": per_interval,
    }


# Their start strategy (kick.start = "auto"): several wind-ups, the best kept (kickocp.athlete_starts);
# a converged result gets the strength sensitivities (kickocp.athlete_sensitivity).
_STARTS = {"start_strategy": "athlete_wind_ups", "start_key": "kick.start", "finish": "strength_sensitivities"}
FAMILIES = (
    Family("athlete_front_kick", SECTIONS, athlete_kick, build_model,
           "docs/model.md §7: a human leg (de Leva), strength limits, the planar kick's toe at a target", **_STARTS),
    Family("athlete_roundhouse_kick", SECTIONS, athlete_kick, build_model,
           "docs/model.md §7: a human leg (de Leva), strength limits, the roundhouse's toe at a target", **_STARTS),
)
