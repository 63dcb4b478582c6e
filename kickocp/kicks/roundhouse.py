"""The roundhouse kick as an optimal-control problem (docs/model.md §3): SO(3) x SO(2), free final time.

The terminal hip orientation is a rotation, not a quaternion: the residual is
``vec(w_target⁻¹ ⊗ w)`` (3 equations), zero exactly at ``w = ±w_target`` for a unit ``w`` and of
full rank 3 there, so the NLP keeps a full-rank constraint Jacobian and either sign is accepted.
The knee ends straight (β = 0; with β ∈ [-π, 0] that is ``w_β = ±1``), the thigh at rest (e = 0),
the knee rate n free but for the terminal inequality n(t1) >= 0 that the knee bound implies
(``library.knee_rate_at_the_end``; inactive at the optima found). Its config sections add
``[target]`` and ``guess.thigh_twist`` to the shared ones; it has no ``bounds.hip_angle`` or
``[path]`` (the hip is a rotor).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .. import lie
from ..models import RoundhouseKick
from ..problem import BoundarySet, Box, InitialGuess, OptimalControlProblem, Parameters
from ..schema import Key
from ..spec import RunSpec, as_spec
from ._family import Family, shared_model
from .geometry import leg_geometry
from .library import (COST, FINAL_TIME, GUESS, JOINT_BOUNDS, MODEL, TERMINAL, cost_parameters, effort_cost,
                      leg_kick_problem, leg_parameters)


def _nonzero_vector(v):
    if len(v) != 3:
        return "must be a list of 3 numbers"
    return None if math.fsum(c * c for c in v) > 1e-24 else "must be a non-zero vector"


SECTIONS = {
    "model": MODEL,
    "cost": COST,
    "terminal": TERMINAL,
    "target": {  # the terminal hip rotation w_α(t1) = ±exp(angle/2 · axis)
        "hip_axis": Key("vector", [0.0, 1 / math.sqrt(2), 1 / math.sqrt(2)], _nonzero_vector,
                        "axis of the terminal hip rotation (normalised; docs/model.md §3 default (0,1,1)/sqrt 2)"),
        "hip_angle": Key("float", math.pi, None, "angle of the terminal hip rotation (rad)"),
    },
    "bounds": {**FINAL_TIME, **JOINT_BOUNDS},
    "guess": {**GUESS, "thigh_twist": Key("float", 0.0, None, "peak twist of the thigh about its axis (rad)")},
}


@shared_model("model")
def build_model(cfg: RunSpec) -> RoundhouseKick:
    return RoundhouseKick(leg_parameters(cfg), as_spec(cfg).model.torque_convention)


def target_rotor(cfg: RunSpec) -> np.ndarray:
    """``exp(θ/2 â)`` of config ``target.hip_axis`` (normalised) and ``target.hip_angle``."""
    target = as_spec(cfg).target
    axis = np.asarray(target.hip_axis, float)
    return np.asarray(lie.exp(axis / np.linalg.norm(axis) * target.hip_angle)).ravel()


def target_parameters(cfg: RunSpec) -> dict:
    """The target as re-solvable parameters: a changed target rebuilds nothing."""
    target = as_spec(cfg).target
    return {"target.hip_axis": list(target.hip_axis), "target.hip_angle": target.hip_angle}


def symbolic_target_rotor(P: Parameters):
    """:func:`target_rotor` of the parameters ``P`` (symbols)."""
    axis = P["target.hip_axis"]
    return lie.exp(axis / ca.norm_2(axis) * P["target.hip_angle"])


def orientation_error(target, q):
    """``vec(w_target⁻¹ ⊗ w)``: the sine-of-half-angle vector of the remaining rotation."""
    target = target if isinstance(target, (ca.SX, ca.MX)) else ca.DM(target)
    return lie.qmul(lie.qconj(target), q)[1:4]


def roundhouse_kick(cfg: RunSpec) -> OptimalControlProblem:
    cfg = as_spec(cfg)
    model = build_model(cfg)
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    q, knee_angle, knee_momentum = x[0:4], x[4], x[8]
    hip_rate = model.velocities(x)[0:3]
    P = cost_parameters(cfg, target_parameters(cfg))
    target = symbolic_target_rotor(P)
    running, running_p = P.function("running_cost", [x, u], effort_cost(P, u[0:3], u[3]), ["x", "u"], ["l"])
    phi = -P["cost.power_weight"] / 2 * knee_momentum**2
    hard = cfg.terminal.mode == "hard"
    if hard:
        end, end_p = P.function("terminal_set", [x], ca.vertcat(orientation_error(target, q), knee_angle, hip_rate),
                                ["x"], ["residual"])
        terminal = BoundarySet(end, "hip rotor = ±target, knee_angle = 0, hip_rate = 0", free=("knee_rate",), parametric=end_p)
    else:
        # The soft end of docs/model.md §2 carried over: |vec(w_t⁻¹ w)|² = sin²(angle to target / 2).
        phi += P["terminal.soft_weight"] / 2 * (ca.sumsqr(orientation_error(target, q)) + ca.sin(knee_angle) ** 2 + ca.sumsqr(hip_rate))
        terminal = BoundarySet(ca.Function("terminal_set", [x], [ca.DM.zeros(0, 1)], ["x"], ["residual"]), "free (soft end cost)")

    b = cfg.bounds
    inf3 = [-np.inf] * 4
    state_bounds = Box(inf3 + [b.knee_angle[0]] + [-np.inf] * 4, [np.inf] * 4 + [b.knee_angle[1]] + [np.inf] * 4)
    control_bounds = Box([b.hip_torque[0]] * 3 + [b.knee_torque[0]], [b.hip_torque[1]] * 3 + [b.knee_torque[1]])
    x0 = np.zeros(model.nx)
    x0[0] = 1.0
    return leg_kick_problem(model, cfg, x, P, running, running_p, phi, x0, terminal, state_bounds, control_bounds,
                            lift_guess(model, cfg), fixed_end={"knee_angle": 0.0} if hard else {},
                            rotor_blocks=model.rotor_blocks,
                            geometry=leg_geometry(model, si=False, control_bounds=control_bounds, strike_configuration=[*target_rotor(cfg), 0.0],
                                                  torque_convention=cfg.model.torque_convention))


def guess_from_path(model: RoundhouseKick, s, hip_rotors, knee_angles, t1, controls=None) -> InitialGuess:
    """A guess from sampled rotors and knee angles; velocities by differences, momenta G v."""
    s = np.asarray(s, float)
    hip_rotors = np.asarray(hip_rotors, float)
    hip_rotors = hip_rotors / np.linalg.norm(hip_rotors, axis=1, keepdims=True)
    t = s * t1
    qdot = np.gradient(hip_rotors, t, axis=0)
    omega = np.array([np.asarray(lie.body_rate(qk, dk)).ravel() for qk, dk in zip(hip_rotors, qdot)])
    n = np.gradient(knee_angles, t)
    q = np.column_stack([hip_rotors, knee_angles])
    momenta = np.asarray(model.momenta(q.T, np.column_stack([omega, n]).T)).T
    controls = np.zeros((len(s), model.nu)) if controls is None else np.asarray(controls, float)
    return InitialGuess(s, np.hstack([q, momenta]), s, controls, t1)


def lift_guess(model: RoundhouseKick, cfg: RunSpec, samples: int = 101, twist: float | None = None) -> InitialGuess:
    """Lift the thigh along the geodesic to its target while twisting it about its own axis.

    ``w(s) = exp(σ(s) log w_target) ⊗ exp(τ sin(π s) e3)`` (σ smooth from 0 to 1, τ the twist,
    body e3 is the thigh's axis) and the knee flexing as in the planar smooth guess.
    """
    cfg = as_spec(cfg)
    g = cfg.guess
    s = np.linspace(0.0, 1.0, samples)
    twist = g.thigh_twist if twist is None else twist
    if g.kind == "rest":
        return guess_from_path(model, s, np.tile([1.0, 0, 0, 0], (samples, 1)), np.zeros(samples), g.final_time)
    log_target = np.asarray(lie.log(target_rotor(cfg))).ravel()
    smooth = s if g.kind == "linear" else s**2 * (3 - 2 * s)
    flexion = np.zeros(samples) if g.kind == "linear" else -g.knee_flexion * np.sin(math.pi * s) ** 2
    rotors = [np.asarray(lie.qmul(lie.exp(sk * log_target), lie.exp([0.0, 0.0, twist * math.sin(math.pi * s0)]))).ravel()
              for sk, s0 in zip(smooth, s)]
    return guess_from_path(model, s, rotors, flexion, g.final_time)


def torus_configuration(cfg: dict, hip_angles, knee_angles) -> np.ndarray:
    """Thesis Eq. 3.1 (docs/model.md §3): planar angles (α, β) as roundhouse configurations, one row each.

    The hip angle α becomes a rotation about the target axis â by ``α θ/(π/2)`` (θ the target
    angle), so α = π/2 lands on the target; for the default target (θ = π, â = (0,1,1)/√2) that
    is ``w_α = cos α - sin α (b3 + b2)/√2`` as printed. The knee angle is kept: the model's knee
    rotor is ``w_β = cos(β/2) - sin(β/2) b2``. Rows are ``(w_α as (w, x, y, z), β)``.
    """
    axis, scale = _torus_axis_and_scale(cfg)
    rotors = np.array([np.asarray(lie.exp(axis * scale * a)).ravel() for a in np.atleast_1d(hip_angles)])
    return np.column_stack([rotors, np.atleast_1d(knee_angles)])


def eq3_1_outputs(cfg: dict) -> dict[str, ca.Function]:
    """A planar state's knee and foot (world) lifted by Eq. 3.1 onto the roundhouse leg of the
    same ``model`` section, toward the default roundhouse target: the outputs a planar result
    stores so its 3-D figure needs no model (kickocp.viz.figures)."""
    lifted = as_spec({"problem": "roundhouse_kick", "model": as_spec(cfg).model.to_dict(),
                      "target": {k: key.default for k, key in SECTIONS["target"].items()}})
    model = build_model(lifted)
    axis, scale = _torus_axis_and_scale(lifted)
    x = ca.SX.sym("x", 4)  # the planar state: alpha, beta, and two momenta
    q = ca.vertcat(lie.exp(ca.DM(axis) * scale * x[0]), x[1])
    knee, foot = model.world_points(q)
    return {"eq3_1_knee_position": ca.Function("eq3_1_knee_position", [x], [knee], ["x"], ["p"]),
            "eq3_1_foot_position": ca.Function("eq3_1_foot_position", [x], [foot], ["x"], ["p"])}


def _torus_axis_and_scale(cfg: RunSpec):
    target = as_spec(cfg).target
    axis = np.asarray(target.hip_axis, float)
    return axis / np.linalg.norm(axis), target.hip_angle / (math.pi / 2)


def torus_map(model: RoundhouseKick, cfg: dict, t, planar_state, planar_velocity, t_control, planar_control) -> InitialGuess:
    """A planar trajectory mapped onto SO(3) x SO(2) by Eq. 3.1 (:func:`torus_configuration`).

    Rotation about a fixed axis has body velocity ``α̇ θ/(π/2) â``; momenta are ``G v``; the
    hip torque is carried along â likewise.
    """
    axis, scale = _torus_axis_and_scale(cfg)
    t, planar_state, planar_velocity = np.asarray(t, float), np.asarray(planar_state, float), np.asarray(planar_velocity, float)
    t1 = float(t[-1])
    q = torus_configuration(cfg, planar_state[:, 0], planar_state[:, 1])
    v = np.column_stack([np.outer(planar_velocity[:, 0] * scale, axis), planar_velocity[:, 1]])
    momenta = np.asarray(model.momenta(q.T, v.T)).T
    pu = np.asarray(planar_control, float)
    controls = np.column_stack([np.outer(pu[:, 0] * scale, axis), pu[:, 1]])
    return InitialGuess(t / t1, np.hstack([q, momenta]), np.asarray(t_control, float) / t1, controls, t1)


FAMILY = Family("roundhouse_kick", SECTIONS, roundhouse_kick, build_model,
                "SO(3) x SO(2): a ball-joint hip rotor and the knee hinge")
