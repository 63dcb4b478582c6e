"""The two-limb leg both kicks share: limb geometry, inertias and energies from rotors.

Both limbs hang along -e3 when their rotors are the identity. The thigh turns about the hip
(rotor ``w_α``), the shank about the knee relative to the thigh (rotor ``w_β``). Each limb is a
general rigid :class:`~kickocp.models.anthropometry.Segment` (length L, mass, CoM c from its
proximal joint, principal inertias about the CoM about body e1, e2, e3). Positions (docs/model.md §3):
knee ``R_α(r1)``, shank centre of mass ``R_α(r1 + R_β(c2))``, foot (the toe, the distal end)
``R_α(r1 + R_β(r2))``, with ``r1 = -L1 e3``, ``r2 = -L2 e3``, ``c2 = -c2 e3``. The thesis's leg
(:class:`LegParameters`) is the instance with thin rods (CoM at mid-length, ``m L²/12`` across).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .. import lie
from ._mechanics import HamiltonianModel
from .anthropometry import Segment

TORQUE_CONVENTIONS = ("joint", "thesis")


class _Inertias:
    """The limbs' body-frame inertias, from the ``thigh`` and ``distal`` segments."""

    @property
    def thigh_inertia(self) -> ca.DM:
        """The thigh's about the hip (its fixed point), so its kinetic energy is ½ ωᵀ I ω alone."""
        return ca.diag(ca.DM(list(self.thigh.inertia_about_proximal())))

    @property
    def shank_inertia(self) -> ca.DM:
        """The shank's about its centre of mass."""
        return ca.diag(ca.DM(list(self.distal.inertia)))


@dataclass(frozen=True)
class LegParameters(_Inertias):
    """Thesis Table 3.1 by default; ``radius`` sets the axial inertias (docs/model.md §3)."""

    l1: float = 1.0  # thigh length
    l2: float = 0.5  # knee to shank centre of mass (shank length 2 l2)
    m1: float = 1.0
    m2: float = 1.0
    g: float = 0.98
    radius: float = 0.2

    def __post_init__(self):
        for name in ("l1", "l2", "m1", "m2", "radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"leg parameter {name} must be positive (got {getattr(self, name)})")
        if not self.g >= 0:
            raise ValueError(f"leg parameter g must be non-negative (got {self.g})")

    @property
    def thigh(self) -> Segment:
        return Segment.thin_rod(self.l1, self.m1, self.radius)

    @property
    def distal(self) -> Segment:
        return Segment.thin_rod(2 * self.l2, self.m2, self.radius)



@dataclass(frozen=True)
class SegmentParameters(_Inertias):
    """A leg of two general segments: the thigh (hip -> knee) and the distal segment (knee -> toe)."""

    thigh: Segment
    distal: Segment
    g: float = 9.81

    def __post_init__(self):
        if not self.g >= 0:
            raise ValueError(f"leg parameter g must be non-negative (got {self.g})")

    @property
    def m1(self) -> float:
        return self.thigh.mass

    @property
    def m2(self) -> float:
        return self.distal.mass



class Leg:
    """Kinematics and energies of the leg as functions of the two rotors.

    With ``planar=False`` the rotors are quaternions acting on 3-vectors (the roundhouse kick's
    SO(3) x SO(2), and the torus inside it). With ``planar=True`` they are unit complex numbers
    acting on vectors of the kick's plane, in coordinates ``(h, z)`` with ``h = -e1`` and
    ``z = e3`` (a documented specialisation for the planar kick: the same formulas, much smaller
    expression graphs).
    """

    def __init__(self, params: LegParameters | SegmentParameters, planar: bool = False):
        self.params = params
        self.planar = planar
        down = ca.DM([0.0, -1.0]) if planar else ca.DM([0.0, 0.0, -1.0])
        thigh, distal = params.thigh, params.distal
        self.r1 = thigh.length * down
        self.r2 = distal.length * down
        self.c1 = thigh.com * down
        self.c2 = distal.com * down
        self._rotate = lie.crotate if planar else lie.rotate
        self._compose = lie.cmul if planar else lie.qmul

    def knee(self, hip_rotor, knee_rotor=None):
        return self._rotate(hip_rotor, self.r1)

    def thigh_com(self, hip_rotor, knee_rotor=None):
        return self._rotate(hip_rotor, self.c1)

    def shank_com(self, hip_rotor, knee_rotor):
        return self._rotate(hip_rotor, self.r1 + self._rotate(knee_rotor, self.c2))

    def foot(self, hip_rotor, knee_rotor):
        """The distal end of the distal segment (the toe of an athlete's pointed foot)."""
        return self._rotate(hip_rotor, self.r1 + self._rotate(knee_rotor, self.r2))

    def potential(self, hip_rotor, knee_rotor):
        p = self.params
        height = p.m1 * self.thigh_com(hip_rotor)[-1] + p.m2 * self.shank_com(hip_rotor, knee_rotor)[-1]
        return p.g * height

    def kinetic_energy(self, hip_rotor, knee_rotor, hip_rate, knee_rate, axes):
        """T from the rotors: every velocity is an AD derivative along the body rates.

        ``hip_rate`` and ``knee_rate`` are the body velocities on the Lie-algebra directions
        ``axes`` (a pair of 3xk matrices, or 1x1 for complex rotors), so the same code serves
        the torus and SO(3)xSO(2).
        """
        p = self.params
        # T is invariant under rotations of the whole world, so it does not depend on the hip
        # rotor (body rates are the same in every world frame). Evaluating it with the hip at
        # the identity gives the same T without R_α in it, which AD would otherwise carry
        # through terms that only cancel numerically. The tests check T against docs/model.md §2's G.
        identity = ca.DM([1.0, 0.0]) if self.planar else lie.IDENTITY
        rotors = [identity, knee_rotor]
        rates = ca.vertcat(hip_rate, knee_rate)
        shank_rotor_rate = lie.right_derivative(self._compose, rotors, axes, rates)
        shank_omega = lie.body_rate(self._compose(*rotors), shank_rotor_rate)
        shank_com_velocity = lie.right_derivative(self.shank_com, rotors, axes, rates)
        if self.planar:  # plane rotations turn about e2: only the transverse inertias act
            thigh_omega, thigh_inertia, shank_inertia = hip_rate, p.thigh_inertia[1, 1], p.shank_inertia[1, 1]
        else:
            thigh_omega, thigh_inertia, shank_inertia = ca.mtimes(axes[0], hip_rate), p.thigh_inertia, p.shank_inertia
        return 0.5 * (
            ca.dot(thigh_omega, ca.mtimes(thigh_inertia, thigh_omega))
            + ca.dot(shank_omega, ca.mtimes(shank_inertia, shank_omega))
            + p.m2 * ca.dot(shank_com_velocity, shank_com_velocity)
        )


class LegModel(HamiltonianModel):
    """What both kicks' models share: parameters, torque convention, potential, world points.

    Subclasses give the group (rotors, algebra axes, configuration rate), the kinetic energy's
    arguments and the generalized forces of each torque convention.
    """

    plane_leg = False  # True: the Leg works on unit complex rotors in the kick's plane

    def __init__(self, params: LegParameters | SegmentParameters | None = None, torque_convention: str = "joint"):
        if torque_convention not in TORQUE_CONVENTIONS:
            raise ValueError(f"torque_convention must be one of {TORQUE_CONVENTIONS} (got {torque_convention!r})")
        self.params = params or LegParameters()
        self.torque_convention = torque_convention
        self.leg = Leg(self.params, planar=self.plane_leg)

    def potential(self, rotors):
        return self.leg.potential(*rotors)

    def world_points(self, q):
        """Knee and foot in world coordinates."""
        w = self.rotors(q)
        return self.leg.knee(w[0]), self.leg.foot(*w)
