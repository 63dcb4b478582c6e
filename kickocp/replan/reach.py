"""Where the toe can be at all: the leg's workspace, and the aim kept inside it.

The toe's distance from the hip depends on the knee angle alone (kicks/athlete_reach.py's
shell ``[r_min, r_max]``); on the planar front kick its direction is then the hip angle plus a
knee-dependent offset, so a point is reachable iff its distance is in the shell (which fixes
the knee: the knee range lies within [-π, 0], one bend per distance) and the hip angle that
turns the toe onto it lies in the hip range. The shell alone misses the second condition:
close to the hip and above it, the bent knee puts the toe below the thigh's line, and the hip
range (flexion up to ``hip_range[1]``) cannot raise it onto the target.

The controller aims at a predicted target (``replan.predict``) that may lie outside: a velocity
extrapolated over a quarter of a second carries the aim past the straight leg's reach while the
target itself stays inside. Then the terminal equality is infeasible, every QP is re-solved
softened and the plan ends at the straight leg, where the toe's Jacobian is singular and one
SQP step a period does not bring it back when the aim returns (docs/replan.md, seeds 31, 67,
145 of the study). :meth:`Workspace.project` moves such an aim into the workspace shrunk by
``replan.aim_margin`` (the distance clipped into the shrunk shell; on the planar kick, an aim
whose direction the hip range excludes to the nearest point with the hip at that bound); an
aim inside is returned unchanged. On the roundhouse (a ball hip with a thigh cone) only the shell
is used.

The tables come from the model's own toe position (forward kinematics), not from a closed form.
"""

from __future__ import annotations

import math

import numpy as np

SAMPLES = 1441  # knee angles tabulated: the offset's interpolation error ~1e-7 rad


class Workspace:
    """The toe's reachable set from the hip; ``margin`` (m) shrinks it for :meth:`project`."""

    def __init__(self, toe_position, shell: tuple[float, float], knee_range, hip_range=None, margin: float = 0.0):
        self.r_min, self.r_max = float(shell[0]), float(shell[1])
        self.margin, self.planar = float(margin), hip_range is not None
        if not self.planar:
            return
        self.hip_range = (float(hip_range[0]), float(hip_range[1]))
        knee = np.linspace(float(knee_range[0]), float(knee_range[1]), SAMPLES)
        toe = np.array([np.asarray(toe_position([0.0, b, 0.0, 0.0])).ravel() for b in knee])
        radius = np.hypot(toe[:, 0], toe[:, 2])
        order = np.argsort(radius)  # the radius is monotone in the knee angle over a range within [-π, 0]
        self._radius, self._knee = radius[order], knee[order]
        self._offset = np.unwrap(np.arctan2(toe[:, 2], toe[:, 0]))[order]
        # the sense in which the hip angle turns the toe in the (e1, e3) plane
        turned = np.asarray(toe_position([0.1, knee[-1], 0.0, 0.0])).ravel()
        self._sense = math.copysign(1.0, _wrap(math.atan2(turned[2], turned[0]) - math.atan2(toe[-1, 2], toe[-1, 0])))
        self._arcs = self._bound_arcs()

    def _hip_angle(self, p, r: float) -> float:
        """The hip angle that puts the toe, at distance ``r`` from the hip, in ``p``'s direction,
        taken in the 2π window centred on the hip range."""
        offset = float(np.interp(r, self._radius, self._offset))
        angle = self._sense * (math.atan2(p[2], p[0]) - offset)
        centre = 0.5 * (self.hip_range[0] + self.hip_range[1])
        return centre + _wrap(angle - centre)

    def contains(self, p, tol: float = 1e-9) -> bool:
        """Whether the toe can be at ``p`` (m from the hip), whatever the time or strength."""
        p = np.asarray(p, float)
        r = float(np.linalg.norm(p))
        if not self.r_min * (1 - tol) <= r <= self.r_max * (1 + tol):
            return False
        if not self.planar:
            return True
        a = self._hip_angle(p, min(max(r, self._radius[0]), self._radius[-1]))
        return self.hip_range[0] - tol <= a <= self.hip_range[1] + tol

    def distance(self, p) -> float:
        """How far ``p`` lies from the workspace (0 inside), by :meth:`project` (margin 0 meant)."""
        p = np.asarray(p, float)
        return 0.0 if self.contains(p) else float(np.linalg.norm(self.project(p) - p))

    def project(self, p) -> np.ndarray:
        """``p`` if it lies in the workspace shrunk by the margin; else, when only its distance is
        out, the point in its direction at the shrunk shell's edge; when its direction is out of
        the hip's (shrunk) range, the nearest point of the arcs the toe sweeps with the hip at its
        bounds and the knee anywhere in its (shrunk) range."""
        p = np.asarray(p, float)
        r = float(np.linalg.norm(p))
        if r <= 1e-12:
            return p.copy()
        lo, hi = self.r_min + self.margin, self.r_max - self.margin
        r_aim = 0.5 * (lo + hi) if lo > hi else min(max(r, lo), hi)
        if not self.planar:
            return p * (r_aim / r)
        a = self._hip_angle(p, r_aim)
        slack = self.margin / r_aim  # the margin as an arc at that distance
        a_lo, a_hi = self.hip_range[0] + slack, self.hip_range[1] - slack
        a_aim = 0.5 * (a_lo + a_hi) if a_lo > a_hi else min(max(a, a_lo), a_hi)
        if a_aim == a:
            if r_aim == r:
                return p.copy()
            direction = float(np.interp(r_aim, self._radius, self._offset)) + self._sense * a_aim
            return np.array([r_aim * math.cos(direction), 0.0, r_aim * math.sin(direction)])
        # the hip at a bound: the nearest point of the arcs the toe sweeps there
        best = self._arcs[int(np.argmin(np.sum((self._arcs - p[[0, 2]]) ** 2, axis=1)))]
        return np.array([best[0], 0.0, best[1]])

    def _bound_arcs(self) -> np.ndarray:
        """The (e1, e3) points of the two arcs the toe sweeps with the hip at a bound of the shrunk
        range (the margin as an arc at each point's distance) and the knee over its shrunk range."""
        keep = (self._radius >= self.r_min + self.margin) & (self._radius <= self.r_max - self.margin)
        radius, offset = self._radius[keep], self._offset[keep]
        slack = self.margin / radius
        direction = np.concatenate([offset + self._sense * (self.hip_range[0] + slack),
                                    offset + self._sense * (self.hip_range[1] - slack)])
        return np.tile(radius, 2)[:, None] * np.column_stack([np.cos(direction), np.sin(direction)])


def _wrap(angle: float) -> float:
    """``angle`` in [-π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi
