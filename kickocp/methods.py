"""The method registry: ``method.name`` -> the function that solves by it.

It sits above both solvers, so the direct method (:mod:`kickocp.direct`) and the indirect one
(:mod:`kickocp.indirect`, which solves directly first and imports the direct method for that)
never import each other upwards, and :func:`solve` (``kickocp.solve``, the CLI's ``solve``)
dispatches through one table. Adding a method: a function ``(config, init, problem, guess,
progress) -> Result``, one entry in :data:`METHODS` and its name in :data:`kickocp.schema.METHODS`
(the one list of names, which tests/test_structure.py checks against this table).
"""

from __future__ import annotations

from typing import Callable

from .kicks import family
from .problem import InitialGuess, OptimalControlProblem
from .replay import defer
from .result import Result
from .schema import DIRECT_METHODS, ConfigError
from .direct import solve as solve_direct
from .spec import RunSpec, as_spec

# The indirect method, the mesh-level loop and the athlete sensitivities are imported where they
# run: a plain direct solve (every `kickocp solve` of the shipped planar and roundhouse configs)
# does not load them (the indirect package alone is ~10 ms of a ~0.5 s process).


def _indirect(config, init=None, problem=None, guess=None, progress=False) -> Result:
    if guess is not None:
        raise ConfigError("an explicit initial guess (--init torus, --starts) does not apply to --method indirect; "
                          "solve directly from it first and pass that result with --init RESULT_DIR")
    from .indirect import solve_indirect

    return solve_indirect(config, init=init, problem=problem)


METHODS: dict[str, Callable[..., Result]] = {**{name: solve_direct for name in DIRECT_METHODS}, "indirect": _indirect}


def _athlete_wind_ups(spec, progress=False, parallel=None) -> Result:
    from .athlete_starts import solve_athlete

    return solve_athlete(spec, progress, parallel=parallel)  # several starts, the best kept (docs/athlete.md)


def _strength_sensitivities(result, solution=None) -> None:
    from .athlete_sensitivity import add_sensitivities

    add_sensitivities(result, solution)


# The start strategies and finishes a family names (kickocp.kicks.Family.start_strategy, .finish).
START_STRATEGIES: dict[str, Callable[..., Result]] = {"athlete_wind_ups": _athlete_wind_ups}
FINISHES: dict[str, Callable] = {"strength_sensitivities": _strength_sensitivities}


def start_strategy(spec) -> Callable[..., Result] | None:
    """The start strategy ``spec``'s family solves it by (``strategy(spec, progress)``), or None:
    one solve from the family's guess."""
    owner = family(spec.problem)
    return START_STRATEGIES[owner.start_strategy] if owner.wants_start_strategy(spec) else None


def solve(config: RunSpec, init: Result | None = None, problem: OptimalControlProblem | None = None,
          guess: InitialGuess | None = None, progress: bool = False, strategy_options: dict | None = None) -> Result:
    """Solve the kick of ``config`` by its ``method.name`` and return a :class:`Result`.

    Direct methods (collocation, ms): :func:`kickocp.direct.solve`. ``indirect``:
    :func:`kickocp.indirect.solve_indirect`, which solves directly first (or starts from
    ``init``) and then shoots. ``init`` starts from a previous result (any N or transcription),
    ``guess`` from an explicit :class:`InitialGuess` (direct methods only). A solver that does
    not converge still returns a Result, with ``status == "failed"``.

    ``config``: the run spec (kickocp.config.build_spec; :func:`kickocp.solve`, the API, builds it
    from a config dict), or a config dict already resolved. ``strategy_options``: keywords for the
    family's start strategy (the athlete kicks': ``parallel``, kickocp.studies.parallel_starts).
    """
    cfg = as_spec(config)
    # the dense replay kickocp export reads, computed if the result is saved (kickocp.replay)
    return defer(_solve(cfg, init, problem, guess, progress, strategy_options))


def _solve(cfg: RunSpec, init, problem, guess, progress, strategy_options) -> Result:
    strategy = start_strategy(cfg)  # the family's own (kickocp.kicks.Family): no family is named here
    direct = cfg.method.name in DIRECT_METHODS
    if cfg.mesh.refine and direct and init is None and guess is None:
        # finer meshes until mesh.tolerance (docs/direct.md "Converged solves"), the first one by the start strategy
        from .mesh_levels import solve_converged

        first = (lambda c: strategy(c, progress, **(strategy_options or {}))) if strategy is not None and problem is None else None
        finish_name = family(cfg.problem).finish
        finish = FINISHES[finish_name] if finish_name and problem is None else None
        return solve_converged(cfg, first, problem, progress, finish=finish)
    if strategy is not None and direct and init is None and guess is None and problem is None:
        result = strategy(cfg, progress, **(strategy_options or {}))
        finish_name = family(cfg.problem).finish
        if finish_name and result.solved:  # on one mesh: the finish from the point the result stores
            FINISHES[finish_name](result, None)
        return result
    return METHODS[cfg.method.name](cfg, init=init, problem=problem, guess=guess, progress=progress)
