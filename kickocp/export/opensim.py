"""A kickocp result as an OpenSim model and motion: ``leg.osim``, ``kinematics.mot``,
``controls.sto``, ``markers.trc`` (docs/opensim.md).

The model is unit-free like kickocp's: the thesis kicks are in thesis units (g = 0.98, unit
lengths and masses); OpenSim reads every number as SI, which changes nothing in the mechanics.
OpenSim itself runs in a separate process (:mod:`kickocp.export.opensim_worker` says why).

The model file comes from the result alone (its ``geometry`` block: segments, joints, gravity,
torque bounds and convention). The motion is, by default, the solved torques integrated on a fine
uniform grid (``samples="replay"``), saved with the result at solve time (:mod:`kickocp.replay`):
read as saved, CasADi never imported; the model is rebuilt from the saved config only for another
spacing (``max_step``) or a result saved without it. Or the motion is the result's own samples
(``samples="result"``: nothing rebuilt).
"""

from __future__ import annotations

import atexit
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..result import Result
from ..schema import ConfigError
from .coordinates import GROUND_FROM_WORLD, CoordinateMap, xyz_from_matrix
from .files import atomic_path_write, write_storage, write_trc
from .motion import Motion, result_motion
from .trajectory import replayed_motion

MODEL, KINEMATICS, CONTROLS, MARKERS = "leg.osim", "kinematics.mot", "controls.sto", "markers.trc"
# Each segment hangs along -e3 of its body frame; the knee hinge (and the planar hip) is e2.
# A PinJoint turns about its frames' Z: frames rotated by R_x(-π/2) put that Z on e2.
HINGE_FRAME = (-math.pi / 2, 0.0, 0.0)
CYLINDER_FRAME = (math.pi / 2, 0.0, 0.0)  # an OpenSim Cylinder's axis is its frame's Y: put it on e3
WORKER = Path(__file__).with_name("opensim_worker.py")
ANSWER = "@@kickocp-opensim-answer@@"  # opensim_worker.ANSWER (the worker is never imported here)
GIMBAL_LOCK = 1e-3  # smallest |cos| of the middle X-Y-Z angle (the rate map's determinant) accepted
SAMPLES = ("replay", "result")  # the motion: the torques integrated on a fine grid, or the result's own samples


def opensim_available() -> bool:
    """Whether the opensim package is installed (cheap: nothing is imported)."""
    return importlib.util.find_spec("opensim") is not None


@lru_cache(maxsize=1)
def opensim_importable() -> bool:
    """Whether opensim imports in a fresh process (not in this one: see the worker's docstring)."""
    return opensim_available() and subprocess.run([sys.executable, "-c", "import opensim"], capture_output=True,
                                                  cwd=tempfile.gettempdir()).returncode == 0


class _Worker:
    """The OpenSim process of this kickocp process (``opensim_worker.py --serve``), started on the
    first request and answering every later one: a Python start and ``import opensim`` (about
    0.5 s of CPU) once, not once per request (a model, a check, a simulation each). Stopped when
    this process ends (its stdin closes); started again if it died."""

    def __init__(self):
        self.proc: subprocess.Popen | None = None
        self.stderr = None
        self.lock = threading.Lock()

    def start(self) -> subprocess.Popen:
        if self.proc is None or self.proc.poll() is not None:
            self.stderr = tempfile.TemporaryFile(mode="w+")  # read only if the process dies
            self.proc = subprocess.Popen([sys.executable, str(WORKER), "--serve"], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=self.stderr, text=True, bufsize=1)
        return self.proc

    def ask(self, command: str, request: dict) -> dict:
        with self.lock:
            proc = self.start()
            try:
                proc.stdin.write(json.dumps({"command": command, "cwd": os.getcwd(), **request}) + "\n")
                proc.stdin.flush()
                for line in proc.stdout:  # OpenSim's own lines first, then the answer's
                    if line.startswith(ANSWER):
                        answer = json.loads(line[len(ANSWER):])
                        if isinstance(answer, dict) and "__error__" in answer:
                            raise RuntimeError(f"OpenSim {command} failed: {answer['__error__']}")
                        return answer
            except BrokenPipeError:
                pass
            proc.wait()
            self.stderr.seek(0)
            raise RuntimeError(f"OpenSim {command} failed: {self.stderr.read().strip()[-2000:]}")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait()


_WORKER = _Worker()
atexit.register(_WORKER.stop)


def run_worker(command: str, **request) -> dict:
    """One request to OpenSim in its own process (a JSON answer); its error as a RuntimeError."""
    if not opensim_available():
        raise ConfigError("export --opensim needs the opensim package: pip install 'kickocp[opensim]'")
    return _WORKER.ask(command, request)


