"""Test-only models with an SO(3) factor, to exercise the simulator's quaternion path.

They stand in for the roundhouse model until it exists, written against the same
:class:`HamiltonianModel` interface: a unit-quaternion block in the configuration,
``configuration_rate = ½ q ⊗ (0, ω)``, body-frame momenta, ``algebra_axes`` with an identity
block for SO(3). Neither normalises its quaternion: the norm must be kept by the integrator.
"""

from __future__ import annotations

import casadi as ca

from kickocp import lie
from kickocp.models import HamiltonianModel, Leg, LegParameters

I3 = ca.DM.eye(3)


def quaternion_rate(q, omega):
    return 0.5 * lie.qmul(q, ca.vertcat(0, omega))


class HeavySymmetricTop(HamiltonianModel):
    """A symmetric top on a fixed pivot, its axis the body e3, centre of mass at ``l`` along it.

    Independent invariants: besides H, the body axial momentum π3 (exactly: no torque about
    the symmetry axis) and the vertical component of the world angular momentum R π.
    """

    name = "heavy_symmetric_top"
    configuration_names = ("qw", "qx", "qy", "qz")
    momentum_names = ("pi1", "pi2", "pi3")
    control_names = ("tau1", "tau2", "tau3")

    def __init__(self, transverse=1.0, axial=0.4, mass=1.0, length=0.8, g=0.98):
        self.inertia = ca.diag(ca.DM([transverse, transverse, axial]))
        self.mgl = mass * g * length

    @property
    def algebra_axes(self):
        return [I3]

    def rotors(self, q):
        return [q[0:4]]

    def configuration_rate(self, q, velocity):
        return quaternion_rate(q[0:4], velocity)

    def kinetic_energy(self, rotors, velocity):
        return 0.5 * ca.dot(velocity, ca.mtimes(self.inertia, velocity))

    def potential(self, rotors):
        return self.mgl * lie.rotate(rotors[0], lie.E3)[2]

    def generalized_force(self, q, u):
        return u


class SpatialLeg(HamiltonianModel):
    """The two-limb leg on SO(3) x SO(2), built from the shared :class:`Leg` (docs/model.md §3).

    State ``(hip quaternion (4), knee_angle, hip_momentum (3, body frame), knee_momentum)``,
    the layout the roundhouse model is to have; joint torques as generalized forces.
    """

    name = "spatial_leg_standin"
    configuration_names = ("hip_qw", "hip_qx", "hip_qy", "hip_qz", "knee_angle")
    momentum_names = ("hip_momentum_1", "hip_momentum_2", "hip_momentum_3", "knee_momentum")
    control_names = ("hip_torque_1", "hip_torque_2", "hip_torque_3", "knee_torque")

    def __init__(self, params: LegParameters | None = None):
        self.leg = Leg(params or LegParameters())

    @property
    def algebra_axes(self):
        return [I3, lie.E2]

    def rotors(self, q):
        return [q[0:4], lie.planar_rotor(q[4])]

    def configuration_rate(self, q, velocity):
        return ca.vertcat(quaternion_rate(q[0:4], velocity[0:3]), velocity[3])

    def kinetic_energy(self, rotors, velocity):
        return self.leg.kinetic_energy(rotors[0], rotors[1], velocity[0:3], velocity[3], self.algebra_axes)

    def potential(self, rotors):
        return self.leg.potential(*rotors)

    def generalized_force(self, q, u):
        return u
