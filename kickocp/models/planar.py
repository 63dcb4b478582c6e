"""The planar front kick on the torus SO(2) x SO(2) (docs/model.md §2, thesis 2.2).

Coordinates are the hip and knee angles ``(α, β)``. The rotors are the SO(2) specialisation of
the Lie layer: unit complex numbers ``(cos α, sin α)`` acting on the kick's plane, the e1-e3
plane seen with e1 pointing backwards, exactly as the thesis draws it (planar horizontal
coordinate ``h = -e1``). They are the rotations of the quaternions ``exp(-α/2 b2)``,
``exp(-β/2 b2)``: the roundhouse model restricted to b2 is this model, mirrored, which the
roundhouse tests check against this independent implementation. The momenta ``η, ν`` are
conjugate to ``α, β``; on this abelian group the right-trivialized derivative is the partial
derivative in the angle, and it is still taken by AD along ``z ⊗ exp(ε)``.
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

    plane_leg = True  # the Leg on unit complex rotors in the kick plane

    @property
    def algebra_axes(self):
        return [ca.DM(1.0), ca.DM(1.0)]

    def rotors(self, q):
        return [lie.complex_rotor(q[0]), lie.complex_rotor(q[1])]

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

    def world_points(self, q):
        """Knee and foot in world coordinates (the plane's h is -e1, its z is e3)."""
        w = self.rotors(q)
        to_world = lambda p: ca.vertcat(-p[0], 0, p[1])  # noqa: E731
        return to_world(self.leg.knee(w[0])), to_world(self.leg.foot(*w))
