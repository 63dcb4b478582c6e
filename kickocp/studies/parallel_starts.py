"""The athlete kicks' start strategy with its starts as tasks on the Dask engine.

``kickocp.athlete_starts.solve_athlete(cfg, parallel=...)`` solves the starts that do not depend on
each other at once (the wind-ups; the roundhouse's kick styles ``workers`` at a time, the stop rule
applied to their results in order): :func:`dask_starts` is that ``parallel`` on a Dask client
(:func:`kickocp.studies.engine.open_client`), :func:`solve_on_workers` the whole default solve (the
strategy, the mesh levels where the config asks for them, the sensitivities) on a local cluster of
``workers`` processes. The answer is the sequential strategy's: the same starts, the same optimum.

Each worker solves the starts of one problem on one NLP (:class:`kickocp.direct.ColdStarts`, kept
per problem for the worker's lifetime, as the sequential strategy keeps one): the build is paid
once per worker, not once per start. ``kickocp solve --workers W`` runs this.
"""

from __future__ import annotations

import json
from collections import OrderedDict

from ..athlete_starts import solve_athlete
from .engine import open_client
from .worker import kept

# The worker process's NLPs, one per problem (a problem's starts share it: kickocp.direct.ColdStarts,
# each result bit for bit a solve of its own); a worker runs one task at a time (threads_per_worker=1).
MAX_PROBLEMS = 4
_STARTS: OrderedDict[str, object] = OrderedDict()


def solve_start_here(config: dict, guess):
    """One start (``config`` resolved, from ``guess``) on this worker's NLP of that problem."""
    from ..direct import ColdStarts
    from ..spec import as_spec

    key = json.dumps(config, sort_keys=True, default=str)
    starts, _ = kept(_STARTS, key, lambda: ColdStarts(as_spec(config)), MAX_PROBLEMS)
    return starts.solve(guess)


def dask_starts(client, workers: int):
    """``parallel(tasks) -> results`` for :func:`kickocp.athlete_starts.solve_athlete`: each
    ``(config, guess)`` task solved by :func:`solve_start_here` on a worker."""

    def run(tasks):
        futures = client.map(solve_start_here, [c for c, _ in tasks], [g for _, g in tasks], pure=False)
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
