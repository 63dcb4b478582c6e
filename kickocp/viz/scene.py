"""The meshcat scene of a kick as a list of command dicts (meshcat's own wire format).

The same commands go to a live meshcat server (:mod:`.live`) or into a self-contained page
(:mod:`.html`); each is the ``lower()`` form meshcat-python sends, msgpack-encoded later.
Scene paths (under ``/meshcat/kick``): ``hip``, ``thigh``, ``knee``, ``shank``, ``foot`` move;
``path`` is the whole foot path, faint; ``trail/<k>`` are its segments, each shown once the
foot is halfway along it (a growing trail); ``target/*`` is the final pose, ghosted.

Animation: one keyframe per result node at wall time ``t / speed``, plus one repeated key
``hold`` seconds later so the loop rests on the target pose before it restarts.
"""

from __future__ import annotations

import math

import numpy as np
from meshcat import geometry as g
from meshcat.commands import SetObject, SetProperty, SetTransform
from meshcat.path import Path

from .kinematics import LegTrack, limb_orientations

ROOT = "/meshcat/kick"
LIMB_RADIUS = 0.055
JOINT_RADIUS = 0.085
FOOT_RADIUS = 0.09
COLORS = {"thigh": 0x3b6fb6, "shank": 0xe07b24, "joint": 0x333333, "foot": 0xc62828,
          "trail": 0xc62828, "target": 0x7a7a7a}
MAX_TRAIL_SEGMENTS = 240
FOREVER = float("inf")  # three.js LoopRepeat count: loop until the page closes


def _path(name: str) -> Path:
    return Path(tuple(p for p in f"{ROOT}/{name}".split("/") if p))  # "" is ROOT itself


def _translation(v) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = v
    return m


def _quat_matrix(q) -> np.ndarray:
    w, x, y, z = q
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return m


