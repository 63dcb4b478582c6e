"""The athlete's leg and strength from config (docs/model.md §7): segments, joint directions, limits.

Each joint component of the torque is a pair of directions (positive, negative), each with its
own isometric limit T0 = c M g H and linear torque-velocity decline to zero at ω_max (Anderson
et al. 2007). For a direction with sign s (τ_s = s τ, ω_s = s ω, ω the matching joint speed):

* isometric: ``τ_s ≤ T0``: a plain control bound (the box ``-T0⁻ ≤ τ ≤ T0⁺``), enforced exactly;
* torque-velocity: ``τ_s / T0 + ω_s / ω_max ≤ 1``: a mixed state-control path constraint,
  dimensionless (divided by T0) so that every row has the same scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..schema import ConfigError
from ..models import PlanarFrontKick, RoundhouseKick, SegmentParameters
from ..models.anthropometry import STRENGTH, JointLimit, athlete_leg, isometric_torque
from ..problem import Box, PathConstraint
from ..spec import as_spec
from ._family import shared_model


@dataclass(frozen=True)
class Joint:
    """One torque component: its control and velocity index, its two directions' names."""

    name: str
    control: int
    velocity: int
    positive: str
    negative: str


#: Planar: γ (hip, + flexion) and μ (knee, + extension) with the joint rates α̇, β̇ (docs/model.md §7).
PLANAR_JOINTS = (Joint("hip", 0, 0, "hip_flexion", "hip_extension"),
                 Joint("knee", 1, 1, "knee_extension", "knee_flexion"))
#: Roundhouse: hip torque in the thigh frame, about e1 abduction (+), e2 flexion (+), e3 internal
#: rotation (+), each with the matching body angular velocity component (docs/model.md §7); the knee as planar.
ROUNDHOUSE_JOINTS = (Joint("hip_e1", 0, 0, "hip_abduction", "hip_adduction"),
                     Joint("hip_e2", 1, 1, "hip_flexion", "hip_extension"),
                     Joint("hip_e3", 2, 2, "hip_internal_rotation", "hip_external_rotation"),
                     Joint("knee", 3, 3, "knee_extension", "knee_flexion"))


def joints_of(problem_name: str) -> tuple[Joint, ...]:
    return PLANAR_JOINTS if problem_name == "athlete_front_kick" else ROUNDHOUSE_JOINTS


def segment_parameters(cfg: dict) -> SegmentParameters:
    a = as_spec(cfg).athlete
    overrides = {name: {k: a[f"{name}_{k}"] for k in ("length", "mass", "com_fraction", "radii") if a[f"{name}_{k}"]}
                 for name in ("thigh", "shank", "foot")}
    try:
        thigh, distal = athlete_leg(a["sex"], a["mass"], a["stature"], overrides)
    except ValueError as exc:
        raise ConfigError(f"[athlete] segments: {exc}") from None
    return SegmentParameters(thigh, distal, a["g"])


@shared_model("athlete")
def build_model(cfg: dict):
    cls = PlanarFrontKick if as_spec(cfg).problem == "athlete_front_kick" else RoundhouseKick
    model = cls(segment_parameters(cfg), "joint")
    model.name = as_spec(cfg).problem
    return model


def strength_limits(cfg: dict) -> dict[str, JointLimit]:
    """Per joint direction: T0 from c (config, or docs/model.md §7's for the sex) and ω_max; the switches."""
    a, s = as_spec(cfg).athlete, as_spec(cfg).strength
    column = 0 if a["sex"] == "male" else 1
    out = {}
    for name, row in STRENGTH.items():
        c = s[f"{name}_c"] or row[column]
        # Anderson's T0 = c M g H is a measured strength with g = 9.81: not changed by athlete.g.
        out[name] = JointLimit(isometric_torque(c, a["mass"], a["stature"]), s[f"{name}_omega_max"],
                               s["isometric"], s["velocity"])
    return out


def torque_box(joints, limits, nu: int) -> Box:
    """The isometric limits as control bounds (infinite where switched off)."""
    lower, upper = np.full(nu, -np.inf), np.full(nu, np.inf)
    for j in joints:
        if limits[j.positive].isometric:
            upper[j.control] = limits[j.positive].T0
        if limits[j.negative].isometric:
            lower[j.control] = -limits[j.negative].T0
    return Box(lower, upper)


def velocity_terms(joints, limits, x, u, velocity):
    """``(names, τ_s/T0 + ω_s/ω_max)`` of every direction (the torque-velocity rows, ≤ 1)."""
    names, rows = [], []
    for j in joints:
        for sign, direction in ((1.0, j.positive), (-1.0, j.negative)):
            lim = limits[direction]
            names.append(direction)
            rows.append(sign * u[j.control] / lim.T0 + sign * velocity[j.velocity] / lim.omega_max)
    return names, rows


