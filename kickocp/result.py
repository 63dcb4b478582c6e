"""Results: what a solve produced, saved atomically as summary.json + trajectory.npz.

A result describes itself: summary.json carries ``schema_version`` (:data:`SCHEMA_VERSION`;
the file's layout is the JSON Schema shipped beside this module, :data:`SCHEMA_FILE`) and a
``geometry`` block written at solve time (:mod:`kickocp.kicks.geometry`), so the views and the
export read a result alone. Nothing here imports CasADi or the config: a result of the
previous layout (no ``schema_version``) is completed from its saved config at the edge
(:mod:`kickocp.legacy`), which builds its problem.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import threading
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

SUMMARY = "summary.json"
TRAJECTORY = "trajectory.npz"
#: The layout of summary.json this kickocp writes. 1: the layout before it was versioned (no
#: ``schema_version``, no ``geometry``); 2: ``geometry`` added. A newer version is refused.
SCHEMA_VERSION = 2
SCHEMA_FILE = Path(__file__).with_name("result.schema.json")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic_write(path: Path, write):
    """Write through a temporary file in the same folder, then rename over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would make results private
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _write_durably(folder: Path, writers: dict) -> None:
    """Write each file of ``writers`` (name -> write(fh)) into ``folder``, a fresh folder no
    reader sees yet (kickocp.folders.replace_folder renames it into place whole: that is the
    atomic step), and flush them all to disk before returning. The fsyncs run concurrently: the
    file system commits them together (measured here: two files 1.9 ms, against 12 ms one after
    the other, which was a whole ``kickocp solve``'s 2 %)."""
    handles = []
    try:
        for name, write in writers.items():
            handles.append(open(folder / name, "wb"))
            write(handles[-1])
            handles[-1].flush()
        errors = []

        def sync(fh):
            try:
                os.fsync(fh.fileno())
            except OSError as exc:
                errors.append(exc)

        others = [threading.Thread(target=sync, args=(fh,)) for fh in handles[1:]]
        for thread in others:
            thread.start()
        sync(handles[0])
        for thread in others:
            thread.join()
        if errors:
            raise errors[0]
    finally:
        for fh in handles:
            fh.close()


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(value, np.integer):
        return int(value)
    return value


@dataclass
class Result:
    """A solve's outcome. ``status`` is ``"solved"`` only when the solver converged."""

    summary: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    #: Arrays computed only when they are needed, by :meth:`complete` (a solve's dense replay,
    #: :func:`kickocp.replay.defer`: what ``kickocp export`` reads, too costly for every solve).
    deferred: Callable[[], dict[str, np.ndarray]] | None = field(default=None, repr=False, compare=False)

    @property
    def status(self) -> str:
        return self.summary["status"]

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def cost(self) -> float:
        return self.summary["cost"]

    @property
    def final_time(self) -> float:
        return self.summary["final_time"]

    @property
    def config(self) -> dict:
        return self.summary["config"]

    @property
    def geometry(self) -> dict | None:
        """What the kick looks like (:mod:`kickocp.kicks.geometry`); None for a problem without one."""
        return self.summary.get("geometry")

    def __getitem__(self, name) -> np.ndarray:
        return self.arrays[name]

    def complete(self) -> "Result":
        """The deferred arrays computed (once) and added to :attr:`arrays`; returns ``self``."""
        if self.deferred is not None:
            deferred, self.deferred = self.deferred, None
            self.arrays.update(deferred())
        return self

    @property
    def primary_arrays(self) -> dict[str, np.ndarray]:
        """The arrays without the dense replay (:data:`REPLAY_ARRAYS`, derived from them)."""
        return {name: a for name, a in self.arrays.items() if name not in REPLAY_ARRAYS}

    def save(self, directory, extra_files: dict | None = None) -> Path:
        """Write summary.json and trajectory.npz into a fresh folder that replaces ``directory``
        whole (kickocp.folders.replace_folder): nothing of an older result stays beside them.
        ``extra_files`` (name -> write(fh)) go into the same folder, as durably and in the same
        rename (a study point's warm start, kickocp.studies.worker)."""
        from .folders import replace_folder

        summary = {"schema_version": SCHEMA_VERSION, **{k: v for k, v in self.summary.items() if k != "schema_version"}}
        text = json.dumps(_jsonable(summary), indent=2) + "\n"  # fails before anything is touched
        self.complete()

        def fill(folder):
            _write_durably(folder, {TRAJECTORY: lambda fh: np.savez(fh, **self.arrays),
                                    SUMMARY: lambda fh: fh.write(text.encode()), **(extra_files or {})})

        return replace_folder(directory, fill)


