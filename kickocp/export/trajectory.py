"""A result's motion on a uniform time grid: the solved torques integrated accurately
(:mod:`kickocp.replay`).

A result saved by a solve carries that replay at the default spacing (its ``replay_*`` arrays):
it is read as saved, and neither the model nor CasADi is loaded. Another spacing (``--step``),
a result saved without it (an earlier kickocp, a study point) or one only in memory is
replayed here, on the model rebuilt from the saved config (CasADi).
"""

from __future__ import annotations

import numpy as np

from ..result import REPLAY_ARRAYS, Result
from .motion import Motion


def replayed_motion(result: Result, max_step: float | None = None) -> Motion:
    """The motion of ``result`` sampled every ``h / ceil(h / max_step)`` (``h`` its node spacing,
    ``max_step`` by default :func:`kickocp.replay.default_spacing`): the saved replay where it
    is the one asked for, else integrated now."""
    if max_step is None:
        result.complete()  # a result in memory: its deferred replay, if it has one
        if all(name in result.arrays for name in REPLAY_ARRAYS):
            return motion_of(result.arrays)
    from ..replay import dense_replay, model_of  # the model rebuilt from the saved config: CasADi

    return motion_of(dense_replay(result, model_of(result), max_step))


def uniform_motion(result: Result, model, max_step: float | None = None) -> Motion:
    """The motion of ``result`` replayed on ``model`` now (:func:`kickocp.replay.dense_replay`)."""
    from ..replay import dense_replay

    return motion_of(dense_replay(result, model, max_step))


def motion_of(arrays: dict) -> Motion:
    """The :class:`Motion` of a dense replay's arrays (:data:`kickocp.result.REPLAY_ARRAYS`)."""
    get = {name.removeprefix("replay_"): np.asarray(arrays[name]) for name in REPLAY_ARRAYS}
    return Motion(get["t"], get["state"], get["control"], get["knee_position"], get["foot_position"],
                  [int(i) for i in get["node_indices"]], get["velocities"], get["generalized_force"])
