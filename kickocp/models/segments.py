"""The leg's segments as rigid bodies: what an exporter needs and nothing else.

This is the one place that reads the leg's mass distribution (today :class:`LegParameters`:
thin rods with cylinder axial inertias, docs/model.md §3). Every body is described in its own frame:
origin at the joint it turns about (hip for the thigh, knee for the distal segment), axes the
kickocp body frame (the segment hangs along -e3 at the identity rotor, the knee hinge is e2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np



@dataclass(frozen=True)
class Segment:
    name: str
    mass: float
    length: float  # joint to distal end, along -e3 of the body frame
    com: np.ndarray  # centre of mass in the body frame (from the joint)
    inertia: np.ndarray  # principal moments about the centre of mass, on the body axes e1, e2, e3
    radius: float  # display only: the solid cylinder of the segment's axial moment, I3 = m r²/2


def leg_segments(params) -> tuple[Segment, Segment]:
    """Thigh and distal segment (shank with foot) of the leg's parameters.

    General segments (parameters with ``thigh`` and ``distal``, each with a length, mass, CoM
    distance from its proximal joint and principal moments about the CoM) are taken as they are.
    The thesis's thin rods (:class:`LegParameters`): the thigh's inertia in kickocp is about the
    hip (m l1²/3 across), about its centre of mass (l1/2 down) m l1²/12; the shank's is already
    about its centre of mass (l2 below the knee, length 2 l2: m (2 l2)²/12 = m l2²/3); the axial
    moments are m r²/2 for both.
    """
    p = params
    if hasattr(p, "thigh") and hasattr(p, "distal"):
        return tuple(_body(name, s.mass, s.length, s.com, np.array(s.inertia, float))
                     for name, s in (("thigh", p.thigh), ("shank", p.distal)))
    hip_inertia = np.diag(np.asarray(p.thigh_inertia, float))
    thigh_central = hip_inertia - p.m1 * (p.l1 / 2) ** 2 * np.array([1.0, 1.0, 0.0])  # parallel axes
    shank_central = np.diag(np.asarray(p.shank_inertia, float))
    return _body("thigh", p.m1, p.l1, p.l1 / 2, thigh_central), _body("shank", p.m2, 2 * p.l2, p.l2, shank_central)


def _body(name: str, mass, length, com, inertia: np.ndarray) -> Segment:
    """A segment along -e3 of its frame; display radius from the axial moment, I3 = m r²/2."""
    return Segment(name, float(mass), float(length), np.array([0.0, 0.0, -float(com)]), inertia,
                   float(np.sqrt(2 * inertia[2] / mass)))
