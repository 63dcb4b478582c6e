"""The kicks as optimal-control problems: the only package that knows both legs and OCPs.

Each kick is a function ``resolved config -> OptimalControlProblem`` registered in
:data:`PROBLEMS` under the config's ``problem`` name.
"""

from __future__ import annotations

from ..problem import OptimalControlProblem
from .front import planar_front_kick
from .roundhouse import roundhouse_kick

PROBLEMS = {"planar_front_kick": planar_front_kick, "roundhouse_kick": roundhouse_kick}


def build_problem(cfg: dict) -> OptimalControlProblem:
    try:
        builder = PROBLEMS[cfg["problem"]]
    except KeyError:
        raise ValueError(f"unknown problem {cfg['problem']!r} (known: {', '.join(PROBLEMS)})") from None
    return builder(cfg)
