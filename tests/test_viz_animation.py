"""The animation's meshcat commands, read back from the HTML page (never its bytes)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from kickocp.viz.animation import HOLD_SECONDS, export_html
from kickocp.viz.html import read_commands
from kickocp.viz.kinematics import limb_orientations, rotate, track_from_result

MOVING = ("thigh", "shank", "knee", "foot")


def _animation(commands):
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    return {a["path"].removeprefix("/meshcat/kick/"): {t["name"][1:]: t for t in a["clip"]["tracks"]}
            for a in anim["animations"]}, anim


def _values(track):
    return np.array([k["value"] for k in track["keys"]]), np.array([k["time"] for k in track["keys"]])


def _wxyz(xyzw):
    return np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])


@pytest.fixture(params=["planar", "roundhouse"])
def kick(request, planar_result, roundhouse_result):
    return planar_result if request.param == "planar" else roundhouse_result


@pytest.mark.parametrize("speed", [1.0, 0.5])
def test_tracks_frames_duration(kick, speed, tmp_path):
    page = export_html(kick, tmp_path / "kick.html", speed=speed)
    parts, anim = _animation(read_commands(page))
    segments = {f"trail/{k:04d}" for k in range(len(kick["t"]) - 1)}
    assert set(parts) == set(MOVING) | segments
    assert anim["options"]["play"] and anim["options"]["repetitions"] == float("inf")  # loops
    t = kick["t"]
    expected_times = np.append(t / speed, t[-1] / speed + HOLD_SECONDS)
    for part, tracks in ((p, parts[p]) for p in MOVING):
        assert set(tracks) == ({"position"} if part in ("knee", "foot") else {"position", "quaternion"})
        for track in tracks.values():
            values, times = _values(track)
            assert len(times) == len(t) + 1  # one key per node, plus the hold on the target
            np.testing.assert_allclose(times, expected_times, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(values[-1], values[-2])
    duration = max(k["time"] for tracks in parts.values() for tr in tracks.values() for k in tr["keys"])
    assert duration == pytest.approx(t[-1] / speed + HOLD_SECONDS, abs=1e-12)


def test_every_frame_is_the_result(kick, tmp_path):
    """Limb groups rotate -e3 onto the limb; positions are the stored world positions."""
    parts, _ = _animation(read_commands(export_html(kick, tmp_path / "kick.html")))
    knee, foot = kick["knee_position"], kick["foot_position"]
    np.testing.assert_array_equal(_values(parts["foot"]["position"])[0][:-1], foot)
    np.testing.assert_array_equal(_values(parts["knee"]["position"])[0][:-1], knee)
    np.testing.assert_array_equal(_values(parts["shank"]["position"])[0][:-1], knee)
    l1 = np.linalg.norm(knee[0])
    l2 = np.linalg.norm(foot[0] - knee[0])
    thigh_q = _values(parts["thigh"]["quaternion"])[0]
    shank_q = _values(parts["shank"]["quaternion"])[0]
    for k in range(len(knee)):
        np.testing.assert_allclose(rotate(_wxyz(thigh_q[k]), [0, 0, -l1]), knee[k], atol=1e-9)
        np.testing.assert_allclose(knee[k] + rotate(_wxyz(shank_q[k]), [0, 0, -l2]), foot[k], atol=1e-9)
    # Final pose = the last node; ghosted target pose = the same final pose.
    np.testing.assert_allclose(_values(parts["foot"]["position"])[0][-1], foot[-1], atol=0)


def test_target_pose_is_final_pose(kick, tmp_path):
    commands = read_commands(export_html(kick, tmp_path / "kick.html"))
    transforms = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in commands if c["type"] == "set_transform"}
    np.testing.assert_allclose(transforms["/meshcat/kick/target/foot"][:3, 3], kick["foot_position"][-1], atol=1e-12)
    np.testing.assert_allclose(transforms["/meshcat/kick/target/shank"][:3, 3], kick["knee_position"][-1], atol=1e-12)
    l2 = np.linalg.norm(kick["foot_position"][0] - kick["knee_position"][0])
    shank = transforms["/meshcat/kick/target/shank"]
    np.testing.assert_allclose(shank[:3, :3] @ [0, 0, -l2] + shank[:3, 3], kick["foot_position"][-1], atol=1e-9)
    kinds = {c["path"]: c for c in commands if c["type"] == "set_object"}
    assert kinds["/meshcat/kick/target/thigh"]["object"]["materials"][0]["opacity"] < 1  # ghosted
    assert kinds["/meshcat/kick/path"]["object"]["object"]["type"] == "Line"


def test_trail_grows_with_the_foot(kick, tmp_path):
    """Segment k (foot k -> k+1) is hidden until the foot is halfway along it, then stays."""
    speed = 0.5
    commands = read_commands(export_html(kick, tmp_path / "kick.html", speed=speed))
    parts, _ = _animation(commands)
    objects = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}
    t, foot = kick["t"], kick["foot_position"]
    end = t[-1] / speed + HOLD_SECONDS
    for k in range(len(t) - 1):
        name = f"trail/{k:04d}"
        keys = parts[name]["visible"]["keys"]
        assert parts[name]["visible"]["type"] == "boolean"
        assert [key["value"] for key in keys] == [False, True, True]
        np.testing.assert_allclose([key["time"] for key in keys], [0.0, (t[k] + t[k + 1]) / 2 / speed, end], rtol=0, atol=1e-12)
        attributes = objects[f"/meshcat/kick/{name}"]["geometries"][0]["data"]["attributes"]
        ends = np.frombuffer(attributes["position"]["array"].data, dtype=np.float32).reshape(2, 3)
        np.testing.assert_allclose(ends, foot[k:k + 2], atol=1e-6)  # float32 vertex buffer


def test_limb_orientation_is_continuous(roundhouse_result):
    track = track_from_result(roundhouse_result)
    q = limb_orientations(track.knee, track.foot)
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0.95)  # no flips between keyframes


def test_page_is_self_contained(planar_result, tmp_path):
    page = export_html(planar_result, tmp_path / "kick.html")
    text = page.read_text(encoding="utf-8")
    assert page.stat().st_size < 5e6
    # No resource is loaded from anywhere: no src/href attributes on any loading tag ...
    assert not re.findall(r"<(?:script|link|img|iframe|source|video|audio)\b[^>]*\b(?:src|href)\s*=", text, re.I)
    # ... and the only URLs in the text are the XHTML namespace (an identifier three.js passes
    # to document.createElementNS, never fetched) and the default of the bundle's
    # Viewer.connect(), which the page's own script never calls.
    urls = set(re.findall(r"\b(?:https?|wss?|ftp)://[^\s\"'<>)]*", text, re.I))
    assert urls <= {"http://www.w3.org/1999/xhtml", "ws://${location.host}`"}, urls
    own_script = text.rsplit("<script>", 1)[1]
    assert "MeshCat.Viewer(" in own_script and "connect(" not in own_script


def test_atomic_write_replaces(planar_result, tmp_path):
    target = tmp_path / "kick.html"
    target.write_text("old")
    export_html(planar_result, target)
    assert target.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kick.html"]


def test_bad_speed(planar_result, tmp_path):
    with pytest.raises(ValueError):
        export_html(planar_result, tmp_path / "kick.html", speed=0)


def test_long_result_stays_small(planar_result, tmp_path):
    """A 2000-interval result (resampled from the solved one) still makes a page < 5 MB."""
    from kickocp.result import Result
    from kickocp.viz.scene import MAX_TRAIL_SEGMENTS

    t = np.linspace(0, planar_result["t"][-1], 2001)
    arrays = {name: np.column_stack([np.interp(t, planar_result["t"], col) for col in planar_result[name].T])
              for name in ("knee_position", "foot_position")}
    long = Result(planar_result.summary, dict(planar_result.arrays, t=t, **arrays))
    page = export_html(long, tmp_path / "kick.html")
    assert page.stat().st_size < 5e6
    commands = read_commands(page)
    parts, _ = _animation(commands)
    segments = sorted(p for p in parts if p.startswith("trail/"))
    assert len(segments) == MAX_TRAIL_SEGMENTS
    assert len(parts["foot"]["position"]["keys"]) == len(t) + 1
    # The segments join up into the whole foot path.
    objects = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}
    points = [np.frombuffer(objects[f"/meshcat/kick/{s}"]["geometries"][0]["data"]["attributes"]["position"]["array"].data,
                            dtype=np.float32).reshape(-1, 3) for s in segments]
    joined = np.vstack([points[0]] + [p[1:] for p in points[1:]])
    np.testing.assert_allclose(joined, arrays["foot_position"], atol=1e-6)


def _cli(*args):
    import os
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "kickocp", *args], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=os.getcwd()))


def test_animate_html_cli(planar_dir, tmp_path):
    done = _cli("animate", str(planar_dir), "--html", str(tmp_path / "k.html"), "--speed", "0.25")
    assert done.returncode == 0, done.stderr
    parts, _ = _animation(read_commands(tmp_path / "k.html"))
    t1 = max(k["time"] for k in parts["foot"]["position"]["keys"]) - HOLD_SECONDS
    from kickocp import load

    assert t1 == pytest.approx(4 * load(planar_dir).final_time)


def test_animate_cli_bad_input(planar_result, tmp_path):
    from kickocp.result import Result

    for args in (["--speed", "0"], ["--speed", "-1"]):
        bad = _cli("animate", "nowhere", *args)
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1
    old = Result(planar_result.summary, {k: v for k, v in planar_result.arrays.items() if k != "foot_position"})
    old.save(tmp_path / "old")
    bad = _cli("animate", str(tmp_path / "old"), "--html", str(tmp_path / "k.html"))
    assert bad.returncode == 2 and "foot_position" in bad.stderr and bad.stderr.count("\n") == 1
