"""What the leg kicks share: their config sections, leg parameters, costs, bounds, outputs.

A kick family (:mod:`.planar`, :mod:`.roundhouse`) builds its problem from these and adds its own
end set, state bounds and guess; its config sections are these plus its own keys.
"""

from __future__ import annotations

import weakref

import casadi as ca
import numpy as np

from ..models import LegParameters
from ..problem import BoundarySet, Box, OptimalControlProblem, Parameters, PathConstraint
from ..schema import INF, PI, ConfigError, Key, non_negative, one_of, ordered, positive, positive_lower
from ..spec import RunSpec, as_section, as_spec


def _leg_scale(v):
    # Far outside, the inertias (m l^2, m r^2) under- or overflow: no leg to solve for.
    return positive(v) or (None if 1e-6 <= v <= 1e6 else "must be from 1e-06 to 1e+06 (a leg in consistent units)")


# The config sections every leg kick has (a family adds its own keys and sections).
MODEL = {
    "l1": Key("float", 1.0, _leg_scale, "thigh length"),
    "l2": Key("float", 0.5, _leg_scale, "knee to shank centre of mass (half the shank)"),
    "m1": Key("float", 1.0, _leg_scale, "thigh mass"),
    "m2": Key("float", 1.0, _leg_scale, "shank mass"),
    "g": Key("float", 0.98, non_negative, "gravity"),
    "radius": Key("float", 0.2, _leg_scale, "limb radius for the axial inertias (docs/model.md §3)"),
    "torque_convention": Key("str", "joint", one_of("joint", "thesis")),
}
COST = {
    "a": Key("float", 1.0, non_negative, "hip effort weight"),
    "b": Key("float", 0.5, non_negative, "knee effort weight"),
    "power_weight": Key("float", 0.0, non_negative, "w: terminal reward -w/2 nu(t1)^2"),
}
TERMINAL = {
    "mode": Key("str", "hard", one_of("hard", "soft")),
    "soft_weight": Key("float", 100.0, positive, "d: soft end cost d/2 (cos^2 a + sin^2 b + e^2)"),
}
FINAL_TIME = {"final_time": Key("range", [0.1, 20.0], positive_lower)}
JOINT_BOUNDS = {
    "knee_angle": Key("range", [-PI, 0.0], ordered),
    "hip_torque": Key("range", [-INF, INF], ordered),
    "knee_torque": Key("range", [-INF, INF], ordered),
}
GUESS = {
    "kind": Key("str", "smooth", one_of("smooth", "linear", "rest")),
    "final_time": Key("float", 2.0, positive),
    "knee_flexion": Key("float", 1.0, None, "peak knee flexion of the smooth guess (rad)"),
}


def leg_parameters(cfg: RunSpec) -> LegParameters:
    m = as_spec(cfg).model
    return LegParameters(l1=m.l1, l2=m.l2, m1=m.m1, m2=m.m2, g=m.g, radius=m.radius)


def cost_parameters(cfg: RunSpec, targets: dict | None = None) -> Parameters:
    """The weights (and a kick's ``targets``) a re-solve may change without rebuilding (config keys)."""
    cfg = as_spec(cfg)
    return Parameters({"cost.a": cfg.cost.a, "cost.b": cfg.cost.b,
                       "cost.power_weight": cfg.cost.power_weight, "terminal.soft_weight": cfg.terminal.soft_weight,
                       **(targets or {})})


def effort_cost(P: Parameters, hip_torque, knee_torque):
    """The running cost of thesis 2.2.1: ``1 + a/2 |γ|² + b/2 μ²``."""
    return 1 + P["cost.a"] / 2 * ca.sumsqr(hip_torque) + P["cost.b"] / 2 * knee_torque**2


def leg_kick_problem(model, cfg, x, P, running, running_p, phi, start, terminal, state_bounds, control_bounds,
                     guess, fixed_end, **extra) -> OptimalControlProblem:
    """What both kicks' problems share: start at rest, free t1, the parameters, the outputs.
    ``fixed_end``: the joint angles a hard end fixes (none for a soft end)."""
    cfg = as_spec(cfg)
    b = cfg.bounds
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
        final_time=Box([b.final_time[0]], [b.final_time[1]]),
        state_bounds=state_bounds,
        control_bounds=control_bounds,
        guess=guess,
        terminal_constraints=knee_rate_at_the_end(model, x, cfg),
        outputs=model_outputs(model),
        parameters=P,
        parametric={"running_cost": running_p, "terminal_cost": terminal_cost_p},
        **extra,
    )


def within_bounds(bounds, where: str, fixed: dict[str, float]):
    """Bounds that exclude a point the kick must pass through (the rest start, a hard end) make
    it infeasible whatever the solver does: refused in one line, before anything is built.
    ``bounds``: the spec's bounds section."""
    bounds = as_section("bounds", bounds)
    for name, value in fixed.items():
        lo, hi = getattr(bounds, name)
        if not lo <= value <= hi:
            raise ConfigError(f"bounds.{name} = [{lo:g}, {hi:g}] excludes the {where} {name} = {value:g}")


def knee_rate_at_the_end(model, x, cfg) -> list[PathConstraint]:
    """β ≤ 0 up to t1 with β(t1) = 0 forces the knee rate n(t1) ≥ 0.

    Bounds at nodes alone do not see this: without it the last collocation polynomial dips into
    hyperextension and the cost converges slowly from below as N grows (docs/direct.md).
    """
    cfg = as_spec(cfg)
    if cfg.terminal.mode != "hard" or cfg.bounds.knee_angle[1] != 0.0:
        return []
    knee_rate = ca.Function("knee_rate", [x], [model.velocities(x)[-1]], ["x"], ["c"])
    return [PathConstraint(knee_rate, Box([0.0], [np.inf]), ("knee_rate",))]


def model_outputs(model) -> dict[str, ca.Function]:
    """Reported along the trajectory: energy, body velocities, world positions of knee and foot
    (a new dict of functions derived once per model: a problem and its result's replay share them)."""
    if model not in _OUTPUTS:
        x = ca.SX.sym("x", model.nx)
        knee, foot = model.world_points(x[: model.nq])
        _OUTPUTS[model] = {
            "hamiltonian": model.hamiltonian,
            "velocities": model.velocities,
            "knee_position": ca.Function("knee_position", [x], [knee], ["x"], ["p"]),
            "foot_position": ca.Function("foot_position", [x], [foot], ["x"], ["p"]),
        }
    return dict(_OUTPUTS[model])  # a problem adds its own outputs to it


_OUTPUTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
