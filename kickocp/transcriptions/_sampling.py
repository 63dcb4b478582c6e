"""A returned trajectory at a fine sampling: each interval re-integrated from its node.

The states between the nodes are those of the trajectory's own controls (the transcription's
control basis on each interval) integrated by CVODES from the interval's start node; what a
constraint does between the points where the transcription enforced it is read off these.
"""

from __future__ import annotations

import numpy as np

from ..integrators import ReferenceIntegrator


def dense_trajectory(problem, transcription, arrays, per_interval: int = 20):
    """``(t, states, controls)`` at ``per_interval`` equal steps of every interval, the start node
    first; the controls are the interval's (right-continuous at each node)."""
    t, state = np.asarray(arrays["t"], float), np.asarray(arrays["state"], float)
    coeffs = np.asarray(arrays["interval_controls"], float)
    N, h = len(t) - 1, (t[-1] - t[0]) / (len(t) - 1)
    grid = np.arange(1, per_interval + 1) / per_interval
    reference = ReferenceIntegrator(problem.dynamics, transcription.control_basis())
    xs, us = reference.samples(state[:-1], coeffs, h, grid)
    u0 = np.einsum("kud,d->ku", coeffs, np.asarray(transcription.control_basis()(0.0)).ravel())
    times = np.concatenate([[t[0]], (t[:-1, None] + h * grid[None, :]).ravel()])
    states = np.vstack([state[:1], xs.reshape(N * per_interval, -1)])
    controls = np.vstack([u0[:1], us.reshape(N * per_interval, -1)])
    return times, states, controls
