"""A closed-loop re-planning run (kickocp replan) as a meshcat animation with its moving target.

The leg is drawn by :func:`~kickocp.viz.scene.kick_commands` (the same scene as ``kickocp
animate``); added: ``moving_target`` (a sphere keyed to the target's position at every plant
sample, so it jumps or wanders as the controller saw it) and ``target_track`` (the target's
whole path, faint). Keys share the leg's times, so the two move together.
"""

from __future__ import annotations

import numpy as np
from meshcat import geometry as g

from .kinematics import LegTrack
from .scene import _clip, _set_object, _sphere, kick_commands

TARGET_RADIUS = 0.04
TARGET_COLOR = 0x2e7d32


def moving_target_commands(track: LegTrack, target: np.ndarray, speed: float = 1.0, hold: float = 0.5) -> list[dict]:
    """The leg's animated scene plus the target, ``target`` (n, 3) at the track's times."""
    target = np.asarray(target, float)
    if target.shape != (len(track.t), 3):
        raise ValueError(f"the target needs one position per track sample: {target.shape} for {len(track.t)} samples")
    commands = kick_commands(track, speed, hold)
    animation = commands.pop()
    times = (track.t - track.t[0]) / speed
    positions = [list(map(float, p)) for p in target]
    if hold > 0:
        times, positions = np.append(times, times[-1] + hold), positions + [positions[-1]]
    animation["animations"].append(_clip("moving_target", [("position", "vector3", times, positions)]))
    line = g.Line(g.PointsGeometry(np.asarray(target, np.float32).T), g.LineBasicMaterial(color=TARGET_COLOR, opacity=0.5))
    return [*commands, _set_object("moving_target", _sphere(TARGET_RADIUS, TARGET_COLOR, 0.8)),
            _set_object("target_track", line), animation]


def write_replan_html(path, track: LegTrack, target: np.ndarray, caption: str, speed: float = 0.25) -> "Path":
    """One self-contained page (:func:`~kickocp.viz.html.write_html`), played at ``speed``."""
    from .html import write_html

    commands = moving_target_commands(track, target, speed)
    kick_end = float(track.t[-1] - track.t[0]) / speed
    meta = {"problem": track.label, "speed": speed, "kick_end": kick_end, "frames": len(track.t),
            "final_target": [float(v) for v in np.asarray(target)[-1]]}
    return write_html(path, commands, f"kickocp replan: {track.label}", caption, meta)
