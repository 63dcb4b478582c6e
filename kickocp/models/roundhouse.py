"""The roundhouse kick on SO(3) x SO(2) (docs/model.md §3, thesis 2.3).

The hip is a free rotor ``w_α`` (a unit quaternion, four state components); the knee is a hinge
about the thigh's body axis e2 (``w_β = exp(-β/2 b2)``, stored by its angle β). The momenta are
body-frame: ``η`` (3, conjugate to the thigh's body angular velocity e) and ``ν`` (conjugate to
the knee rate n). Everything dynamic — G, δH/δw, the coadjoint term — comes from
:class:`~kickocp.models.HamiltonianModel` by AD of the kinetic energy written from the rotors (:class:`Leg`).

Restricted to hip rotors about e2 this is :class:`PlanarFrontKick` exactly (the same rotors),
which is docs/model.md §3's maximal-torus consistency; the tests check it.
"""

from __future__ import annotations

import casadi as ca

from .. import lie
from .leg import LegModel

HIP_QUATERNION = ("hip_qw", "hip_qx", "hip_qy", "hip_qz")


class RoundhouseKick(LegModel):
    name = "roundhouse_kick"
    configuration_names = HIP_QUATERNION + ("knee_angle",)
    momentum_names = ("hip_momentum_x", "hip_momentum_y", "hip_momentum_z", "knee_momentum")
    control_names = ("hip_torque_x", "hip_torque_y", "hip_torque_z", "knee_torque")
    velocity_names = ("hip_rate_x", "hip_rate_y", "hip_rate_z", "knee_rate")
    #: Start index of each unit-quaternion block of the state (what group-preserving
    #: transcriptions need to know; they know nothing else about the model).
    rotor_blocks = (0,)

    @property
    def algebra_axes(self):
        return [ca.DM.eye(3), lie.E2]

    def rotors(self, q):
        return [q[0:4], lie.planar_rotor(q[4])]

    def configuration_rate(self, q, velocity):
        # q̇ = ½ q ⊗ (0, e) for the hip (right trivialization, docs/model.md §1); β̇ = n for the knee.
        hip_rate = 0.5 * lie.qmul(q[0:4], ca.vertcat(0, velocity[0:3]))
        return ca.vertcat(hip_rate, velocity[3])

    def kinetic_energy(self, rotors, velocity):
        return self.leg.kinetic_energy(rotors[0], rotors[1], velocity[0:3], velocity[3], self.algebra_axes)

    def generalized_force(self, q, u):
        """Hip torque in the thigh body frame (3), knee torque about the hinge.

        ``joint``: the virtual power of the hip torque on the thigh is ``τ·e`` and of the knee
        torque (thigh on shank, reacting on the thigh) is ``μ n``, so the generalized forces are
        ``(τ, μ)``. ``thesis``: the planar 2.2.1 form carried over, the knee torque's reaction
        subtracted from η along the hinge axis e2.
        """
        hip_torque, knee_torque = u[0:3], u[3]
        if self.torque_convention == "joint":
            return ca.vertcat(hip_torque, knee_torque)
        return ca.vertcat(hip_torque - knee_torque * lie.E2, knee_torque)
