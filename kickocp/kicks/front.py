"""The planar front kick as an optimal-control problem (SPEC §2): costs, boundary sets, guesses."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..config import SCHEMA, ConfigError
from ..models import LegParameters, PlanarFrontKick
from ..problem import BoundarySet, Box, InitialGuess, OptimalControlProblem, Parameters, PathConstraint


def leg_parameters(cfg: dict) -> LegParameters:
    m = cfg["model"]
    return LegParameters(l1=m["l1"], l2=m["l2"], m1=m["m1"], m2=m["m2"], g=m["g"], radius=m["radius"])


def build_model(cfg: dict) -> PlanarFrontKick:
    return PlanarFrontKick(leg_parameters(cfg), cfg["model"]["torque_convention"])


def cost_parameters(cfg, targets: dict | None = None) -> Parameters:
    """The weights (and a kick's ``targets``) a re-solve may change without rebuilding (config keys)."""
    return Parameters({"cost.a": cfg["cost"]["a"], "cost.b": cfg["cost"]["b"],
                       "cost.power_weight": cfg["cost"]["power_weight"], "terminal.soft_weight": cfg["terminal"]["soft_weight"],
                       **(targets or {})})


def effort_cost(P: Parameters, hip_torque, knee_torque):
    """The running cost of thesis 2.2.1: ``1 + a/2 |γ|² + b/2 μ²``."""
    return 1 + P["cost.a"] / 2 * ca.sumsqr(hip_torque) + P["cost.b"] / 2 * knee_torque**2


def _is_default_target(target: dict) -> bool:
    """The schema's roundhouse target, as a rotation (the axis normalised; to rounding)."""
    axis, angle = np.asarray(target["hip_axis"], float), target["hip_angle"]
    default_axis, default_angle = np.asarray(SCHEMA["target"]["hip_axis"].default), SCHEMA["target"]["hip_angle"].default
    return (np.allclose(axis / np.linalg.norm(axis), default_axis / np.linalg.norm(default_axis), rtol=0, atol=1e-12)
            and abs(angle - default_angle) <= 1e-12)


def planar_front_kick(cfg: dict) -> OptimalControlProblem:
    if not _is_default_target(cfg["target"]):
        # Not silently ignored: the planar end pose is SPEC §2's, thigh horizontal.
        raise ConfigError("[target] applies to the roundhouse kick only; the planar front kick ends at hip_angle = pi/2")
    model = build_model(cfg)
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    hip_angle, knee_angle, knee_momentum = x[0], x[1], x[3]
    hip_rate = model.velocities(x)[0]

    P = cost_parameters(cfg)
    running, running_p = P.function("running_cost", [x, u], effort_cost(P, u[0], u[1]), ["x", "u"], ["l"])
    phi = -P["cost.power_weight"] / 2 * knee_momentum**2
    hard = cfg["terminal"]["mode"] == "hard"
    if hard:
        end = ca.Function("terminal_set", [x], [ca.vertcat(hip_angle - math.pi / 2, knee_angle, hip_rate)], ["x"], ["residual"])
        terminal = BoundarySet(end, "hip_angle = pi/2, knee_angle = 0, hip_rate = 0", free=("knee_rate",))
    else:
        phi += P["terminal.soft_weight"] / 2 * (ca.cos(hip_angle) ** 2 + ca.sin(knee_angle) ** 2 + hip_rate**2)
        terminal = BoundarySet(ca.Function("terminal_set", [x], [ca.DM.zeros(0, 1)], ["x"], ["residual"]), "free (soft end cost)")

    b = cfg["bounds"]
    state_bounds = Box([b["hip_angle"][0], b["knee_angle"][0], -np.inf, -np.inf], [b["hip_angle"][1], b["knee_angle"][1], np.inf, np.inf])
    control_bounds = Box([b["hip_torque"][0], b["knee_torque"][0]], [b["hip_torque"][1], b["knee_torque"][1]])
    path = []
    rate_lo, rate_hi = cfg["path"]["hip_rate"]
    if math.isfinite(rate_lo) or math.isfinite(rate_hi):
        rate = ca.Function("hip_rate", [x], [hip_rate], ["x"], ["c"])
        path.append(PathConstraint(rate, Box([rate_lo], [rate_hi]), ("hip_rate",)))

    return leg_kick_problem(model, cfg, x, P, running, running_p, phi, np.zeros(model.nx), terminal,
                            state_bounds, control_bounds, planar_guess(model, cfg["guess"]), path_constraints=path,
                            fixed_end={"hip_angle": math.pi / 2, "knee_angle": 0.0} if hard else {})


def leg_kick_problem(model, cfg, x, P, running, running_p, phi, start, terminal, state_bounds, control_bounds,
                     guess, fixed_end, **extra) -> OptimalControlProblem:
    """What both kicks' problems share: start at rest, free t1, the parameters, the outputs.
    ``fixed_end``: the joint angles a hard end fixes (none for a soft end)."""
    b = cfg["bounds"]
    within_bounds(b, "start", {n: v for n, v in zip(model.state_names, start) if n in b})
    within_bounds(b, "end", fixed_end)
    terminal_cost, terminal_cost_p = P.function("terminal_cost", [x], phi, ["x"], ["phi"])
    return OptimalControlProblem(
        name=model.name,
        dynamics=model.dynamics,
        running_cost=running,
        terminal_cost=terminal_cost,
        initial=BoundarySet.point(start, model.state_names),
        terminal=terminal,
        state_names=model.state_names,
        control_names=model.control_names,
        final_time=Box([b["final_time"][0]], [b["final_time"][1]]),
        state_bounds=state_bounds,
        control_bounds=control_bounds,
        guess=guess,
        terminal_constraints=knee_rate_at_the_end(model, x, cfg),
        outputs=model_outputs(model),
        parameters=P,
        parametric={"running_cost": running_p, "terminal_cost": terminal_cost_p},
        **extra,
    )


def within_bounds(bounds: dict, where: str, fixed: dict[str, float]):
    """Bounds that exclude a point the kick must pass through (the rest start, a hard end) make
    it infeasible whatever the solver does: refused in one line, before anything is built."""
    for name, value in fixed.items():
        lo, hi = bounds[name]
        if not lo <= value <= hi:
            raise ConfigError(f"bounds.{name} = [{lo:g}, {hi:g}] excludes the {where} {name} = {value:g}")


def knee_rate_at_the_end(model, x, cfg) -> list[PathConstraint]:
    """β ≤ 0 up to t1 with β(t1) = 0 forces the knee rate n(t1) ≥ 0.

    Bounds at nodes alone do not see this: without it the last collocation polynomial dips into
    hyperextension and the cost converges slowly from below as N grows (docs/direct.md).
    """
    if cfg["terminal"]["mode"] != "hard" or cfg["bounds"]["knee_angle"][1] != 0.0:
        return []
    knee_rate = ca.Function("knee_rate", [x], [model.velocities(x)[-1]], ["x"], ["c"])
    return [PathConstraint(knee_rate, Box([0.0], [np.inf]), ("knee_rate",))]


def model_outputs(model) -> dict[str, ca.Function]:
    """Reported along the trajectory: energy, body velocities, world positions of knee and foot."""
    x = ca.SX.sym("x", model.nx)
    knee, foot = model.world_points(x[: model.nq])
    return {
        "hamiltonian": model.hamiltonian,
        "velocities": model.velocities,
        "knee_position": ca.Function("knee_position", [x], [knee], ["x"], ["p"]),
        "foot_position": ca.Function("foot_position", [x], [foot], ["x"], ["p"]),
    }


def planar_guess(model: PlanarFrontKick, g: dict, samples: int = 101) -> InitialGuess:
    """Three families of starts: a smooth lift with the knee flexing, a straight line, rest."""
    s = np.linspace(0.0, 1.0, samples)
    t1 = g["final_time"]
    if g["kind"] == "rest":
        q, qdot = np.zeros((samples, 2)), np.zeros((samples, 2))
    elif g["kind"] == "linear":
        q = np.column_stack([math.pi / 2 * s, np.zeros(samples)])
        qdot = np.column_stack([np.full(samples, math.pi / 2 / t1), np.zeros(samples)])
    else:
        smooth = s**2 * (3 - 2 * s)
        q = np.column_stack([math.pi / 2 * smooth, -g["knee_flexion"] * np.sin(math.pi * s) ** 2])
        qdot = np.column_stack([math.pi / 2 * 6 * s * (1 - s), -g["knee_flexion"] * math.pi * np.sin(2 * math.pi * s)]) / t1
    momenta = np.asarray(model.momenta(q.T, qdot.T)).T
    return InitialGuess(s, np.hstack([q, momenta]), s, np.zeros((samples, model.nu)), t1)
