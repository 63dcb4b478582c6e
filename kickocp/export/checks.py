"""OpenSim's own mechanics on an exported kick, against kickocp's (docs/opensim.md).

Each check asks OpenSim (in its own process) and compares with kickocp's numbers:
:func:`model_agreement` the kinematics, mass properties and speed convention at given states,
:func:`inverse_dynamics_agreement` OpenSim's InverseDynamicsTool on the exported motion against
the exported torques, :func:`forward_agreement` OpenSim's Manager driven by the exported
controls against kickocp's final state.
"""

from __future__ import annotations

import math
import tempfile

import casadi as ca
import numpy as np

from .. import lie
from ..integrators import make_stepper
from ..kicks.library import model_outputs
from ..models import HamiltonianModel
from ..simulate import ReplayedTorque, simulate
from .coordinates import GROUND_FROM_WORLD, CoordinateMap
from .opensim import Export, run_worker


def _world(model: HamiltonianModel, point) -> np.ndarray:
    """A Leg point in world coordinates (the planar Leg works in the plane's (h, z) = (-x, z))."""
    p = np.asarray(point, float).ravel()
    return np.array([-p[0], 0.0, p[1]]) if model.plane_leg else p


def kickocp_mass_properties(model: HamiltonianModel, q) -> tuple[float, np.ndarray]:
    """Total mass and centre of mass (world) of the leg at configuration ``q``, from kickocp's Leg."""
    w, p = model.rotors(q), model.params
    com = (p.m1 * _world(model, model.leg.thigh_com(w[0])) + p.m2 * _world(model, model.leg.shank_com(*w))) / (p.m1 + p.m2)
    return p.m1 + p.m2, com


def model_agreement(export: Export, states) -> dict:
    """Largest differences between OpenSim and kickocp at ``states`` (kickocp states, rows)."""
    cmap = export.model_map
    model = cmap.model
    states = np.atleast_2d(states)
    coords, speeds = cmap.to_opensim(states)
    got = run_worker("inspect", model=str(export.files["model"]), coordinates=coords.tolist(), speeds=speeds.tolist())
    C = GROUND_FROM_WORLD
    out = {"knee": 0.0, "toe": 0.0, "total_mass": 0.0, "com": 0.0, "mass_matrix": 0.0, "thigh_rotation": 0.0,
           "thigh_angular_velocity": 0.0, "round_trip": 0.0}
    back = cmap.from_opensim(coords, speeds, near=states)
    out["round_trip"] = float(np.max(np.abs(back - states)))
    velocities = np.asarray(model.velocities.map(len(states))(states.T)).T
    outputs = model_outputs(model)
    knees, toes = (np.asarray(outputs[name].map(len(states))(states.T)).T for name in ("knee_position", "foot_position"))
    for k, x in enumerate(states):
        q, knee, toe = x[: model.nq], knees[k], toes[k]
        out["knee"] = max(out["knee"], np.max(np.abs(np.array(got["markers"]["knee"][k]) - C @ knee)))
        out["toe"] = max(out["toe"], np.max(np.abs(np.array(got["markers"]["toe"][k]) - C @ toe)))
        mass, com = kickocp_mass_properties(model, q)
        out["total_mass"] = max(out["total_mass"], abs(got["total_mass"][k] - mass))
        out["com"] = max(out["com"], np.max(np.abs(np.array(got["com"][k]) - C @ com)))
        P = cmap.speed_matrix(q)
        G = np.asarray(model.metric(q), float)
        out["mass_matrix"] = max(out["mass_matrix"], np.max(np.abs(np.array(got["mass_matrix"][k]) - P.T @ G @ P)))
        # The thigh's orientation and angular velocity: kickocp's rotor and body rate, seen in ground.
        w = model.rotors(q)[0]
        if model.plane_leg:  # the plane's (h, z) directions are world -e1 and e3; e2 is the hinge
            h, z = (np.asarray(lie.crotate(w, ca.DM(d)), float).ravel() for d in ([1.0, 0.0], [0.0, 1.0]))
            R = np.column_stack([_world(model, h) * -1, [0.0, 1.0, 0.0], _world(model, z)])
        else:
            R = np.asarray(lie.rotation_matrix(w), float)
        out["thigh_rotation"] = max(out["thigh_rotation"], np.max(np.abs(np.array(got["rotation"]["thigh"][k]) - C @ R)))
        e = np.array([0.0, velocities[k][0], 0.0]) if model.plane_leg else velocities[k][:3]
        out["thigh_angular_velocity"] = max(out["thigh_angular_velocity"],
                                            np.max(np.abs(np.array(got["omega"]["thigh"][k]) - C @ R @ e)))
    out["coordinate_names"] = got["coordinate_names"]
    out["markers"] = {name: np.array(path) @ C for name, path in got["markers"].items()}  # back to kickocp's world
    return out


