"""The default start of the athlete kicks (``kick.start = "auto"``): several starts, the best kept.

These problems have several local optima within a fraction of a percent of each other (t1 on its
bound or inside, a wind-up or none) and guesses that miss the target. Measured on the four
shipped configs (scripts/athlete_starts.py, docs/athlete.md), no single guess reaches the best
optimum on all of them; this set does:

* ``guess``: the plain swing to the target pose (:func:`kickocp.kicks.athlete_guess.athlete_guess`);
* ``min_time optimum`` (the front kick's max_speed): the min_time problem solved from that guess, its
  optimum the start of the max_speed problem (a trajectory that reaches the target, with t1 inside
  the budget). Not on the roundhouse, where the kick styles below are its wind-ups: there it only
  found the plain swing's optimum again (−15.331049), in 260 of the strategy's 537 iterations;
* ``quick swing``: the plain swing with a short guessed t1 (0.3 s);
* the roundhouse's kick styles (``ROUNDHOUSE_STYLES``): swings through a chamber pose, the thigh
  lifted to the side or in front and turned in, run in order until ``STYLE_PATIENCE`` styles in a
  row find no cheaper optimum (the stop rule). The side chamber reaches the roundhouse's fastest
  kick known (issue 23's 16.26 m/s family), which no wind-up of the plain swing does.

The best solved result is returned; every start's outcome is in its summary (``starts``), the
distinct optima in ``local_optima`` and the whole strategy's time in ``strategy_time_s``. The
starts of a problem are solved on one NLP (:class:`kickocp.direct.ColdStarts`, built once); a start
whose NLP point is an earlier start's (two guesses whose t1 the budget clips alike) is not solved
again: its record is that start's, with ``repeats`` naming it (sequentially; on workers each worker
keeps its own starts' NLP, so a repeat solved on another worker is solved again, to the same result).

``parallel`` (kickocp.studies.parallel_starts: tasks on the Dask engine) solves the starts that do
not depend on each other at once: the wind-ups (and the front kick's min_time problem) together,
the styles ``parallel.workers`` at a time with the stop rule applied to their results in order, a
style the sequential strategy would not have run dropped. The answer is the sequential one.
"""

from __future__ import annotations

import time

from .spec import RunSpec, as_spec
from .spec import plain as plain_config
from .kicks import build_model, build_problem
from .kicks.athlete_guess import athlete_guess
from .kicks.athlete_limits import torque_activations
from .result import Result, distinct_optima
from .direct import ColdStarts, guess_from_result, solve

ATHLETE_FAMILIES = ("athlete_front_kick", "athlete_roundhouse_kick")
#: (name, chamber, backswing, t1 of the guess; None: the objective's default)
WIND_UPS = (("guess", 1.2, 0.0, None), ("quick swing", 1.2, 0.0, 0.3))
#: The roundhouse's kick styles: (name, one-line description, knee chamber (rad), t1 of the guess (s),
#: via = (the thigh's direction from the hip at mid-swing, world; its twist about its axis, rad)).
#: Measured at N = 40 (scripts/athlete_starts.py --styles): the side chambers reach the fast kick.
ROUNDHOUSE_STYLES = (
    ("side chamber", "thigh lifted to the side, 45 degrees up, knee chambered 1.5 rad", 1.5, 0.4, ((0.0, 0.7, 0.7), 0.0)),
    ("side chamber, turned in", "thigh lifted to the side, 45 degrees up and turned in 0.8 rad", 1.5, 0.4, ((0.0, 0.7, 0.7), 0.8)),
    ("front-side chamber, turned in", "thigh forward and to the side, turned in 0.8 rad", 1.5, 0.4, ((-0.6, 0.8, 0.2), 0.8)),
    ("high side chamber", "thigh lifted to the side and high (60 degrees up), knee chambered 2 rad", 2.0, 0.4,
     ((0.0, 0.5, 0.87), 0.0)),
)
#: The stop rule: the styles stop after this many in a row found no cheaper optimum.
STYLE_PATIENCE = 2
# Measured and dropped (never the best on the shipped configs, scripts/athlete_starts.py): a
# shallow chamber (0.3 rad, t1 0.3 s) and a deep wind-up (2.0 rad chamber, 0.5 rad backswing).


