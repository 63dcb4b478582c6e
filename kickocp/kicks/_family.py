"""A problem family: its config sections and its builders, registered in :data:`kickocp.kicks.PROBLEMS`."""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from functools import wraps
from typing import Callable

from ..spec import as_spec

#: Models kept by :func:`shared_model` per process: a solve, its mesh levels' problems and its
#: saved replay need one; a study's worker moves on to the next point.
SHARED_MODELS = 4


@dataclass(frozen=True)
class Family:
    """``sections``: the config sections (``{section: {key: Key}}``) this family reads besides
    the shared ones of :mod:`kickocp.config`; a key outside them is refused. ``build_problem``
    and ``build_model`` take the resolved config."""

    name: str
    sections: dict
    build_problem: Callable
    build_model: Callable
    description: str = ""
    # The family's own start strategy, by name (kickocp.methods.START_STRATEGIES solves by it;
    # "": one solve from the family's guess), used where the spec's ``start_key`` (a dotted
    # key) is "auto"; ``finish`` names what completes its converged results (FINISHES there).
    # Names, not functions: the strategies solve, which a family (below the solvers) cannot import.
    start_strategy: str = ""
    start_key: str = ""
    finish: str = ""

    def wants_start_strategy(self, spec) -> bool:
        """Whether ``spec`` (a run spec of this family) is solved by the family's start strategy."""
        if not self.start_strategy:
            return False
        section, key = self.start_key.split(".")
        return getattr(getattr(spec, section), key) == "auto"


def shared_model(*sections: str) -> Callable:
    """A family's ``build_model(cfg)``, made to return one model per problem name and content of
    ``sections`` (the config sections it reads, which alone decide the model) in a process.

    A model derives its CasADi functions (its dynamics, metric, power) when first asked for them,
    the costliest part of building it; so the problem a solve builds and the dense replay its
    result is saved with (kickocp.replay), or the levels of a converged solve, derive them once.
    A model is not changed once built (its functions are cached properties), so sharing it is safe.
    """
    def decorate(build: Callable) -> Callable:
        models: OrderedDict = OrderedDict()
        lock = threading.RLock()  # a threaded caller (a Dask worker with threads) builds each model once

        @wraps(build)
        def shared(cfg):
            spec = as_spec(cfg)
            key = (spec.problem, *(repr(getattr(spec, name)) for name in sections))
            with lock:
                if key not in models:
                    models[key] = build(cfg)
                    while len(models) > SHARED_MODELS:
                        models.popitem(last=False)
                models.move_to_end(key)
                return models[key]

        return shared

    return decorate
