"""The planar front kick on the torus SO(2) x SO(2) (SPEC §2, thesis 2.2).

Coordinates are the hip and knee angles ``(α, β)``; the rotors are
``w_α = exp(-α/2 b2)``, ``w_β = exp(-β/2 b2)`` (quaternions in the plane b2), so the leg moves in
the e1-e3 plane and, seen with e1 pointing backwards, exactly as the thesis draws it: the planar
horizontal coordinate is ``-e1`` (the roundhouse model restricted to b2 is this model, mirrored).
The momenta ``η, ν`` are conjugate to ``α, β``; on this abelian group the right-trivialized
derivative is the partial derivative in the angle.
"""

from __future__ import annotations

import casadi as ca

from .. import lie
from .leg import TORQUE_CONVENTIONS, LegModel

__all__ = ["PlanarFrontKick", "TORQUE_CONVENTIONS"]


class PlanarFrontKick(LegModel):
    name = "planar_front_kick"
    configuration_names = ("hip_angle", "knee_angle")
    momentum_names = ("hip_momentum", "knee_momentum")
    control_names = ("hip_torque", "knee_torque")
    velocity_names = ("hip_rate", "knee_rate")

    @property
    def algebra_axes(self):
        return [lie.E2, lie.E2]

    def rotors(self, q):
        return [lie.planar_rotor(q[0]), lie.planar_rotor(q[1])]

    def configuration_rate(self, q, velocity):
        return velocity

    def kinetic_energy(self, rotors, velocity):
        return self.leg.kinetic_energy(rotors[0], rotors[1], velocity[0], velocity[1], self.algebra_axes)

    def generalized_force(self, q, u):
        hip_torque, knee_torque = u[0], u[1]
        if self.torque_convention == "joint":
            # Generalized forces: only the hip torque changes the total momentum about the hip.
            return ca.vertcat(hip_torque, knee_torque)
        # Thesis 2.2.1 as printed: the knee's reaction on the thigh is put into η as well.
        return ca.vertcat(hip_torque - knee_torque, knee_torque)
