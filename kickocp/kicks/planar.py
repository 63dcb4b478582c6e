"""The planar front kick as an optimal-control problem (docs/model.md §2): costs, boundary sets, guesses.

Named as its model (:class:`kickocp.models.planar.PlanarFrontKick`); the config sections it adds
to the shared ones: ``bounds.hip_angle`` and ``[path]`` (the hip is an angle here).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..models import PlanarFrontKick
from ..problem import BoundarySet, Box, InitialGuess, OptimalControlProblem, PathConstraint
from ..schema import INF, Key, ordered
from ..spec import RunSpec, as_section, as_spec
from ._family import Family, shared_model
from .geometry import leg_geometry
from .roundhouse import eq3_1_outputs
from .library import (COST, FINAL_TIME, GUESS, JOINT_BOUNDS, MODEL, TERMINAL, cost_parameters, effort_cost,
                      leg_kick_problem, leg_parameters)

SECTIONS = {
    "model": MODEL,
    "cost": COST,
    "terminal": TERMINAL,
    "bounds": {**FINAL_TIME, "hip_angle": Key("range", [-INF, INF], ordered), **JOINT_BOUNDS},
    "path": {"hip_rate": Key("range", [-INF, INF], ordered, "bounds on the hip rate e along the path")},
    "guess": GUESS,
}


@shared_model("model")
def build_model(cfg: RunSpec) -> PlanarFrontKick:
    return PlanarFrontKick(leg_parameters(cfg), as_spec(cfg).model.torque_convention)


def planar_front_kick(cfg: RunSpec) -> OptimalControlProblem:
    cfg = as_spec(cfg)
    model = build_model(cfg)
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    hip_angle, knee_angle, knee_momentum = x[0], x[1], x[3]
    hip_rate = model.velocities(x)[0]

    P = cost_parameters(cfg)
    running, running_p = P.function("running_cost", [x, u], effort_cost(P, u[0], u[1]), ["x", "u"], ["l"])
    phi = -P["cost.power_weight"] / 2 * knee_momentum**2
    hard = cfg.terminal.mode == "hard"
    if hard:
        end = ca.Function("terminal_set", [x], [ca.vertcat(hip_angle - math.pi / 2, knee_angle, hip_rate)], ["x"], ["residual"])
        terminal = BoundarySet(end, "hip_angle = pi/2, knee_angle = 0, hip_rate = 0", free=("knee_rate",))
    else:
        phi += P["terminal.soft_weight"] / 2 * (ca.cos(hip_angle) ** 2 + ca.sin(knee_angle) ** 2 + hip_rate**2)
        terminal = BoundarySet(ca.Function("terminal_set", [x], [ca.DM.zeros(0, 1)], ["x"], ["residual"]), "free (soft end cost)")

    b = cfg.bounds
    state_bounds = Box([b.hip_angle[0], b.knee_angle[0], -np.inf, -np.inf], [b.hip_angle[1], b.knee_angle[1], np.inf, np.inf])
    control_bounds = Box([b.hip_torque[0], b.knee_torque[0]], [b.hip_torque[1], b.knee_torque[1]])
    path = []
    rate_lo, rate_hi = cfg.path.hip_rate
    if math.isfinite(rate_lo) or math.isfinite(rate_hi):
        rate = ca.Function("hip_rate", [x], [hip_rate], ["x"], ["c"])
        path.append(PathConstraint(rate, Box([rate_lo], [rate_hi]), ("hip_rate",)))

    problem = leg_kick_problem(model, cfg, x, P, running, running_p, phi, np.zeros(model.nx), terminal,
                               state_bounds, control_bounds, planar_guess(model, cfg.guess), path_constraints=path,
                               fixed_end={"hip_angle": math.pi / 2, "knee_angle": 0.0} if hard else {},
                               geometry=leg_geometry(model, si=False, control_bounds=control_bounds, strike_configuration=[math.pi / 2, 0.0],
                                                     torque_convention=cfg.model.torque_convention))
    problem.outputs.update(eq3_1_outputs(cfg))  # its 3-D figure: the kick lifted by Eq. 3.1 (docs/model.md §3)
    return problem


def planar_guess(model: PlanarFrontKick, g, samples: int = 101) -> InitialGuess:
    """Three families of starts: a smooth lift with the knee flexing, a straight line, rest
    (``g``: the spec's guess section)."""
    g = as_section("guess", g)
    s = np.linspace(0.0, 1.0, samples)
    t1 = g.final_time
    if g.kind == "rest":
        q, qdot = np.zeros((samples, 2)), np.zeros((samples, 2))
    elif g.kind == "linear":
        q = np.column_stack([math.pi / 2 * s, np.zeros(samples)])
        qdot = np.column_stack([np.full(samples, math.pi / 2 / t1), np.zeros(samples)])
    else:
        smooth = s**2 * (3 - 2 * s)
        q = np.column_stack([math.pi / 2 * smooth, -g.knee_flexion * np.sin(math.pi * s) ** 2])
        qdot = np.column_stack([math.pi / 2 * 6 * s * (1 - s), -g.knee_flexion * math.pi * np.sin(2 * math.pi * s)]) / t1
    momenta = np.asarray(model.momenta(q.T, qdot.T)).T
    return InitialGuess(s, np.hstack([q, momenta]), s, np.zeros((samples, model.nu)), t1)


FAMILY = Family("planar_front_kick", SECTIONS, planar_front_kick, build_model,
                "SO(2) x SO(2): hip and knee hinges in the sagittal plane")
