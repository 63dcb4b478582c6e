"""``kickocp animate``: a result as a looping meshcat animation, live or as one HTML file."""

from __future__ import annotations

import signal
import time
from pathlib import Path

from .kinematics import track_from_result
from .scene import kick_commands

HOLD_SECONDS = 0.5  # rest on the target pose before the loop restarts


def scene_for(result, speed: float = 1.0, hold: float = HOLD_SECONDS):
    """The commands and a description (``meta``) of the animation of ``result``."""
    if not speed > 0:
        raise ValueError(f"speed must be positive (got {speed})")
    track = track_from_result(result)
    t1 = float(track.t[-1] - track.t[0])
    meta = {
        "problem": result.summary.get("problem", ""), "status": result.summary.get("status", ""),
        "final_time": t1, "speed": speed, "hold": hold, "frames": len(track.t),
        "kick_end": t1 / speed, "duration": t1 / speed + hold,
        "final_foot": [float(x) for x in track.foot[-1]],
    }
    return kick_commands(track, speed, hold), meta


def caption(meta: dict) -> str:
    status = "" if meta["status"] == "solved" else f" [{meta['status'].upper()}]"
    return (f"{meta['problem']}{status}: t1 = {meta['final_time']:.4g} s, "
            f"played at {meta['speed']:g}x")


def export_html(result, path, speed: float = 1.0) -> Path:
    from .html import write_html

    commands, meta = scene_for(result, speed)
    return write_html(path, commands, f"kickocp: {meta['problem']}", caption(meta), meta)


def serve(result, speed: float = 1.0, seconds: float | None = None, announce=print) -> None:
    """Play ``result`` on a fresh meshcat server until Ctrl-C/SIGTERM (or ``seconds``).

    The browser loops the animation by itself; this process only keeps the server alive and
    stops it (its whole process group) on the way out.
    """
    from .live import MeshcatServer

    commands, meta = scene_for(result, speed)

    def terminate(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        with MeshcatServer() as server:
            server.send_all(commands)
            announce(f"{caption(meta)}\nopen {server.web_url}  (meshcat server pid {server.process.pid}; Ctrl-C to stop)")
            deadline = None if seconds is None else time.monotonic() + seconds
            while deadline is None or time.monotonic() < deadline:
                time.sleep(0.2)
    finally:
        signal.signal(signal.SIGTERM, previous)