def _unjson(value):
    if isinstance(value, dict):
        return {k: _unjson(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_unjson(v) for v in value]
    if value in ("inf", "-inf", "nan"):
        return float(value)
    return value


class ResultFileError(ValueError):
    """A result folder whose files are damaged or do not belong together (truncated, edited)."""


# What every result's summary has, the arrays sampled on each time grid (same number of rows),
# and the dimensions of the arrays that solves, replays and figures read.
SUMMARY_KEYS = {"status": str, "problem": str, "final_time": (int, float), "config": dict}
#: The dense replay (:mod:`kickocp.replay`): the solved torques integrated on a fine uniform grid
#: and what OpenSim's files need at its samples, saved with a solve's result.
REPLAY_ARRAYS = ("replay_t", "replay_state", "replay_control", "replay_velocities", "replay_generalized_force",
                 "replay_knee_position", "replay_foot_position", "replay_node_indices")
SAMPLED_ON = {"t": ("state", "hamiltonian", "velocities", "knee_position", "foot_position"), "t_control": ("control",),
              "replay_t": REPLAY_ARRAYS[1:-1]}
NDIM = {"t": 1, "t_control": 1, "state": 2, "control": 2, "hamiltonian": 2, "velocities": 2, "knee_position": 2,
        "foot_position": 2, "replay_node_indices": 1, "replay_t": 1, **{name: 2 for name in REPLAY_ARRAYS[1:-1]}}


def load(directory, upgrade: Callable[[Result], Result] | None = None) -> Result:
    """Load a result written by :meth:`Result.save`; a damaged folder raises :class:`ResultFileError`.
    A result of the previous layout (no ``schema_version``) is completed by ``upgrade`` (the edge's,
    :func:`kickocp.legacy.upgrade`, which rebuilds its problem from its saved config), or refused."""
    directory = Path(directory)
    summary_path = directory / SUMMARY
    if not summary_path.is_file():
        raise FileNotFoundError(f"no {SUMMARY} in {directory}: not a kickocp result folder")
    try:
        summary = json.loads(summary_path.read_bytes())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ResultFileError(f"{summary_path} is not valid JSON ({exc})") from None
    if not isinstance(summary, dict):
        raise ResultFileError(f"{summary_path} is not a JSON object")
    missing = [key for key in SUMMARY_KEYS if key not in summary]
    if missing:
        raise ResultFileError(f"{summary_path} lacks {', '.join(missing)}")
    for key, kind in SUMMARY_KEYS.items():
        if not isinstance(summary[key], kind) or isinstance(summary[key], bool):
            raise ResultFileError(f"{summary_path}: {key} is {type(summary[key]).__name__} {summary[key]!r}"[:200])
    try:
        with np.load(directory / TRAJECTORY, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError) as exc:  # not FileNotFoundError: says itself
        raise ResultFileError(f"{directory / TRAJECTORY} is not a readable .npz ({exc})") from None
    for name, ndim in NDIM.items():
        if name in arrays and (arrays[name].dtype.kind not in "fiu" or arrays[name].ndim != ndim):
            raise ResultFileError(f"{directory / TRAJECTORY}: {name} is {arrays[name].dtype} of shape "
                                  f"{arrays[name].shape}, not {ndim}-dimensional numbers")
    for grid, names in SAMPLED_ON.items():
        for name in names:
            if grid in arrays and name in arrays and len(arrays[name]) != len(arrays[grid]):
                raise ResultFileError(f"{directory / TRAJECTORY}: {name} has {len(arrays[name])} rows, "
                                      f"{grid} has {len(arrays[grid])}")
    version = summary.get("schema_version", 1)
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= SCHEMA_VERSION:
        raise ResultFileError(f"{summary_path}: schema_version {version!r} is not one this kickocp {_version()} reads "
                              f"(1 to {SCHEMA_VERSION}): written by a newer kickocp?"[:200])
    result = Result(_unjson(summary), arrays)
    if version == SCHEMA_VERSION:
        return result
    if upgrade is None:
        raise ResultFileError(f"{summary_path}: a result of the previous layout (schema_version {version}): "
                              "load it with kickocp.load or the command line, which complete it from its config")
    return upgrade(result)


def _version() -> str:
    from ._version import __version__

    return __version__


def distinct_optima(entries: list[dict], rel: float = 1e-6) -> list[dict]:
    """Solved starts grouped by cost and t1 (equal to ``rel``), cheapest first."""
    optima: list[dict] = []
    for e in sorted((e for e in entries if e["status"] == "solved"), key=lambda e: e["cost"]):
        for o in optima:
            if abs(o["cost"] - e["cost"]) <= rel * abs(o["cost"]) and abs(o["final_time"] - e["final_time"]) <= 1e-4 * o["final_time"]:
                o["starts"].append(e["start"])
                break
        else:
            optima.append({"cost": e["cost"], "final_time": e["final_time"], "final_knee_rate": e["final_knee_rate"],
                           "knee_rate_at_bound": e.get("knee_rate_at_bound", False), "starts": [e["start"]]})
    return optima