def interpolation_error(export: Export) -> dict:
    """kickocp's own prediction of what replaying the samples costs: its torques, piecewise
    linear between the exported samples, integrated accurately (Gauss–Legendre 6 on the samples'
    grid), against the motion's final state. OpenSim interpolates the generalized forces
    instead, the same quantity on a pin hip and of the same second order on a rotor hip."""
    motion, model = export.motion, export.model_map.model
    torque = ReplayedTorque.from_samples(motion.t, motion.control)
    sim = simulate(model, motion.state[0], torque, float(motion.t[-1]), float(motion.t[1] - motion.t[0]), "gauss6")
    return {"state": sim.state[-1], "state_error": float(np.max(np.abs(sim.state[-1] - motion.state[-1])))}


def body_forces(cmap: CoordinateMap, q, forces):
    """kickocp's generalized forces (conjugate to the body velocities) for the forces ``forces``
    conjugate to OpenSim's speeds at configuration ``q`` (CasADi): the inverse of
    :meth:`~.coordinates.CoordinateMap.forces_of`, ``f = P⁻ᵀ F`` with ``v = P u``. An SO(3) factor:
    ball ``Rᵀ F``; gimbal ``J⁻ᵀ F``, J's columns ``Rᵀ e1``, ``R_z(c)ᵀ e2 = (sin c, cos c, 0)`` and ``e3``
    (cos b sin c = −R[0,1], cos b cos c = R[0,0])."""
    out, start = [], 0
    for block, kind in zip(cmap.blocks, cmap.kinds):
        if block.kind == "angle":
            out.append(forces[start])
            start += 1
            continue
        R, F = lie.rotation_matrix(q[block.slice]), forces[start : start + 3]
        if kind == "ball":
            out.append(ca.mtimes(R.T, F))
        else:
            cos_b = ca.sqrt(R[0, 0] ** 2 + R[0, 1] ** 2)
            J = ca.horzcat(R[0, :].T, ca.vertcat(-R[0, 1] / cos_b, R[0, 0] / cos_b, 0), ca.DM([0, 0, 1]))
            out.append(ca.solve(J.T, F))
        start += 3
    return ca.vertcat(*out)


def opensim_interpolation_error(export: Export) -> dict:
    """The prediction of what OpenSim's replay costs: the exported generalized forces (its
    actuators' controls) piecewise linear between the samples, as OpenSim's PrescribedController
    interpolates them, mapped to kickocp's torques at the current state (:func:`body_forces`;
    on a rotor hip ``J(q)ᵀ τ`` linear is not ``τ`` linear, and the two interpolants differ at
    second order), kickocp's model integrated by Gauss–Legendre 6 on the samples' grid, against
    the motion's final state. On pin joints the map is constant and this is
    :func:`interpolation_error`."""
    motion, cmap = export.motion, export.model_map
    model = cmap.model
    forces, t, nv = np.asarray(export.forces, float), motion.t, export.forces.shape[1]
    z, now, p = ca.SX.sym("z", model.nx + 1), ca.SX.sym("t"), ca.SX.sym("p", 2 + 2 * nv)
    x, u = z[: model.nx], ca.SX.sym("u", model.nu)
    q = x[: model.nq]
    s = (now - p[0]) / p[1]
    f = body_forces(cmap, q, (1 - s) * p[2 : 2 + nv] + s * p[2 + nv :])
    # the torque convention is linear in the torques: f = A(q) u + f0(q)
    force = model.generalized_force(q, u)
    A = ca.jacobian(force, u)
    torque = ca.solve(A, f - ca.substitute(force, u, ca.DM.zeros(model.nu)))
    rhs = ca.Function("rhs", [z, now, p], [ca.vertcat(model.dynamics(x, torque), model.power(x, torque))])
    stepper = make_stepper("gauss6", rhs)
    state = np.append(motion.state[0], 0.0)
    for k in range(len(t) - 1):
        h = float(t[k + 1] - t[k])
        state = stepper.segment(state, float(t[k]), h, 1, np.concatenate([[t[k], h], forces[k], forces[k + 1]]))[-1]
    state = state[: model.nx]
    return {"state": state, "state_error": float(np.max(np.abs(state - motion.state[-1])))}