def torque_velocity_constraint(model, joints, limits) -> list[PathConstraint]:
    """``τ_s / T0 + ω_s / ω_max ≤ 1`` per direction, where switched on."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    names, rows = velocity_terms(joints, limits, x, u, model.velocities(x))
    kept = [(n, r) for n, r in zip(names, rows) if limits[n].velocity]
    if not kept:
        return []
    fn = ca.Function("torque_velocity", [x, u], [ca.vertcat(*[r for _, r in kept])], ["x", "u"], ["c"])
    return [PathConstraint(fn, Box(np.full(len(kept), -np.inf), np.ones(len(kept))), ("torque_velocity",))]


def limit_use(joints, limits, state, control, velocities) -> dict[str, float]:
    """Per direction, the peak over the samples of ``max(0, τ_s/T0, τ_s/T0 + ω_s/ω_max)``: the
    fraction of the limit envelope used (1 = on the limit, 0 = never pushed toward it), with the
    switched-on limits."""
    out = {}
    for j in joints:
        for sign, direction in ((1.0, j.positive), (-1.0, j.negative)):
            lim = limits[direction]
            tau = sign * np.asarray(control)[:, j.control] / lim.T0
            terms = [tau] if lim.isometric or not lim.velocity else []
            if lim.velocity:
                terms.append(tau + sign * np.asarray(velocities)[:, j.velocity] / lim.omega_max)
            # At least 0: a direction whose torque only ever pushed the other way (the front kick's hip
            # extension: flexing throughout) used none of its limit; the rows alone read negative there.
            out[direction] = max(0.0, float(np.max(np.maximum.reduce(terms))))
    return out


def effort_scales(joints, limits) -> np.ndarray:
    """T0 of each component's positive direction (docs/model.md §7's effort normalisation)."""
    return np.array([limits[j.positive].T0 for j in sorted(joints, key=lambda j: j.control)])


def torque_envelope(joints, limits, velocity, nu: int):
    """Per control, the lowest and highest torque the limits allow at the joint speeds ``velocity``
    (CasADi expressions): ``hi = T0⁺ min(1, 1 − ω/ω_max⁺)``, ``lo = −T0⁻ min(1, 1 + ω/ω_max⁻)``,
    each term where its limit is switched on. Both kinds off in a direction: no envelope (None)."""
    lo, hi = [None] * nu, [None] * nu
    for j in joints:
        w = velocity[j.velocity]
        for sign, direction, out in ((1.0, j.positive, hi), (-1.0, j.negative, lo)):
            lim = limits[direction]
            terms = ([1.0] if lim.isometric else []) + ([1 - sign * w / lim.omega_max] if lim.velocity else [])
            if not terms:
                return None
            cap = terms[0] if len(terms) == 1 else _soft_min(terms[0], terms[1])
            out[j.control] = sign * lim.T0 * cap
    return ca.vertcat(*lo), ca.vertcat(*hi)


KINK_WIDTH = 1e-2


def _soft_min(a, b):
    return (a + b - ca.sqrt((a - b) ** 2 + KINK_WIDTH ** 2)) / 2


def activation_torque(model, joints, limits) -> ca.Function | None:
    """``τ(x, a) = lo(ω) + (a + 1)/2 (hi(ω) − lo(ω))``, a ∈ [−1, 1] per component: every torque an
    activation reaches is inside the strength limits at every instant (the limits hold by
    construction, not at enforcement points), so the activations can be piecewise constant while
    the torque rides the torque-velocity line between the points (docs/athlete.md "Converged")."""
    x, a = ca.SX.sym("x", model.nx), ca.SX.sym("a", model.nu)
    envelope = torque_envelope(joints, limits, model.velocities(x), model.nu)
    if envelope is None:
        return None
    lo, hi = envelope
    return ca.Function("torque", [x, a], [lo + (a + 1) / 2 * (hi - lo)], ["x", "a"], ["tau"])


def zero_torque_activations(model, cfg, guess):
    """``guess`` (zero torques) with the activations that give zero torque at its states, where
    ``strength.formulation = "activation"`` (a = 0 is the envelope's middle, not zero torque)."""
    zero = type(guess)(guess.s, guess.state, guess.s_control, np.zeros_like(np.asarray(guess.control, float)), guess.final_time)
    return torque_activations(model, cfg, zero)


def torque_activations(model, cfg, guess):
    """``guess`` with torque controls (N m: a result of the torque formulation) as the activations
    that give those torques at its states, clipped to [-1, 1] (a torque outside the envelope there
    becomes the envelope's), where ``strength.formulation = "activation"``."""
    if as_spec(cfg).strength["formulation"] != "activation":
        return guess
    x, tau = ca.SX.sym("x", model.nx), ca.SX.sym("tau", model.nu)
    lo, hi = torque_envelope(joints_of(as_spec(cfg).problem), strength_limits(cfg), model.velocities(x), model.nu)
    fn = ca.Function("activation_of_torque", [x, tau], [2 * (tau - lo) / (hi - lo) - 1])
    states = np.column_stack([np.interp(guess.s_control, guess.s, c) for c in np.asarray(guess.state).T])
    torques = np.asarray(guess.control, float)
    a = np.clip(np.asarray(fn.map(len(states))(states.T, torques.T)).T, -1.0, 1.0)
    return type(guess)(guess.s, guess.state, guess.s_control, a, guess.final_time)


def _rest_width(joints, limits, nu):
    width = np.ones(nu)
    for j in joints:
        width[j.control] = limits[j.positive].T0 + limits[j.negative].T0
    return width


def envelope_open(model, joints, limits) -> list[PathConstraint]:
    """``hi(ω) − lo(ω) ≥ 0`` per component (activation formulation): beyond that speed no torque
    satisfies both directions' limits (the torque formulation is infeasible there), and the
    activation map would put the torque outside both."""
    x = ca.SX.sym("x", model.nx)
    envelope = torque_envelope(joints, limits, model.velocities(x), model.nu)
    if envelope is None:
        return []
    lo, hi = envelope
    # in units of the open envelope at rest (dimensionless, 1 there) as the other rows are
    fn = ca.Function("envelope_open", [x], [(hi - lo) / ca.DM(_rest_width(joints, limits, model.nu))], ["x"], ["c"])
    return [PathConstraint(fn, Box(np.zeros(model.nu), np.full(model.nu, np.inf)), ("envelope_open",))]
