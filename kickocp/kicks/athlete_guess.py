"""Initial guesses of the athlete kicks: swings from rest to a pose with the toe on the target.

The end pose comes from inverse kinematics (a small NLP, deterministic): the planar kick's
(α, β) with the knee flexed; for the roundhouse the hip rotor and knee angle that put the toe on
the target with the knee's extension moving the toe along the strike direction (the sweep of a
roundhouse). The path to it is a family: the hip turning smoothly to the end pose (after an
optional backswing, a wind-up against the kick's direction), the knee chambering (flexing by
``chamber`` rad at mid-swing) and extending into the target. A roundhouse's path may pass
through a chamber pose (``via``: the thigh's direction from the hip at mid-swing and its twist
about its own axis), the kick's style: the thigh lifted to the side, or in front.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .. import lie
from ..problem import InitialGuess
from ..spec import as_spec
from .athlete_limits import zero_torque_activations
from .roundhouse import guess_from_path

DEFAULT_TIME = {"max_speed": 0.4, "min_time": 0.3, "time_effort": 0.4}


def end_pose(model, cfg) -> np.ndarray:
    """Configuration coordinates with the toe on the target (knee flexed, within the ranges)."""
    nq = model.nq
    q = ca.SX.sym("q", nq)
    _, toe = model.world_points(q)
    target = ca.DM(as_spec(cfg).kick["target"])
    a = as_spec(cfg).athlete
    lo, hi = [a["knee_range"][0] + 0.05], [min(a["knee_range"][1], -0.05)]
    if nq == 2:
        f = ca.sumsqr(toe - target) + 1e-6 * q[1] ** 2
        nlp, x0 = {"x": q, "f": f}, [math.pi / 2, -0.8]
        lbx, ubx = [a["hip_range"][0], lo[0]], [a["hip_range"][1], hi[0]]
        g, lbg, ubg = [], [], []
    else:
        sweep = ca.jacobian(toe, q[4])  # toe velocity per unit knee extension rate
        d = as_spec(cfg).kick["strike_direction"] or [0.0, -1.0, 0.0]
        d = ca.DM(d) / np.linalg.norm(d)
        f = -ca.dot(sweep, d) / ca.norm_2(sweep) + 1e-3 * q[4] ** 2
        g = ca.vertcat(ca.sumsqr(q[:4]) - 1, toe - target)
        nlp, lbg, ubg = {"x": q, "f": f, "g": g}, [0.0] * 4, [0.0] * 4
        x0 = np.r_[np.asarray(lie.exp([0.6, 0.6, 0.3])).ravel(), -1.0]
        lbx, ubx = [-1.0] * 4 + lo, [1.0] * 4 + hi
    solver = ca.nlpsol("end_pose", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
    out = solver(x0=x0, lbx=lbx, ubx=ubx, **({"lbg": lbg, "ubg": ubg} if g is not None and len(lbg) else {}))
    pose = np.asarray(out["x"]).ravel()
    if nq == 5:
        pose[:4] /= np.linalg.norm(pose[:4])
    return pose


def thigh_rotor(direction, twist: float = 0.0) -> np.ndarray:
    """The hip rotor that turns the hanging thigh (body e3 along −e3 of the world) to point along
    ``direction`` (world, from the hip) by the shortest rotation, then twists it by ``twist`` rad
    about its own axis."""
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(down, u)
    sine = np.linalg.norm(axis)
    turn = axis / sine * math.atan2(sine, down @ u) if sine > 1e-12 else np.array([math.pi * (down @ u < 0), 0.0, 0.0])
    return np.asarray(lie.qmul(lie.exp(turn), lie.exp([0.0, 0.0, twist]))).ravel()


def _geodesic(q0, q1, s):
    """The rotor a fraction ``s`` of the way from ``q0`` to ``q1`` (the shorter way round)."""
    q1 = q1 if q0 @ q1 >= 0 else -q1
    step = np.asarray(lie.log(lie.qmul(lie.qconj(q0), q1))).ravel()
    return np.asarray(lie.qmul(q0, lie.exp(s * step))).ravel()


def athlete_guess(model, cfg, chamber: float = 1.2, backswing: float = 0.0, t1: float | None = None,
                  samples: int = 101, via: tuple | None = None) -> InitialGuess:
    """A swing to :func:`end_pose`; ``backswing`` (rad) first turns the hip the other way;
    ``via = (direction, twist)`` (roundhouse) passes the thigh through :func:`thigh_rotor` of them at
    mid-swing instead."""
    k = as_spec(cfg).kick
    t1 = t1 or k["guess_time"] or DEFAULT_TIME[k["objective"]]
    lo, hi = k["final_time"]
    t1 = min(max(t1, lo), hi)
    pose = end_pose(model, cfg)
    s = np.linspace(0.0, 1.0, samples)
    smooth = s**2 * (3 - 2 * s)
    wind = -backswing * np.sin(math.pi * s) ** 2  # back and forth, zero at both ends
    knee_end = pose[-1]
    knee = knee_end * s**2 - chamber * np.sin(math.pi * s) ** 2 * (1 - s)
    knee = np.clip(knee, as_spec(cfg).athlete["knee_range"][0], as_spec(cfg).athlete["knee_range"][1])
    if model.nq == 2:
        hip = np.clip(pose[0] * smooth + wind, *as_spec(cfg).athlete["hip_range"])
        q = np.column_stack([hip, knee])
        qdot = np.gradient(q, s * t1, axis=0)
        momenta = np.asarray(model.momenta(q.T, qdot.T)).T
        return zero_torque_activations(model, cfg, InitialGuess(s, np.hstack([q, momenta]), s, np.zeros((samples, model.nu)), t1))
    if via is not None:
        chamber_pose = thigh_rotor(*via)
        rest = np.array([1.0, 0.0, 0.0, 0.0])
        half = np.minimum(2 * s, 1.0)
        rotors = [_geodesic(rest, chamber_pose, h**2 * (3 - 2 * h)) if sk <= 0.5 else
                  _geodesic(chamber_pose, pose[:4], (2 * sk - 1) ** 2 * (3 - 2 * (2 * sk - 1))) for sk, h in zip(s, half)]
        return zero_torque_activations(model, cfg, guess_from_path(model, s, rotors, knee, t1))
    log_end = np.asarray(lie.log(pose[:4])).ravel()
    # The backswing turns the thigh about the end pose's axis, against it.
    axis = log_end / max(np.linalg.norm(log_end), 1e-12)
    rotors = [np.asarray(lie.exp(sk * log_end + wk * axis / 2)).ravel() for sk, wk in zip(smooth, wind)]
    return zero_torque_activations(model, cfg, guess_from_path(model, s, rotors, knee, t1))