def _limb_object(length: float, color: int, opacity: float = 1.0, radius: float = LIMB_RADIUS) -> dict:
    """A cylinder from the group's origin along its local -e3 (the rest direction)."""
    cylinder = g.Mesh(g.Cylinder(length, radius), g.MeshPhongMaterial(color=color, opacity=opacity))
    lowered = cylinder.lower()
    # three.js cylinders lie along local y: turn y onto -e3 (a quarter turn about e1) and
    # shift the centre to -length/2 e3. three.js reads matrices column-major.
    offset = _translation([0.0, 0.0, -length / 2])
    offset[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    lowered["object"]["matrix"] = list(offset.T.flatten())
    return lowered


def _foot_object(track: LegTrack, color: int, opacity: float = 1.0) -> dict:
    """The pointed foot (athlete kicks) as a box in the shank's group: it ends at the toe,
    ``foot_box[0]`` long along the limb (local -e3), of square section ``foot_box[1]``."""
    length, side = track.foot_box
    lowered = g.Mesh(g.Box([side, side, length]), g.MeshPhongMaterial(color=color, opacity=opacity)).lower()
    offset = _translation([0.0, 0.0, -(track.shank_length - length / 2)])
    lowered["object"]["matrix"] = list(offset.T.flatten())  # three.js reads matrices column-major
    return lowered


def _foot_parts(name: str, track: LegTrack, color: int, opacity: float = 1.0) -> list[dict]:
    """The toe: a ball, small where the pointed foot is drawn (a child of the shank, so the
    shank's animation moves it)."""
    if getattr(track, "foot_box", None) is None:
        return [_set_object(f"{name}foot", _sphere(FOOT_RADIUS, color, opacity))]
    return [_set_object(f"{name}foot", _sphere(track.foot_box[1] / 2, color, opacity)),
            _set_object(f"{name}shank/pointed_foot", _foot_object(track, color, opacity))]


def _shank_drawn_length(track: LegTrack) -> float:
    """The shank's cylinder: to the toe, or to the ankle where the pointed foot's box goes on
    (the foot is thinner than the distal segment's cylinder: inside it, it would not show)."""
    return track.shank_length - (track.foot_box[0] if getattr(track, "foot_box", None) is not None else 0.0)


def _radius(track: LegTrack, limb: int) -> float:
    return LIMB_RADIUS if getattr(track, "radii", None) is None else track.radii[limb]


def _set_object(name: str, obj) -> dict:
    if isinstance(obj, dict):  # already lowered
        return {"type": "set_object", "object": obj, "path": _path(name).lower()}
    return SetObject(obj, path=_path(name)).lower()


def _sphere(radius, color, opacity=1.0):
    return g.Mesh(g.Sphere(radius), g.MeshPhongMaterial(color=color, opacity=opacity))


def _view_centre(track: LegTrack) -> np.ndarray:
    points = track.points()
    return (points.min(axis=0) + points.max(axis=0)) / 2


def _camera_commands(track: LegTrack) -> list[dict]:
    """Look across the final leg from above, at the middle of the motion.

    meshcat's orbit controls always look at the world origin, so the kick's root is shifted
    by ``-centre`` instead of moving the camera's target (see :func:`_environment`).
    """
    points = track.points()
    low, high = points.min(axis=0), points.max(axis=0)
    final = track.foot[-1] - track.hip[-1]
    final = final / max(np.linalg.norm(final), 1e-12)
    side = np.cross(final, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.array([0.0, 1.0, 0.0])
    direction = side / np.linalg.norm(side) + 0.5 * np.array([0.0, 0.0, 1.0]) - 0.3 * final
    direction /= np.linalg.norm(direction)
    radius = max(np.linalg.norm(high - low) / 2, 0.5)
    distance = 1.25 * radius / math.tan(math.radians(75) / 2)  # meshcat's default 75° fov
    a, b, c = distance * direction
    # The camera lives in meshcat's y-up "rotated" frame: scene (a, b, c) is (a, c, -b).
    return [SetProperty("position", [float(a), float(c), float(-b)],
                        Path(("Cameras", "default", "rotated", "<object>"))).lower()]


def _environment(track: LegTrack) -> list[dict]:
    centre = _view_centre(track)
    ground = float(min(track.foot[:, 2].min(), track.knee[:, 2].min())) - FOOT_RADIUS
    return [
        # Kick coordinates (hip at the origin) are those of the root: everything below
        # ROOT, animation keys included, stays in the result's world frame.
        SetTransform(_translation(-centre), _path("")).lower(),
        SetTransform(_translation([0.0, 0.0, ground - centre[2]]), Path(("Grid",))).lower(),
        SetProperty("visible", False, Path(("Axes",))).lower(),
        *_camera_commands(track),
    ]


def _static_pose(name: str, track: LegTrack, k: int, color: int, opacity: float) -> list[dict]:
    thigh_q = limb_orientations(track.hip, track.knee)[k]
    shank_q = limb_orientations(track.knee, track.foot)[k]
    thigh = _quat_matrix(thigh_q)
    thigh[:3, 3] = track.hip[k]
    shank = _quat_matrix(shank_q)
    shank[:3, 3] = track.knee[k]
    return [
        _set_object(f"{name}/thigh", _limb_object(track.thigh_length, color, opacity, _radius(track, 0))),
        SetTransform(thigh, _path(f"{name}/thigh")).lower(),
        _set_object(f"{name}/shank", _limb_object(_shank_drawn_length(track), color, opacity, _radius(track, 1))),
        SetTransform(shank, _path(f"{name}/shank")).lower(),
        *_foot_parts(f"{name}/", track, color, opacity),
        SetTransform(_translation(track.foot[k]), _path(f"{name}/foot")).lower(),
    ]


def _xyzw(q) -> list[float]:
    return [float(q[1]), float(q[2]), float(q[3]), float(q[0])]  # three.js quaternion order


def _track(name, kind, times, values) -> dict:
    def value(v):
        return bool(v) if kind == "boolean" else [float(x) for x in v]

    return {"name": f".{name}", "type": kind,
            "keys": [{"time": float(t), "value": value(v)} for t, v in zip(times, values)]}


def trail_segment(k: int) -> str:
    return f"trail/{k:04d}"


def trail_breaks(nodes: int, most: int = MAX_TRAIL_SEGMENTS) -> np.ndarray:
    """Node indices where trail segments start and end: every node, or at most ``most``
    segments for long results (each object costs about 1 kB of page)."""
    return np.unique(np.round(np.linspace(0, nodes - 1, min(nodes - 1, most) + 1)).astype(int))


def _clip(part: str, tracks) -> dict:
    # fps 1: key times are seconds (three.js scales key times by 1/fps).
    return {"path": _path(part).lower(),
            "clip": {"fps": 1, "name": "default", "tracks": [_track(n, k, t, v) for n, k, t, v in tracks]}}


def animation_command(track: LegTrack, speed: float = 1.0, hold: float = 0.5) -> dict:
    """The ``set_animation`` command: position/quaternion keyframes of every moving part."""
    if not speed > 0:
        raise ValueError(f"speed must be positive (got {speed})")
    times = (track.t - track.t[0]) / speed
    times = np.append(times, times[-1] + hold) if hold > 0 else times

    def held(values):
        values = [list(v) for v in values]
        return values + [values[-1]] if hold > 0 else values

    thigh_q = [_xyzw(q) for q in limb_orientations(track.hip, track.knee)]
    shank_q = [_xyzw(q) for q in limb_orientations(track.knee, track.foot)]
    parts = {
        "thigh": [("position", "vector3", times, held(track.hip)), ("quaternion", "quaternion", times, held(thigh_q))],
        "shank": [("position", "vector3", times, held(track.knee)), ("quaternion", "quaternion", times, held(shank_q))],
        "knee": [("position", "vector3", times, held(track.knee))],
        "foot": [("position", "vector3", times, held(track.foot))],
    }
    # Segment k (nodes a -> b) appears halfway between its last two nodes (a discrete track):
    # at a node time t_j exactly the segments with b <= j show, with no switch at t_j itself,
    # where the float32 key times of three.js would make the count depend on rounding. The
    # last key at the clip's end keeps every clip the same length, so all loop together.
    breaks = trail_breaks(len(track.t))
    for k, b in enumerate(breaks[1:]):
        appear = (times[b - 1] + times[b]) / 2
        parts[trail_segment(k)] = [("visible", "boolean", [0.0, appear, times[-1]], [False, True, True])]
    animations = [_clip(part, tracks) for part, tracks in parts.items()]
    return {"type": "set_animation", "animations": animations,
            "options": {"play": True, "repetitions": FOREVER}, "path": ""}


def kick_commands(track: LegTrack, speed: float = 1.0, hold: float = 0.5) -> list[dict]:
    """Every command of the animated scene, in the order they must be applied."""
    foot = np.asarray(track.foot, dtype=np.float32)
    path = g.Line(g.PointsGeometry(foot.T), g.LineBasicMaterial(color=COLORS["trail"], opacity=0.3))
    breaks = trail_breaks(len(foot))
    segments = [_set_object(trail_segment(k), g.Line(g.PointsGeometry(foot[a:b + 1].T),
                                                     g.LineBasicMaterial(color=COLORS["trail"])))
                for k, (a, b) in enumerate(zip(breaks[:-1], breaks[1:]))]
    commands = [
        *_environment(track),
        _set_object("hip", _sphere(JOINT_RADIUS, COLORS["joint"])),
        SetTransform(_translation(track.hip[0]), _path("hip")).lower(),
        _set_object("thigh", _limb_object(track.thigh_length, COLORS["thigh"], radius=_radius(track, 0))),
        _set_object("shank", _limb_object(_shank_drawn_length(track), COLORS["shank"], radius=_radius(track, 1))),
        _set_object("knee", _sphere(JOINT_RADIUS, COLORS["joint"])),
        *_foot_parts("", track, COLORS["foot"]),
        _set_object("path", path),
        *segments,
        *_static_pose("target", track, -1, COLORS["target"], 0.25),
        animation_command(track, speed, hold),
    ]
    return commands
