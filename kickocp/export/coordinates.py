"""kickocp's states and torques in OpenSim's coordinates, and back (docs/opensim.md derives it).

kickocp: a group factor is an SO(2) angle or an SO(3) rotor (unit quaternion, scalar first,
Hamilton: a rotation by θ about â is ``(cos θ/2, sin θ/2 â)``); velocities are body rates
(``q̇ = ½ q ⊗ (0, e)``), the state carries the momenta ``π = G v``. Both kicks' rotors are
rotations of kickocp's world frame: the planar kick's angles turn about e2 (``R_y(α)``, the
same as the quaternion ``(cos α/2, 0, sin α/2, 0)``; its plane coordinate ``h = -e1`` is only
how the plane is drawn).

OpenSim, checked by experiment in OpenSim 4.6 (tests/test_opensim_export.py re-checks it):
a ``PinJoint`` turns about the joint frames' common Z axis, its coordinate is the angle and its
speed the angle's rate. A ``BallJoint``'s three coordinates are body-fixed X-Y-Z angles,
``R = R_x(a) R_y(b) R_z(c)`` (the child frame in the parent frame), and its three speeds are
*not* their rates: they are the components of the child's angular velocity relative to the
parent, expressed in the parent frame, ``u = R e``. So the generalized forces conjugate to
the speeds are the hip torque in the parent (pelvis) frame, ``R τ`` (power ``τ·e = (Rτ)·u``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..models import HamiltonianModel

# OpenSim's ground is Y-up (its GUI's convention). kickocp's world (e3 up; the planar kick moves
# toward -e1 in the e1-e3 plane) sits in it rotated: X = -x, Y = z, Z = y. The planar kick then
# is in OpenSim's sagittal X-Y plane, kicking toward +X, its hinges about +Z.
GROUND_FROM_WORLD = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def matrix_from_xyz(angles) -> np.ndarray:
    """``R_x(a) R_y(b) R_z(c)``: OpenSim's body-fixed X-Y-Z angles (joint frames, BallJoint)."""
    a, b, c = angles
    return rx(a) @ ry(b) @ rz(c)


def xyz_from_matrix(R) -> np.ndarray:
    """Inverse of :func:`matrix_from_xyz` with ``b`` in [-π/2, π/2] (singular at ``|b| = π/2``)."""
    b = np.arcsin(np.clip(R[0, 2], -1.0, 1.0))
    return np.array([np.arctan2(-R[1, 2], R[2, 2]), b, np.arctan2(-R[0, 1], R[0, 0])])


