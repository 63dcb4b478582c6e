"""What a result looks like in space: joint positions, limb directions, the Eq. 3.1 map.

Everything is computed from the ``knee_position`` and ``foot_position`` arrays a result stores
(world frame, e3 up, hip at the origin) and its ``geometry`` block, so one code path serves
every kick and nothing here imports CasADi or rebuilds a model. :func:`torus_map` draws the
planar thesis kick lifted onto SO(3) x SO(2), from the arrays its solve stored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REST_DIRECTION = np.array([0.0, 0.0, -1.0])  # both limbs hang along -e3 at the identity


@dataclass(frozen=True)
class LegTrack:
    """Joint positions over time: ``t`` (n,), ``hip``, ``knee``, ``foot`` (n, 3)."""

    t: np.ndarray
    hip: np.ndarray
    knee: np.ndarray
    foot: np.ndarray
    label: str = ""
    #: Limb radii (thigh, shank) where the result knows its segments (the athlete kicks); None:
    #: the scene's default thickness.
    radii: tuple[float, float] | None = None
    #: The pointed foot at the distal segment's end (the athlete kicks): (length, side) of a box
    #: from the ankle to the toe; None: no foot is drawn (the thesis's rods end at the toe).
    foot_box: tuple[float, float] | None = None

    @property
    def thigh_length(self) -> float:
        return float(np.median(np.linalg.norm(self.knee - self.hip, axis=1)))

    @property
    def shank_length(self) -> float:
        return float(np.median(np.linalg.norm(self.foot - self.knee, axis=1)))

    @property
    def planar(self) -> bool:
        """True when the whole motion stays in the e1-e3 plane (the front kick)."""
        return bool(np.all(np.abs(self.knee[:, 1]) < 1e-9) and np.all(np.abs(self.foot[:, 1]) < 1e-9))

    def points(self) -> np.ndarray:
        return np.vstack([self.hip, self.knee, self.foot])

    @property
    def ankle(self) -> np.ndarray | None:
        """Where the pointed foot begins: ``foot_box[0]`` back from the toe along the distal
        segment (shank and foot in line, docs/athlete.md); None without a foot."""
        if self.foot_box is None:
            return None
        along = self.foot - self.knee
        return self.foot - self.foot_box[0] * along / np.linalg.norm(along, axis=1, keepdims=True)


def geometry(result) -> dict:
    """The result's ``geometry`` block (written at solve time, or derived on loading a result of
    the previous layout: kickocp.legacy.upgrade); a result without one cannot be drawn."""
    g = result.summary.get("geometry")
    if not g:
        raise ValueError(f"the result of {result.summary.get('problem', '?')} has no geometry block: nothing to draw")
    return g


def track_from_result(result) -> LegTrack:
    t = np.asarray(result["t"], dtype=float)
    knee = np.asarray(result["knee_position"], dtype=float).reshape(len(t), 3)
    foot = np.asarray(result["foot_position"], dtype=float).reshape(len(t), 3)
    return LegTrack(t, np.zeros_like(knee), knee, foot, result.summary.get("problem", ""), limb_radii(result),
                    foot_box(result))


def limb_radii(result) -> tuple[float, float] | None:
    """A leg with a pointed foot (the athlete kicks) is drawn as solid cylinders of its segments'
    mass and axial inertia, ``I3 = m r²/2`` (the geometry's radii); the thesis's rods at the
    scene's default thickness (None)."""
    g = result.summary.get("geometry") or {}
    if not g.get("foot"):
        return None
    return tuple(float(s["radius"]) for s in g["segments"])


def foot_box(result) -> tuple[float, float] | None:
    """The pointed foot as a box (length along the limb, side of its square section), if the
    kick has one (kickocp.kicks.geometry.athlete_geometry sizes it)."""
    foot = (result.summary.get("geometry") or {}).get("foot")
    return None if not foot else (float(foot["length"]), float(foot["side"]))


def is_planar_result(result) -> bool:
    return (result.summary.get("geometry") or {}).get("kind") == "planar"


def planar_angles(result) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee angles ``(α, β)`` of a planar result (its joints' coordinates)."""
    state = np.asarray(result["state"])
    hip, knee = (j["start"] for j in geometry(result)["joints"])
    return state[:, hip], state[:, knee]


def _between(a, b):
    """Smallest rotation taking unit vector ``a`` to unit vector ``b``, as (w, x, y, z)."""
    q = np.concatenate([[1.0 + a @ b], np.cross(a, b)])
    n = np.linalg.norm(q)
    if n < 1e-12:  # antiparallel: any half turn about an axis orthogonal to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        return np.concatenate([[0.0], axis / np.linalg.norm(axis)])
    return q / n


def _qmul(p, q) -> np.ndarray:
    """The Hamilton product (w, x, y, z) of numpy 4-vectors, as :func:`kickocp.lie.qmul` (the
    views import no CasADi; tests/test_viz_animation.py checks the two agree)."""
    pw, pv, qw, qv = p[0], np.asarray(p[1:]), q[0], np.asarray(q[1:])
    return np.concatenate([[pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)])


def rotate(q, v) -> np.ndarray:
    """Rotate ``v`` by the unit quaternion ``q`` (w, x, y, z): ``q ⊗ (0, v) ⊗ q*``, as :func:`kickocp.lie.rotate`."""
    q = np.asarray(q, float)
    conj = np.concatenate([[q[0]], -q[1:]])
    return _qmul(_qmul(q, np.concatenate([[0.0], np.asarray(v, float)])), conj)[1:]


def limb_orientations(proximal: np.ndarray, distal: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z), one per frame, turning -e3 onto the limb direction.

    A limb drawn as a cylinder only fixes its axis; the spin about the axis is chosen by
    parallel transport (each frame the smallest rotation from the previous direction), so
    consecutive keyframes are close and the browser's slerp between them never flips.
    """
    directions = distal - proximal
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    out = np.empty((len(directions), 4))
    q = _between(REST_DIRECTION, directions[0])
    previous = directions[0]
    for k, d in enumerate(directions):
        q = _qmul(_between(previous, d), q)
        q = q / np.linalg.norm(q)
        out[k] = q
        previous = d
    return out


def torus_map(result) -> LegTrack:
    """A planar thesis result lifted by Eq. 3.1 onto SO(3) x SO(2) (toward the roundhouse's default
    target): the knee and foot the solve stored (kickocp.kicks.roundhouse.eq3_1_outputs)."""
    t = np.asarray(result["t"], dtype=float)
    knee, foot = (np.asarray(result[f"eq3_1_{p}_position"], dtype=float).reshape(len(t), 3) for p in ("knee", "foot"))
    return LegTrack(t, np.zeros_like(knee), knee, foot, "planar kick mapped by Eq. 3.1")


def has_eq3_1_map(result) -> bool:
    return "eq3_1_knee_position" in result.arrays and "eq3_1_foot_position" in result.arrays
