"""A human leg's two segments from body mass and stature (docs/model.md §7; de Leva 1996, Table 4).

de Leva gives, per segment and sex, the mass as a fraction of body mass, the length at a
reference stature (scaled here by stature over that reference), the centre of mass from the
proximal end as a fraction of the length, and the radii of gyration about the sagittal
(anteroposterior), transverse (mediolateral) and longitudinal axes as fractions of the length.

The leg of the kick models keeps two rigid segments: the thigh (hip -> knee) and a distal segment,
the shank and the pointed foot in line with it (heel end at the ankle, toe at the distal end),
combined by the parallel-axis theorem. Body axes of a segment: e1 anteroposterior (sagittal
radius), e2 mediolateral (transverse radius, the flexion axis of the planar kick), e3 along the
limb (longitudinal radius), so the principal inertias about the CoM are ``m (ρ L)²`` in that order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G_EARTH = 9.81

#: de Leva 1996 Table 4: (mass fraction, length at the reference stature (m), CoM fraction,
#: radii (sagittal, transverse, longitudinal) as fractions of length); reference stature per sex.
DE_LEVA = {
    "male": {
        "stature": 1.741,
        "thigh": (0.1416, 0.4222, 0.4095, (0.329, 0.329, 0.149)),
        "shank": (0.0433, 0.4340, 0.4459, (0.255, 0.249, 0.103)),
        "foot": (0.0137, 0.2581, 0.4415, (0.257, 0.245, 0.124)),
    },
    "female": {
        "stature": 1.735,
        "thigh": (0.1478, 0.3685, 0.3612, (0.369, 0.364, 0.162)),
        "shank": (0.0481, 0.4323, 0.4416, (0.271, 0.267, 0.093)),
        "foot": (0.0129, 0.2283, 0.4014, (0.299, 0.279, 0.139)),
    },
}
SEXES = tuple(DE_LEVA)
DE_LEVA_SEGMENTS = ("thigh", "shank", "foot")


@dataclass(frozen=True)
class Segment:
    """A rigid segment along its body e3: length, mass, CoM distance from the proximal joint, and
    principal inertias about the CoM about body e1, e2, e3 (kg m²)."""

    length: float
    mass: float
    com: float
    inertia: tuple[float, float, float]

    def __post_init__(self):
        if not (self.length > 0 and self.mass > 0):
            raise ValueError(f"segment length and mass must be positive (got {self.length}, {self.mass})")
        if not 0 <= self.com <= self.length:
            raise ValueError(f"segment CoM {self.com} must lie on the segment [0, {self.length}]")
        if len(self.inertia) != 3 or not all(i >= 0 for i in self.inertia):
            raise ValueError(f"segment inertias must be three non-negative numbers (got {self.inertia})")

    def check_rigid(self) -> "Segment":
        """Principal moments of a rigid body obey the triangle inequalities (the thesis's thin rods
        with a free axial radius need not: only measured segments are held to it)."""
        a, b, c = self.inertia
        slack = 1e-12 * (a + b + c)
        if a > b + c + slack or b > a + c + slack or c > a + b + slack:
            raise ValueError(f"segment inertias {self.inertia} violate the triangle inequality of a rigid body")
        return self

    @classmethod
    def thin_rod(cls, length: float, mass: float, radius: float) -> "Segment":
        """A uniform rod across (m L²/12 about the CoM), a solid cylinder of ``radius`` along."""
        transverse = mass * length**2 / 12
        return cls(length, mass, length / 2, (transverse, transverse, mass * radius**2 / 2))

    def inertia_about_proximal(self) -> np.ndarray:
        """Principal inertias about the proximal joint (parallel axis along e3: e1 and e2 gain m c²)."""
        shift = self.mass * self.com**2
        return np.array([self.inertia[0] + shift, self.inertia[1] + shift, self.inertia[2]])


def de_leva_segment(sex: str, name: str, stature: float, body_mass: float, overrides: dict | None = None) -> Segment:
    """One de Leva segment scaled to the athlete; ``overrides`` may set ``length`` (m), ``mass``
    (kg), ``com_fraction`` and ``radii`` (three fractions of the length)."""
    if sex not in DE_LEVA:
        raise ValueError(f"sex must be one of {SEXES} (got {sex!r})")
    table = DE_LEVA[sex]
    mass_fraction, ref_length, com_fraction, radii = table[name]
    o = overrides or {}
    length = o.get("length") or ref_length * stature / table["stature"]
    mass = o.get("mass") or mass_fraction * body_mass
    com_fraction = o.get("com_fraction") or com_fraction
    radii = tuple(o.get("radii") or radii)
    return Segment(length, mass, com_fraction * length, tuple(mass * (r * length) ** 2 for r in radii))


def combine_in_line(proximal: Segment, distal: Segment) -> Segment:
    """Two segments end to end along a common e3 axis, as one rigid segment (parallel-axis theorem)."""
    mass = proximal.mass + distal.mass
    com_distal = proximal.length + distal.com
    com = (proximal.mass * proximal.com + distal.mass * com_distal) / mass
    d1, d2 = proximal.com - com, com_distal - com
    shift = proximal.mass * d1**2 + distal.mass * d2**2  # about the axes across (e1, e2) only
    inertia = (proximal.inertia[0] + distal.inertia[0] + shift, proximal.inertia[1] + distal.inertia[1] + shift,
               proximal.inertia[2] + distal.inertia[2])
    return Segment(proximal.length + distal.length, mass, com, inertia)


def athlete_leg(sex: str = "male", body_mass: float = 70.0, stature: float = 1.75,
                overrides: dict[str, dict] | None = None) -> tuple[Segment, Segment]:
    """``(thigh, distal)``: the thigh, and the shank with the pointed foot in line (docs/model.md §7)."""
    if not body_mass > 0 or not stature > 0:
        raise ValueError(f"body mass and stature must be positive (got {body_mass}, {stature})")
    overrides = overrides or {}
    unknown = set(overrides) - set(DE_LEVA_SEGMENTS)
    if unknown:
        raise ValueError(f"no segment {sorted(unknown)} to override (segments: {', '.join(DE_LEVA_SEGMENTS)})")
    thigh, shank, foot = (de_leva_segment(sex, n, stature, body_mass, overrides.get(n)) for n in DE_LEVA_SEGMENTS)
    return thigh.check_rigid(), combine_in_line(shank.check_rigid(), foot.check_rigid()).check_rigid()


# --- joint strength (docs/model.md §7; Anderson et al. 2007) ------------------------------------------
#: Per joint direction: c (male), c (female), ω_max (rad/s). T0 = c M g H.
STRENGTH = {
    "hip_flexion": (0.113, 0.1812, 8.9),
    "hip_extension": (0.161, 0.1266, 6.5),
    "knee_extension": (0.163, 0.1586, 20.0),
    "knee_flexion": (0.087, 0.0803, 26.6),
    "hip_abduction": (0.075, 0.075, 8.9),
    "hip_adduction": (0.075, 0.075, 8.9),
    "hip_internal_rotation": (0.042, 0.042, 8.9),
    "hip_external_rotation": (0.042, 0.042, 8.9),
}
JOINT_DIRECTIONS = tuple(STRENGTH)


@dataclass(frozen=True)
class JointLimit:
    """``τ ≤ T0`` (isometric, if ``isometric``) and ``τ ≤ T0 (1 - ω/ω_max)`` (if ``velocity``),
    τ and ω the torque and joint speed in this direction."""

    T0: float
    omega_max: float
    isometric: bool = True
    velocity: bool = True


def isometric_torque(c: float, body_mass: float, stature: float, g: float = G_EARTH) -> float:
    return c * body_mass * g * stature


def default_limits(sex: str, body_mass: float, stature: float, g: float = G_EARTH) -> dict[str, JointLimit]:
    column = 0 if sex == "male" else 1
    return {name: JointLimit(isometric_torque(row[column], body_mass, stature, g), row[2]) for name, row in STRENGTH.items()}


__all__ = ["DE_LEVA", "G_EARTH", "JOINT_DIRECTIONS", "JointLimit", "SEXES", "STRENGTH", "Segment", "athlete_leg",
           "combine_in_line", "de_leva_segment", "default_limits", "isometric_torque"]