def inverse_dynamics_agreement(export: Export, skip: int = 10) -> dict:
    """OpenSim's inverse dynamics of the exported motion against the exported generalized forces,
    ``skip`` samples left out at each end (the splines' end effects)."""
    t = export.motion.t
    with tempfile.TemporaryDirectory() as out_dir:
        got = run_worker("inverse_dynamics", model=str(export.files["model"]), kinematics=str(export.files["kinematics"]),
                         start=float(t[0]), end=float(t[-1]), out_dir=out_dir)
    names = export.coordinate_map.coordinate_names
    columns = [got["labels"].index(f"{n}_moment") for n in names]
    forces = np.array(got["forces"])[:, columns]
    times = np.array(got["t"])
    index = np.clip(np.searchsorted(t, times), 1, len(t) - 1)  # OpenSim may drop an end sample
    index = np.where(np.abs(t[index - 1] - times) < np.abs(t[index] - times), index - 1, index)
    if np.max(np.abs(t[index] - times)) > 1e-3 * (t[1] - t[0]):  # OpenSim writes 8 digits
        raise RuntimeError("OpenSim's inverse dynamics is not on the exported grid")
    inner = (index >= skip) & (index < len(t) - skip)
    error = forces[inner] - export.forces[index[inner]]
    peak = float(np.max(np.abs(export.forces)))
    rms = np.sqrt(np.mean(error**2, axis=0))
    return {"rms_error": rms.tolist(), "max_error": np.max(np.abs(error), axis=0).tolist(), "peak": peak,
            "relative_rms": float(np.max(rms) / peak) if peak > 0 else math.inf, "opensim": forces, "t": times, "samples": len(t), "skip": skip}


def opensim_forward(export: Export, accuracy: float = 1e-12) -> dict:
    """OpenSim's forward simulation under the exported controls (piecewise linear between the
    samples) from the exported start: its final time, coordinates and speeds."""
    return run_worker("forward", model=str(export.files["model"]), controls=str(export.files["controls"]),
                      coordinates=export.coordinates[0].tolist(), speeds=export.speeds[0].tolist(), accuracy=accuracy)


def forward_agreement(export: Export, final_state, accuracy: float = 1e-12, forward: dict | None = None) -> dict:
    """:func:`opensim_forward` against kickocp's ``final_state`` (``forward``: a run already made,
    to hold one simulation against several states). (At accuracy 1e-10 OpenSim's own
    integration error shows beside the interpolation's.)"""
    cmap = export.model_map
    got = forward if forward is not None else opensim_forward(export, accuracy)
    state = cmap.from_opensim(np.array([got["coordinates"]]), np.array([got["speeds"]]), near=np.atleast_2d(final_state))[0]
    coords, speeds = cmap.to_opensim(np.atleast_2d(final_state))
    return {"forward": got, "t": got["t"], "state": state, "state_error": float(np.max(np.abs(state - final_state))),
            "coordinate_error": float(np.max(np.abs(np.array(got["coordinates"]) - coords[0]
                                                    - 2 * np.pi * np.round((np.array(got["coordinates"]) - coords[0]) / (2 * np.pi))))),
            "speed_error": float(np.max(np.abs(np.array(got["speeds"]) - speeds[0])))}
