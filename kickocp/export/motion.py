"""A result's motion as the export writes it, and the motion on the result's own samples.

:func:`result_motion` reads the result alone (its states, body velocities, knee and foot
positions and control samples, all written at solve time): no model is rebuilt and CasADi is
not imported, so ``kickocp export --samples result`` runs where only the result is at hand. The
default export instead writes the solved torques integrated on a fine uniform grid, saved with the
result (:func:`kickocp.export.trajectory.replayed_motion`; CasADi only for a result without it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..result import Result
from ..schema import ConfigError


@dataclass
class Motion:
    t: np.ndarray
    state: np.ndarray  # (n, nx) kickocp states
    control: np.ndarray  # (n, nu) kickocp torques; at a node the mean of both sides (kickocp.replay)
    knee: np.ndarray  # (n, 3) world positions
    toe: np.ndarray
    node_indices: list[int]
    velocity: np.ndarray | None = None  # (n, nv) body velocities
    generalized_force: np.ndarray | None = None  # (n, nv) the model's generalized forces (a replay carries them)


RESULT_ARRAYS = ("t", "state", "t_control", "control", "velocities", "knee_position", "foot_position")


def result_motion(result: Result) -> Motion:
    """The motion on the result's own samples (its nodes; an indirect or a simulated result's
    time grid): states, velocities and marker positions as saved, the torques at those times
    read from the result's control samples (linear between them). As fine as the result is:
    OpenSim's spline accelerations of a coarse mesh are coarse, which the replayed motion is not."""
    missing = [name for name in RESULT_ARRAYS if name not in result.arrays]
    if missing:
        raise ConfigError(f"export: the result lacks {', '.join(missing)} (written by an older kickocp?): "
                          "export it with --samples replay")
    t = np.asarray(result["t"], float)
    spacing = np.diff(t)
    if len(t) < 2 or not np.allclose(spacing, spacing[0], rtol=1e-9, atol=0):
        raise ConfigError("export needs a result on a uniform time grid (every kickocp solve has one)")
    t_control, control = np.asarray(result["t_control"], float), np.atleast_2d(np.asarray(result["control"], float))
    if np.array_equal(t_control, t):
        at_t = control.copy()
    else:
        at_t = np.column_stack([np.interp(t, t_control, control[:, j]) for j in range(control.shape[1])])
    return Motion(t, np.asarray(result["state"], float), at_t, np.asarray(result["knee_position"], float),
                  np.asarray(result["foot_position"], float), list(range(len(t))), np.asarray(result["velocities"], float))
