"""What a result looks like in space: joint positions, limb directions, the Eq. 3.1 map.

Everything is computed from the ``knee_position`` and ``foot_position`` arrays a result stores
(world frame, e3 up, hip at the origin), so one code path serves both kicks. The only
model-specific piece is :func:`torus_map`, which lifts a planar result onto SO(3) x SO(2).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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


def track_from_result(result) -> LegTrack:
    t = np.asarray(result["t"], dtype=float)
    knee = np.asarray(result["knee_position"], dtype=float).reshape(len(t), 3)
    foot = np.asarray(result["foot_position"], dtype=float).reshape(len(t), 3)
    return LegTrack(t, np.zeros_like(knee), knee, foot, result.summary.get("problem", ""), limb_radii(result),
                    foot_box(result))


def limb_radii(result) -> tuple[float, float] | None:
    """An athlete kick's limbs as solid cylinders of their segments' mass and axial inertia,
    ``I3 = m r²/2``: thigh and shank-with-foot at the athlete's proportions."""
    cfg = result.summary.get("config") or {}
    if "athlete" not in cfg:
        return None
    from ..kicks.athlete_limits import segment_parameters

    p = segment_parameters(cfg)
    return tuple(float(np.sqrt(2 * s.inertia[2] / s.mass)) for s in (p.thigh, p.distal))


def foot_box(result) -> tuple[float, float] | None:
    """An athlete kick's pointed foot as a box: de Leva's foot length (the athlete's, overrides
    included) along the limb, a square section of side s with the foot's axial inertia,
    ``I3 = m s²/6`` (the limbs' cylinders are sized the same way)."""
    cfg = result.summary.get("config") or {}
    if "athlete" not in cfg:
        return None
    from ..models.anthropometry import de_leva_segment

    a = cfg["athlete"]
    overrides = {k: a[f"foot_{k}"] for k in ("length", "mass", "com_fraction", "radii") if a.get(f"foot_{k}")}
    foot = de_leva_segment(a["sex"], "foot", a["stature"], a["mass"], overrides)
    return float(foot.length), float(np.sqrt(6 * foot.inertia[2] / foot.mass))


def is_planar_result(result) -> bool:
    names = [str(n) for n in result["state_names"]]
    return "hip_angle" in names and "knee_angle" in names


def planar_angles(result) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee angles ``(α, β)`` of a planar result."""
    names = [str(n) for n in result["state_names"]]
    state = np.asarray(result["state"])
    return state[:, names.index("hip_angle")], state[:, names.index("knee_angle")]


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


@lru_cache(maxsize=None)
def _lie_function(name: str, *sizes: int):
    """The lie layer's ``name`` as a CasADi Function of numeric arguments: the same mathematics
    the models and transcriptions use, evaluated on numpy arrays (no second implementation)."""
    import casadi as ca

    from .. import lie

    args = [ca.SX.sym(f"a{i}", n) for i, n in enumerate(sizes)]
    return ca.Function(name, args, [getattr(lie, name)(*args)])


def _qmul(p, q) -> np.ndarray:
    """The Hamilton product :func:`kickocp.lie.qmul`, on numpy 4-vectors."""
    return np.asarray(_lie_function("qmul", 4, 4)(p, q)).ravel()


def rotate(q, v) -> np.ndarray:
    """Rotate ``v`` by the unit quaternion ``q`` (w, x, y, z): :func:`kickocp.lie.rotate` on numpy arrays."""
    return np.asarray(_lie_function("rotate", 4, 3)(q, v)).ravel()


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
    """A planar result lifted by Eq. 3.1 (:func:`kickocp.kicks.roundhouse.torus_configuration`,
    toward the config's roundhouse target; the thesis's by default) and drawn with the roundhouse model."""
    import casadi as ca

    from ..config import resolve
    from ..kicks.roundhouse import build_model, torus_configuration

    # Only the leg and the target matter; older results may lack keys added since (defaults then).
    cfg = resolve({"problem": "roundhouse_kick", "model": result.config["model"],
                   "target": result.config.get("target", {})})
    model = build_model(cfg)
    alpha, beta = planar_angles(result)
    q = torus_configuration(cfg, alpha, beta)
    qs = ca.SX.sym("q", model.nq)
    points = ca.Function("world_points", [qs], list(model.world_points(qs))).map(len(q))
    knee, foot = (np.asarray(p).T for p in points(q.T))
    t = np.asarray(result["t"], dtype=float)
    return LegTrack(t, np.zeros_like(knee), knee, foot, "planar kick mapped by Eq. 3.1")
