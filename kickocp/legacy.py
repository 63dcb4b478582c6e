"""Results of the previous layout (``schema_version`` 1), completed at the edge.

Their saved config is parsed as the edge parses every config (kickocp.config: the legacy keys
of other problems dropped, resolved), and what such a result did not store is derived from its
problem: the geometry, and the outputs added since (the planar kick's Eq. 3.1 lift). The API's
:func:`kickocp.load` and the command line load results through :func:`load`; below the edge
:func:`kickocp.result.load` refuses such a result in one line.
"""

from __future__ import annotations

import numpy as np

from .config import ConfigError, from_saved, resolve
from .kicks import build_problem
from .result import SCHEMA_VERSION, Result, ResultFileError
from .result import load as load_current


def load(directory) -> Result:
    """:func:`kickocp.result.load`, a result of the previous layout completed (:func:`upgrade`)."""
    return load_current(directory, upgrade=upgrade)


def upgrade(result: Result) -> Result:
    """A result of the previous layout in this one; a config that no longer builds is refused in
    one line (:class:`kickocp.result.ResultFileError`)."""
    summary = dict(result.summary)
    summary["config"] = from_saved(summary["config"])  # earlier layouts' keys of other problems dropped
    try:
        problem = build_problem(resolve(summary["config"]))
    except ConfigError as exc:
        raise ResultFileError(f"a result of the previous layout whose config no longer builds ({exc})") from None
    summary["geometry"] = problem.geometry
    arrays = dict(result.arrays)
    if "state" in arrays and np.asarray(arrays["state"]).ndim == 2:
        state = np.asarray(arrays["state"], float)
        for name, fn in problem.outputs.items():
            if name not in arrays and state.shape[1] == fn.size1_in(0):
                arrays[name] = np.asarray(fn.map(len(state))(state.T)).T
    summary["schema_version"] = SCHEMA_VERSION
    return Result(summary, arrays)