@dataclass
class Export:
    directory: Path
    files: dict[str, Path]
    motion: Motion
    coordinates: np.ndarray  # OpenSim coordinates on the motion's grid
    speeds: np.ndarray
    forces: np.ndarray  # generalized forces conjugate to the speeds (= the actuators' controls)
    coordinate_map: CoordinateMap  # from the result's geometry (no CasADi)
    result: Result | None = None

    @property
    def model_map(self) -> CoordinateMap:
        """The coordinate map on the result's leg rebuilt from its config (CasADi): what the
        checks against the model need (:mod:`.checks`), built on first use."""
        if self.coordinate_map.model is None:
            from ..replay import model_of

            rotor = next((kind for _, kind, _ in self.coordinate_map.joints if kind != "pin"), "gimbal")
            self.coordinate_map = CoordinateMap(model_of(self.result), rotor_joint=rotor)
        return self.coordinate_map


def actuator_name(coordinate: str) -> str:
    return f"{coordinate}_torque"


def _interval_product(A: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """The exact range of each component of ``A u`` over the box ``lower <= u <= upper``
    (an infinite bound times a zero coefficient counts as zero)."""
    with np.errstate(invalid="ignore"):
        ends = np.stack([A * lower, A * upper])
    ends = np.nan_to_num(ends, nan=0.0, posinf=np.inf, neginf=-np.inf)
    return ends.min(axis=0).sum(axis=1), ends.max(axis=0).sum(axis=1)


def _control_ranges(geometry: dict, cmap: CoordinateMap) -> list[tuple[float, float]]:
    """The actuators' control ranges from the problem's torque bounds (the result geometry's
    ``control_bounds``).

    The generalized forces are linear in the torques, F = A u (A: the geometry's
    ``control_force``, the torque convention), so each pin's range is exact by interval
    arithmetic (A = I for ``joint`` torques: the bounds themselves). A rotor hip's three forces
    are R F or Jᵀ F, F on unit vectors, so each is bounded by the largest |F| over the box (a box
    is not a box in a rotating frame).
    """
    box = geometry["control_bounds"]
    A = np.asarray(geometry["control_force"], float)
    lo, hi = _interval_product(A, np.asarray(box["lower"], float), np.asarray(box["upper"], float))
    ranges, start = [], 0
    for _, kind, coords in cmap.joints:
        k = len(coords)
        if kind == "pin":
            ranges.append((float(lo[start]), float(hi[start])))
        else:
            bound = float(np.sqrt(np.sum(np.maximum(np.abs(lo[start : start + k]), np.abs(hi[start : start + k])) ** 2)))
            ranges += [(-bound, bound)] * k
        start += k
    return ranges


def model_spec(problem: str, geometry: dict, cmap: CoordinateMap, coordinate_spans=None, start=None) -> dict:
    """Everything the OpenSim model of the leg of a result of ``problem`` is built from (plain
    numbers, from its ``geometry``); ``start``: the coordinates' and speeds' default values
    (zero: the leg hanging at rest)."""
    thigh, shank = geometry["segments"]
    spans = coordinate_spans or {}
    (hip, hip_kind, hip_coords), (knee, _, knee_coords) = cmap.joints

    values, speeds = start if start is not None else (np.zeros(len(cmap.coordinate_names)),) * 2
    defaults = dict(zip(cmap.coordinate_names, zip(map(float, values), map(float, speeds))))

    def ranges(coords):  # informational (not clamped): at least one turn each way, and the motion
        return [(min(float(spans.get(c, (0, 0))[0]), -2 * math.pi), max(float(spans.get(c, (0, 0))[1]), 2 * math.pi))
                for c in coords]

    return {
        "name": f"kickocp_{problem}",
        "credits": "kickocp export. Unit-free: the numbers are kickocp's (thesis units for the thesis kicks, "
                   "g = 0.98); OpenSim reads them as SI.",
        "gravity": [0.0, -float(geometry["gravity"]), 0.0],
        # The pelvis frame is kickocp's world frame; ground is Y-up (coordinates.GROUND_FROM_WORLD).
        "world_orientation": xyz_from_matrix(GROUND_FROM_WORLD).tolist(),
        "cylinder_orientation": list(CYLINDER_FRAME),
        "pelvis_radius": float(1.5 * max(s["radius"] for s in (thigh, shank))),
        "segments": [{"name": s["name"], "mass": float(s["mass"]), "com": [float(c) for c in s["com"]],
                      "inertia": [float(i) for i in s["inertia"]], "length": float(s["length"]), "radius": float(s["radius"])}
                     for s in (thigh, shank)],
        "joints": [
            # ball or gimbal: parent the world frame, child the thigh's body frame, R = R_x R_y R_z
            {"name": hip, "kind": hip_kind, "parent": "pelvis", "child": "thigh", "parent_location": [0.0, 0.0, 0.0],
             "orientation": list(HINGE_FRAME) if hip_kind == "pin" else [0.0, 0.0, 0.0],
             "coordinates": list(hip_coords), "ranges": ranges(hip_coords), "defaults": [defaults[c] for c in hip_coords]},
            {"name": knee, "kind": "pin", "parent": "thigh", "child": "shank",
             "parent_location": [0.0, 0.0, -float(thigh["length"])], "orientation": list(HINGE_FRAME),
             "coordinates": list(knee_coords), "ranges": ranges(knee_coords),
             "defaults": [defaults[c] for c in knee_coords]},
        ],
        "markers": [["knee", "thigh", [0.0, 0.0, -float(thigh["length"])]],
                    ["toe", "shank", [0.0, 0.0, -float(shank["length"])]]],
        "actuators": [{"name": actuator_name(c), "coordinate": c, "range": list(r)}
                      for c, r in zip(cmap.coordinate_names, _control_ranges(geometry, cmap))],
    }


def write_model(spec: dict, path) -> Path:
    return atomic_path_write(Path(path), lambda tmp: run_worker("build", **{**spec, "path": str(tmp)}))


def to_opensim(result: Result, directory, max_step: float | None = None, rotor_joint: str = "gimbal",
               samples: str = "replay") -> Export:
    """Write the four files of ``result`` into ``directory`` (each atomically) and return what
    was written with the arrays behind it. ``max_step``: the largest sample spacing (default
    :func:`kickocp.replay.default_spacing`: 0.002, or finer for kicks shorter than 2);
    ``rotor_joint``: how the roundhouse hip is exported (:data:`~.coordinates.ROTOR_JOINTS`);
    ``samples``: ``"replay"`` the torques integrated on that grid (:func:`~.trajectory.replayed_motion`:
    as saved, or the model rebuilt), ``"result"`` the result's own samples (:func:`~.motion.result_motion`)."""
    if samples not in SAMPLES:
        raise ConfigError(f"export: samples must be one of {', '.join(map(repr, SAMPLES))} (got {samples!r})")
    if samples == "result" and max_step is not None:
        raise ConfigError("export: --step sets the replayed motion's spacing; --samples result keeps the result's own")
    if not opensim_available():  # before any work
        raise ConfigError("export --opensim needs the opensim package: pip install 'kickocp[opensim]'")
    if not result.geometry or not result.geometry.get("control_bounds"):
        raise ConfigError(f"export: the result of {result.summary.get('problem', '?')} has no leg geometry to export")
    if not np.all(np.isfinite(result["state"])):
        raise ConfigError("export: the result has non-finite states (a diverged iterate): nothing to export")
    motion = replayed_motion(result, max_step) if samples == "replay" else result_motion(result)
    cmap = CoordinateMap(rotor_joint=rotor_joint, geometry=result.geometry)
    coords, speeds = cmap.to_opensim(motion.state, motion.velocity)
    if motion.generalized_force is not None:  # the model's own, saved with the replay
        forces = cmap.opensim_forces(motion.state, motion.generalized_force)
    else:
        forces = cmap.generalized_forces(motion.state, motion.control)
    for (name, kind, names), start in zip(cmap.joints, np.cumsum([0] + [len(j[2]) for j in cmap.joints])):
        if kind != "pin" and np.min(np.abs(np.cos(coords[:, start + 1]))) < GIMBAL_LOCK:
            raise ConfigError(f"export: the {name} passes within {GIMBAL_LOCK:g} of the X-Y-Z angles' singularity "
                              f"({names[1]} = ±π/2), where OpenSim's coordinates cannot follow it")
    spans = {n: (coords[:, i].min(), coords[:, i].max()) for i, n in enumerate(cmap.coordinate_names)}
    directory = Path(directory)
    files = {
        "model": write_model(model_spec(result.summary["problem"], result.geometry, cmap, spans, (coords[0], speeds[0])), directory / MODEL),
        "kinematics": write_storage(directory / KINEMATICS, "kinematics", motion.t, list(cmap.coordinate_names), coords),
        "controls": write_storage(directory / CONTROLS, "controls", motion.t,
                                  [actuator_name(n) for n in cmap.coordinate_names], forces),
        "markers": write_trc(directory / MARKERS, motion.t,
                             {"knee": motion.knee @ GROUND_FROM_WORLD.T, "toe": motion.toe @ GROUND_FROM_WORLD.T}),
    }
    return Export(directory, files, motion, coords, speeds, forces, cmap, result)
