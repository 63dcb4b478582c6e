"""``shared_solve(config)``: ``kickocp.solve(config)`` (any method), solved once per test run and
shared by every test and every pytest-xdist worker, also from a test module's own helpers (where
the ``shared_solve`` fixture of conftest.py cannot reach).

The first worker to ask solves and saves the result in the run's common folder (conftest.py's
``shared_solves_folder`` puts its path in the environment), under a lock and a name hashed from
the resolved config; the others wait for it and load it (a saved result loads bit for bit:
summary.json's floats round-trip, trajectory.npz is binary). Read-only: a test that changes the
result copies it.

:func:`offer` puts in a result another test has saved anyway (a ``kickocp solve`` on the command
line): the same solve of the same resolved config, its timings apart, so the first test to need it
loads it instead of solving again.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from pathlib import Path

from kickocp import load, resolve, solve
from kickocp.folders import digest
from kickocp.result import Result

FOLDER = "KICKOCP_TEST_SHARED_SOLVES"
_loaded: dict[str, Result] = {}  # this process's results, by the folders' hash of the resolved config


def shared_solve(config: dict) -> Result:
    cfg = resolve(config)
    key = digest(cfg)
    if key not in _loaded:
        shared = Path(os.environ[FOLDER])
        folder = shared / key
        with open(shared / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
            if not (folder / "summary.json").is_file():
                # saved without the dense replay (kickocp.replay: 0.1-0.25 s a result): a test that
                # exports one replays it then, as for a result of an earlier kickocp
                result = solve(cfg)
                result.deferred = None
                result.save(folder)
        _loaded[key] = load(folder)
    return _loaded[key]


def offer(folder) -> bool:
    """Share the result saved in ``folder`` (by the solve of the config it holds, with no ``--init``
    or ``--starts``) if no test has solved that config yet: copied whole, then renamed into place
    (a reader never sees half of it). Never waits: if another worker holds the config's lock (it
    is solving it), nothing is offered. True if the result was taken."""
    result = load(folder)
    if result.summary.get("status") not in ("solved", "failed"):
        return False
    key = digest(resolve(result.config))
    shared = Path(os.environ[FOLDER])
    target = shared / key
    with open(shared / f"{key}.lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        if target.exists():
            return False
        staging = shared / f"{key}.offered"
        shutil.rmtree(staging, ignore_errors=True)
        shutil.copytree(folder, staging)
        os.rename(staging, target)
    return True