def matrix_from_quaternion(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quaternion_from_matrix(R, near=None) -> np.ndarray:
    """The unit quaternion of ``R`` (Shepperd's branch choice), the sign nearest ``near``."""
    trace = np.trace(R)
    k = int(np.argmax([trace, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        s = 2 * np.sqrt(1 + trace)
        q = np.array([s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i, j, l = (k - 1, k % 3, (k + 1) % 3)
        s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[l, l])
        q = np.empty(4)
        q[0] = (R[l, j] - R[j, l]) / s
        q[1 + i] = s / 4
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + l] = (R[l, i] + R[i, l]) / s
    q /= np.linalg.norm(q)
    if near is not None and np.dot(q, near) < 0:
        q = -q
    return q


def xyz_rate_matrix(angles) -> np.ndarray:
    """``J`` with the body rate ``e = J (ȧ, ḃ, ċ)`` for ``R = R_x(a) R_y(b) R_z(c)``:
    ``Rᵀ Ṙ`` collects ``ȧ R_z(c)ᵀ R_y(b)ᵀ e1 + ḃ R_z(c)ᵀ e2 + ċ e3``; ``det J = cos b``."""
    _, b, c = angles
    Rz, Ry = rz(c), ry(b)
    return np.column_stack([Rz.T @ Ry.T @ [1.0, 0, 0], Rz.T @ [0, 1.0, 0], [0, 0, 1.0]])


# How an SO(3) factor is exported: "gimbal" a CustomJoint of body-fixed X, Y, Z rotations (speeds
# are the angles' rates: what OpenSim's InverseDynamicsTool assumes of every coordinate), or
# "ball" a BallJoint (speeds are the parent-frame angular velocity; its coordinates' rates are not
# its speeds, so OpenSim's inverse dynamics cannot be used on it: docs/opensim.md).
ROTOR_JOINTS = ("gimbal", "ball")


@dataclass(frozen=True)
class Block:
    """A group factor's configuration coordinates, as a result's geometry lists its joints
    (``kickocp.simulate.ConfigurationBlock`` of a model has the same fields)."""

    kind: str  # "angle" (SO(2)) or "rotor" (SO(3), a unit quaternion)
    start: int
    size: int

    @property
    def slice(self) -> slice:
        return slice(self.start, self.start + self.size)


class CoordinateMap:
    """States, velocities and generalized forces of a leg in OpenSim's coordinates.

    One OpenSim joint per group factor, in order: an SO(2) factor is a PinJoint (one
    coordinate), an SO(3) factor a ``rotor_joint`` (three, the X-Y-Z angles of its rotation).
    ``coordinate_names`` name them.

    The leg is ``model`` (a HamiltonianModel: velocities and forces by CasADi; the replayed
    export and the model checks) or, with ``model=None``, a result's ``geometry`` block alone
    (its joints' layout and ``control_force``, the generalized forces' matrix; no CasADi): then
    :meth:`to_opensim` takes the body velocities the result saved, and :meth:`from_opensim`
    (which needs the momenta) is not available.
    """

    def __init__(self, model: HamiltonianModel | None = None, joint_names=("hip", "knee"), rotor_joint: str = "gimbal",
                 geometry: dict | None = None):
        if rotor_joint not in ROTOR_JOINTS:
            raise ValueError(f"rotor_joint must be one of {ROTOR_JOINTS} (got {rotor_joint!r})")
        self.model = model
        if model is not None:
            from ..simulate import configuration_blocks

            self.blocks = configuration_blocks(model)
            self.nq, self.nv, name = model.nq, model.nv, model.name
        else:
            if geometry is None or not geometry.get("joints") or geometry.get("control_force") is None:
                raise ValueError("a coordinate map needs a model or a result geometry with joints and control_force")
            self.blocks = [Block(j["kind"], int(j["start"]), int(j["size"])) for j in geometry["joints"]]
            self.nq = sum(b.size for b in self.blocks)
            self.nv, name = sum(1 if b.kind == "angle" else 3 for b in self.blocks), "the result's leg"
        if len(joint_names) != len(self.blocks):
            raise ValueError(f"{name} has {len(self.blocks)} joints, got names {joint_names}")
        self.joints = []  # (joint name, kind, coordinate names)
        for name, block in zip(joint_names, self.blocks):
            coords = (f"{name}_angle",) if block.kind == "angle" else tuple(f"{name}_r{a}" for a in "xyz")
            self.joints.append((name, "pin" if block.kind == "angle" else rotor_joint, coords))
        self.kinds = [kind for _, kind, _ in self.joints]
        self.coordinate_names = tuple(c for _, _, coords in self.joints for c in coords)
        if model is not None:
            import casadi as ca

            x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
            force = ca.Function("generalized_force", [x, u], [model.generalized_force(x[: model.nq], u)])
            self._force = lambda x, u: np.asarray(force(x, u)).ravel()
        else:  # the generalized forces are linear in the torques, F = A u (kickocp.kicks.geometry)
            A = np.asarray(geometry["control_force"], float)
            self._force = lambda x, u: A @ np.asarray(u, float)

    def _per_factor(self, q, vectors, ball, gimbal):
        """Apply ``ball(R, v)`` or ``gimbal(angles, v)`` to each SO(3) factor's 3 components."""
        out, start = [], 0
        for b, kind in zip(self.blocks, self.kinds):
            if b.kind == "angle":
                out.append(vectors[start : start + 1])
                start += 1
                continue
            R = matrix_from_quaternion(q[b.slice])
            v = vectors[start : start + 3]
            out.append(ball(R, v) if kind == "ball" else gimbal(xyz_from_matrix(R), v))
            start += 3
        return np.concatenate(out)

    def speeds_of(self, q, velocity) -> np.ndarray:
        """OpenSim's speeds for kickocp's body velocities: ball ``R e``, gimbal ``J⁻¹ e``."""
        return self._per_factor(q, velocity, lambda R, e: R @ e, lambda c, e: np.linalg.solve(xyz_rate_matrix(c), e))

    def forces_of(self, q, force) -> np.ndarray:
        """The forces conjugate to OpenSim's speeds for kickocp's generalized forces (conjugate
        to the body velocities): equal power, so ball ``R τ``, gimbal ``Jᵀ τ``."""
        return self._per_factor(q, force, lambda R, f: R @ f, lambda c, f: xyz_rate_matrix(c).T @ f)

    def to_opensim(self, states, velocities=None) -> tuple[np.ndarray, np.ndarray]:
        """``(coordinates, speeds)`` per sample (rows) for kickocp states (rows) and their body
        ``velocities`` (default: the model's, from the states). A rotor's angles are unwrapped
        along the samples (continuous in time, the same rotations)."""
        states = np.atleast_2d(np.asarray(states, float))
        if velocities is None:
            if self.model is None:
                raise ValueError("a coordinate map of a result's geometry needs the body velocities")
            velocities = np.asarray(self.model.velocities.map(len(states))(states.T)).T
        velocities = np.atleast_2d(np.asarray(velocities, float))
        coords, speeds = [], []
        for x, v in zip(states, velocities):
            q = x[: self.nq]
            row = [[q[b.start]] if b.kind == "angle" else xyz_from_matrix(matrix_from_quaternion(q[b.slice]))
                   for b in self.blocks]
            coords.append(np.concatenate(row))
            speeds.append(self.speeds_of(q, v))
        coords = np.array(coords)
        ci = 0
        for b in self.blocks:  # kickocp's own angles are continuous already: left as they are
            if b.kind == "rotor":
                coords[:, ci : ci + 3] = np.unwrap(coords[:, ci : ci + 3], axis=0)
            ci += 1 if b.kind == "angle" else 3
        return coords, np.array(speeds)

    def from_opensim(self, coordinates, speeds, near=None) -> np.ndarray:
        """kickocp states for OpenSim coordinates and speeds (rows); quaternion signs nearest
        the rows of ``near`` (kickocp states), else continuous from the first sample's w >= 0."""
        if self.model is None:
            raise ValueError("kickocp states from OpenSim's need the model's momenta (a map built from the model)")
        coordinates, speeds = np.atleast_2d(coordinates), np.atleast_2d(speeds)
        states, previous = [], None
        for i, (c, u) in enumerate(zip(coordinates, speeds)):
            q, v, ci = [], [], 0
            for b, kind in zip(self.blocks, self.kinds):
                if b.kind == "angle":
                    q.append(c[ci : ci + 1])
                    v.append(u[ci : ci + 1])
                    ci += 1
                    continue
                angles = c[ci : ci + 3]
                R = matrix_from_xyz(angles)
                ref = near[i][b.slice] if near is not None else (previous[b.slice] if previous is not None
                                                                  else np.array([1.0, 0, 0, 0]))
                q.append(quaternion_from_matrix(R, ref))
                v.append(R.T @ u[ci : ci + 3] if kind == "ball" else xyz_rate_matrix(angles) @ u[ci : ci + 3])
                ci += 3
            q, v = np.concatenate(q), np.concatenate(v)
            previous = q
            momenta = np.asarray(self.model.momenta(q, v)).ravel()
            states.append(np.concatenate([q, momenta]))
        return np.array(states)

    def generalized_forces(self, states, controls) -> np.ndarray:
        """The forces conjugate to OpenSim's speeds for kickocp's torques ``controls`` at
        ``states`` (rows): the model's generalized forces (its torque convention applied),
        mapped by :meth:`forces_of`."""
        states, controls = np.atleast_2d(states), np.atleast_2d(controls)
        return self.opensim_forces(states, [self._force(x, u) for x, u in zip(states, controls)])

    def opensim_forces(self, states, generalized) -> np.ndarray:
        """The forces conjugate to OpenSim's speeds for kickocp's generalized forces
        ``generalized`` (rows, conjugate to the body velocities) at ``states`` (rows)."""
        return np.array([self.forces_of(x[: self.nq], f) for x, f in zip(np.atleast_2d(states), generalized)])

    def speed_matrix(self, q) -> np.ndarray:
        """``P`` with kickocp's body velocities ``v = P u`` for OpenSim's speeds ``u``."""
        n = self.nv
        return np.column_stack([self._per_factor(q, np.eye(n)[:, k], lambda R, u: R.T @ u,
                                                 lambda c, u: xyz_rate_matrix(c) @ u) for k in range(n)])
