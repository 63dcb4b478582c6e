"""Real-time re-planning of an athlete kick at a moving target, in closed loop (docs/replan.md).

:mod:`.ocp` the re-planning NLP (one structure: the measured state and the target are data),
:mod:`.rti` the real-time iteration and the full re-solve, :mod:`.targets` the target motions,
:mod:`.loop` the plant and the closed loop, :mod:`.setup` the offline plan and what runs share,
:mod:`.episode` one target path and the loops facing it, :mod:`.run` the command (files),
:mod:`.figure` its figure, :mod:`.cli` its printout,
:mod:`.study` many seeded runs on Dask.
"""

from __future__ import annotations


def replan(config, out=None, runs: int | None = None, workers: int | None = None, log=None) -> dict:
    """Run the closed loop of ``config`` (a dict or a TOML path); write ``out`` if given; the
    figures of replan.json (or of the study, with ``runs``)."""
    from .run import replan as _replan

    return _replan(config, out=out, runs=runs, workers=workers, log=log)


__all__ = ["replan"]
