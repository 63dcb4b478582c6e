"""The athlete kicks' start strategy with its starts as tasks on the Dask engine.

``kickocp.athlete_starts.solve_athlete(cfg, parallel=...)`` solves the starts that do not depend on
each other at once (the wind-ups; the roundhouse's kick styles ``workers`` at a time, the stop rule
applied to their results in order): :func:`dask_starts` is that ``parallel`` on a Dask client
(:func:`kickocp.studies.engine.open_client`), :func:`solve_on_workers` the whole default solve (the
strategy, the mesh levels where the config asks for them, the sensitivities) on a local cluster of
``workers`` processes. The answer is the sequential strategy's: the same starts, the same optimum.
"""

from __future__ import annotations

from ..athlete_starts import solve_athlete, solve_start
from .engine import open_client


def dask_starts(client, workers: int):
    """``parallel(tasks) -> results`` for :func:`kickocp.athlete_starts.solve_athlete`: each
    ``(config, guess)`` task solved by :func:`kickocp.athlete_starts.solve_start` on a worker."""

    def run(tasks):
        futures = client.map(solve_start, [c for c, _ in tasks], [g for _, g in tasks], pure=False)
        return client.gather(futures)

    run.workers = workers
    return run


def solve_on_workers(config, workers: int = 2, scheduler: str = "", progress: bool = False):
    """``kickocp.solve(config)`` of an athlete kick with its start strategy's solves on ``workers``
    Dask worker processes (or the cluster at ``scheduler``); the levels after the first and the
    sensitivities run here, as in ``kickocp solve``."""
    from ..methods import solve

    client, cluster = open_client(scheduler, workers)
    try:
        parallel = dask_starts(client, workers)
        return solve(config, progress=progress, strategy_options={"parallel": parallel})
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