def _entry(name, result: Result) -> dict:
    k = result.summary.get("kick", {})
    return {"start": name, "status": result.status, "cost": result.cost, "final_time": result.final_time,
            "final_knee_rate": float(result.arrays["velocities"][-1, -1]),
            "toe_speed": k.get("toe_speed_along_strike", k.get("toe_speed_at_target")),
            "toe_velocity": k.get("toe_velocity_at_target"),
            "iterations": result.summary["iterations"], "solve_time_s": result.summary["solve_time_s"]}


def solve_athlete(cfg: RunSpec, progress: bool = False, log=None, parallel=None) -> Result:
    """Solve ``cfg`` (an athlete kick) from every start of the strategy; the cheapest solved result.
    ``parallel(tasks) -> results`` (tasks: ``(config, guess)`` pairs, each solved as
    ``ColdStarts(config).solve(guess)`` would; an attribute ``workers``) solves independent starts at
    once (module docstring)."""
    cfg = as_spec(cfg)
    if cfg.problem == "athlete_roundhouse_kick" and cfg.strength.formulation == "activation":
        return _through_the_torque_formulation(cfg, progress, log, parallel)
    t0 = time.perf_counter()
    plain = cfg.with_values({"kick": {"start": "guess"}})
    problem, model = build_problem(plain), build_model(plain)
    runs: list[tuple[str, Result]] = []
    # Every start of a problem on one NLP (plain's, and the min_time problem's): built once, not per start.
    starts: dict[bool, ColdStarts] = {}
    repeats: dict[str, str] = {}  # a start whose NLP point is an earlier start's: not solved again

    def attempt(name, config, guess):
        if (config is plain) not in starts:
            starts[config is plain] = ColdStarts(config, problem if config is plain else None, progress)
        result = starts[config is plain].solve(guess, name)
        if starts[config is plain].repeats is not None:
            repeats[name] = starts[config is plain].repeats
        return result

    def attempts(batch):
        """``[(name, config, guess)]`` solved, at once where ``parallel`` is given."""
        if parallel is None or len(batch) == 1:
            results = [attempt(name, c, g) for name, c, g in batch]
        else:
            results = parallel([(plain_config(c), g) for _, c, g in batch])
        for (name, _, _), result in zip(batch, results):
            if log:
                again = f" (the start of {repeats[name]}, not solved again)" if name in repeats else ""
                log(f"  start {name}: {result.status} cost {result.cost:.10g} t1 {result.final_time:.6g}{again}")
        return results

    batch = [(name, plain, athlete_guess(model, plain, chamber=chamber, backswing=backswing, t1=t1))
             for name, chamber, backswing, t1 in WIND_UPS]
    front_max_speed = plain.kick.objective == "max_speed" and plain.problem != "athlete_roundhouse_kick"
    if front_max_speed:  # independent of the wind-ups: solved beside them
        batch.append(("min_time", plain.with_values({"kick": {"objective": "min_time"}}), athlete_guess(model, plain)))
    results = attempts(batch)
    runs += [(name, r) for (name, _, _), r in zip(batch[:len(WIND_UPS)], results)]
    soonest = results[len(WIND_UPS)] if front_max_speed else None
    descriptions = {"guess": "the plain swing to the target pose", "quick swing": "the plain swing with t1 guessed 0.3 s",
                    "min_time optimum": "the min_time problem's optimum"}
    if plain.problem == "athlete_roundhouse_kick":
        width = getattr(parallel, "workers", 1) if parallel is not None else 1
        for style, result in styles_in_batches(runs, ROUNDHOUSE_STYLES, STYLE_PATIENCE, width, lambda styles: attempts(
                [(name, plain, athlete_guess(model, plain, chamber=chamber, t1=t1, via=via))
                 for name, _, chamber, t1, via in styles])):
            descriptions[style[0]] = style[1]
            runs.append((style[0], result))
    if front_max_speed and soonest.solved:
        runs.append(("min_time optimum", attempts([("min_time optimum", plain, guess_from_result(soonest))])[0]))
    entries = [{**_entry(name, r), "description": descriptions.get(name, name),
                **({"repeats": repeats[name], "solve_time_s": 0.0} if name in repeats else {})} for name, r in runs]
    solved = [i for i, (_, r) in enumerate(runs) if r.solved]
    cheapest = min((runs[i][1].cost for i in solved), default=None)
    # The earliest start within rounding of the cheapest (ties are the same optimum): deterministic.
    best = next((i for i in solved if runs[i][1].cost <= cheapest + 1e-9 * abs(cheapest)), 0)
    out = runs[best][1]
    out.summary["starts"] = entries
    out.summary["best_start"] = entries[best]["start"]
    out.summary["local_optima"] = [_described(o, entries) for o in distinct_optima(entries)]
    out.summary["strategy_time_s"] = time.perf_counter() - t0
    out.summary["config"] = plain_config(cfg)
    return out


