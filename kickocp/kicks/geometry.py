"""What a kick looks like, written into its result at solve time (summary.json ``geometry``).

A family builds this block from its model when it builds its problem
(:attr:`kickocp.problem.OptimalControlProblem.geometry`), so the views and the export read a
result alone: they never rebuild the mechanics from the saved config, nor sniff state names or
config sections to learn which kick it is. Plain numbers only (the JSON Schema
kickocp/result.schema.json describes the block).

Frames: the world has e3 up and the hip at the origin; each segment's body frame has its origin
at the joint it turns about and the segment hanging along -e3 at the identity rotor; the knee
hinge is the thigh's e2.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..models.segments import leg_segments
from ..spec import as_spec

FRAMES = {
    "world": "e3 up, the hip at the origin",
    "body": "origin at the joint the segment turns about, the segment along -e3 at the identity rotor; "
            "the knee hinge is e2",
}


def _units(si: bool) -> dict[str, str]:
    if si:
        return {"angle": "rad", "rotor": "1", "momentum": "kg m^2/s", "rate": "rad/s", "torque": "N m",
                "length": "m", "mass": "kg", "time": "s"}
    unit = "thesis units"  # unit-free: g = 0.98, unit lengths and masses (docs/model.md)
    return {"angle": "rad", "rotor": "1", "momentum": unit, "rate": "rad/" + unit, "torque": unit,
            "length": unit, "mass": unit, "time": unit}


def _unit_of(name: str, units: dict) -> str:
    if "momentum" in name:
        return units["momentum"]
    if "torque" in name:
        return units["torque"]
    if name.endswith("_angle"):
        return units["angle"]
    return units["rotor"]  # a quaternion component


def _joints(model) -> list[dict]:
    """One joint per group factor: an SO(2) angle (1 coordinate) or an SO(3) rotor (4)."""
    out, start = [], 0
    for name, axes in zip(("hip", "knee"), model.algebra_axes):
        kind = "angle" if axes.shape[1] == 1 else "rotor"
        size = 1 if kind == "angle" else 4
        out.append({"name": name, "kind": kind, "start": start, "size": size})
        start += size
    return out


def world_points_at(model, q) -> tuple[list[float], list[float]]:
    """Knee and foot (world) of ``model`` at the configuration ``q``, evaluated by the model itself."""
    knee, foot = model.world_points(ca.DM(np.asarray(q, float)))
    return [float(v) for v in np.asarray(ca.DM(knee)).ravel()], [float(v) for v in np.asarray(ca.DM(foot)).ravel()]


def control_force_matrix(model) -> np.ndarray:
    """``A`` with the generalized forces ``F = A u`` of the torques ``u``: linear in u and the same
    at every state for both torque conventions (checked at a state away from rest)."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    jac = ca.Function("A", [x], [ca.jacobian(model.generalized_force(x[: model.nq], u), u)])
    A = np.asarray(jac(np.zeros(model.nx)), float)
    probe = np.linspace(0.2, 0.9, model.nx)
    if not np.allclose(np.asarray(jac(probe), float), A, rtol=0, atol=1e-14):
        raise ValueError(f"{model.name}: its generalized forces depend on the state: no constant control_force")
    return A


def leg_geometry(model, *, si: bool, control_bounds=None, strike_configuration=None, strike_point=None,
                 torque_convention: str | None = None, foot: tuple[float, float] | None = None,
                 limits: list[dict] | None = None, strike_direction=None) -> dict:
    """The ``geometry`` block of a two-segment leg ``model``.

    ``control_bounds``: the problem's torque box (a :class:`~kickocp.problem.Box`; the export's
    actuator ranges). ``strike_configuration``: where the kick ends (its strike point is the foot there, by the
    model's own kinematics), or ``strike_point`` given directly (a toe target). ``foot``: the
    pointed foot drawn at the distal end, (length, side); ``limits``: the strength limits per torque
    component (the athlete kicks); ``strike_direction``: the direction the toe's speed is scored along.
    """
    units = _units(si)
    segments = leg_segments(model.params)
    if strike_point is None and strike_configuration is not None:
        strike_point = world_points_at(model, strike_configuration)[1]
    planar = all(axes.shape[1] == 1 for axes in model.algebra_axes)
    return {
        "kind": "planar" if planar else "spatial",
        "frames": dict(FRAMES),
        "units": units,
        "gravity": float(model.params.g),
        "segments": [{"name": s.name, "length": s.length, "mass": s.mass, "com": [float(c) for c in s.com],
                      "inertia": [float(i) for i in s.inertia], "radius": s.radius} for s in segments],
        "joints": _joints(model),
        "states": [{"name": n, "unit": _unit_of(n, units)} for n in model.state_names],
        "controls": [{"name": n, "unit": units["torque"]} for n in model.control_names],
        "control_bounds": None if control_bounds is None else {"lower": [float(v) for v in control_bounds.lower],
                                                               "upper": [float(v) for v in control_bounds.upper]},
        # F = A u: the generalized forces (conjugate to the body velocities) of the torques
        "control_force": control_force_matrix(model).tolist(),
        "strike_point": None if strike_point is None else [float(v) for v in strike_point],
        "torque_convention": torque_convention,
        "foot": None if foot is None else {"length": float(foot[0]), "side": float(foot[1])},
        "limits": limits,
        "strike_direction": None if strike_direction is None else [float(v) for v in strike_direction],
    }


def athlete_geometry(spec, model, joints, limits, control_bounds) -> dict:
    """An athlete kick's block: SI units, the toe target, the pointed foot (de Leva's foot length
    along the limb, a square section of side s with the foot's axial inertia, ``I3 = m s²/6``;
    the limbs' radii are sized the same way, ``I3 = m r²/2``), and the strength limits."""
    from ..models.anthropometry import de_leva_segment

    a, k = as_spec(spec).athlete, as_spec(spec).kick
    overrides = {key: a[f"foot_{key}"] for key in ("length", "mass", "com_fraction", "radii") if a.get(f"foot_{key}")}
    foot = de_leva_segment(a.sex, "foot", a.stature, a.mass, overrides)
    direction = np.asarray(k.strike_direction, float) if k.strike_direction else None

    def limit(name):
        lim = limits[name]
        return {"name": name, "T0": float(lim.T0), "omega_max": float(lim.omega_max), "isometric": bool(lim.isometric),
                "velocity": bool(lim.velocity)}

    return leg_geometry(model, si=True, control_bounds=control_bounds, strike_point=list(k.target),
                        foot=(float(foot.length), float(np.sqrt(6 * foot.inertia[2] / foot.mass))),
                        limits=[{"name": j.name, "control": j.control, "velocity": j.velocity, "positive": limit(j.positive),
                                 "negative": limit(j.negative)} for j in joints],
                        strike_direction=None if direction is None else direction / np.linalg.norm(direction))