def _described(optimum: dict, entries: list[dict]) -> dict:
    """``optimum`` with its starts in the order they ran and a one-line description of the kick:
    the first start that reached it and the toe's velocity at impact."""
    order = [e["start"] for e in entries]
    starts = sorted(optimum["starts"], key=order.index)
    entry = entries[order.index(starts[0])]
    v = entry.get("toe_velocity")
    where = "" if v is None else " (forward {:+.1f}, to the right {:+.1f}, up {:+.1f} m/s)".format(-v[0], v[1], v[2])
    speed = "" if entry["toe_speed"] is None else f", toe {entry['toe_speed']:.3f} m/s at impact{where}"
    return {**optimum, "starts": starts, "description": f"{starts[0]}: {entry['description']}{speed}"}


def _cheapest(runs) -> float:
    return min((r.cost for _, r in runs if r.solved), default=float("inf"))


def styles_in_batches(runs: list, styles, patience: int, width: int, solve_batch):
    """Yield ``(style, result)`` as :func:`styles_until_no_gain` runs ``styles`` (the caller
    appends each to ``runs``), the results computed ``width`` styles at a time by
    ``solve_batch(styles) -> results`` from the first not yet solved: a style the stop rule then
    does not reach is solved and dropped, so the outcome is the sequential one."""
    order, solved = list(styles), {}
    for style in styles_until_no_gain(runs, order, patience):
        k = order.index(style)
        if k not in solved:
            batch = order[k:k + max(1, width)]
            solved.update(zip(range(k, k + len(batch)), solve_batch(batch)))
        yield style, solved[k]


def styles_until_no_gain(runs: list, styles, patience: int):
    """Yield ``styles`` in order while each run appended to ``runs`` is watched: stop after
    ``patience`` styles in a row whose solve found no optimum cheaper than the best before it
    (1e-6 relative: the same optimum again is no gain)."""
    without_gain = 0
    for style in styles:
        if without_gain >= patience:
            return
        before = _cheapest(runs)
        yield style
        after = _cheapest(runs)
        gained = after < before - 1e-6 * max(1.0, abs(before))
        without_gain = 0 if gained else without_gain + 1


def _through_the_torque_formulation(cfg: RunSpec, progress: bool, log, parallel=None) -> Result:
    """The roundhouse in the activation formulation: the strategy's starts in the torque
    formulation, then the activation formulation from its best optimum (the torques turned into
    the activations that give them). Measured at N = 40 (docs/athlete.md): solved directly in the
    activation formulation, every start (the side chamber's too) ended at a kick of -16.41 whose
    node defect, 2.4e-2, is above even the coarse level's threshold (1e-2: the mesh too coarse for
    it); from the torque formulation's side-chamber optimum the activation formulation stays on
    that kick (-16.5015, defect 3.9e-3)."""
    t0 = time.perf_counter()
    best = solve_athlete(cfg.with_values({"strength": {"formulation": "torque"}}), progress, log, parallel)
    plain = cfg.with_values({"kick": {"start": "guess"}})
    model = build_model(plain)
    out = solve(plain, guess=torque_activations(model, plain, guess_from_result(best)), progress=progress)
    if log:
        log(f"  start activations from the best torques: {out.status} cost {out.cost:.10g} t1 {out.final_time:.6g}")
    entry = {**_entry("activations from the best torques", out),
             "description": f"the torque formulation's best optimum ({best.summary['best_start']}), its torques as activations"}
    for key in ("best_start", "local_optima"):
        out.summary[key] = best.summary[key]
    out.summary["starts"] = [*best.summary["starts"], entry]
    out.summary["starts_formulation"] = "torque"  # the starts and optima listed are the torque formulation's
    out.summary["strategy_time_s"] = time.perf_counter() - t0
    out.summary["config"] = plain_config(cfg)
    return out
