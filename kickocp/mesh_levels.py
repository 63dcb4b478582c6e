"""Converged solves: a sequence of meshes N, fN, f²N, ... until the discretisation error is small.

Each level is solved from the one before (the measured recipe of docs/athlete.md: the coarse trajectory
re-integrated between its nodes, each interval's control copied into its child intervals, Ipopt
started near the optimum with a small barrier parameter and bound pushes), and the error of the
finest level's cost and headline figures (t1, an athlete kick's toe speed at impact) is
estimated from the last three levels:

* Richardson extrapolation with the observed order p = log_f(|d₁| / |d₂|) (d₁, d₂ the last two
  differences, same sign and shrinking), p at most ``MAX_ORDER``: the error of the finest level
  is |d₂| / (f^p − 1). The cap keeps a coarse level that sat on another optimum (a large d₁)
  from claiming a high order and a tiny error;
* otherwise (not yet in the asymptotic range: d₁, d₂ of opposite signs or growing, or an observed
  order outside [``MIN_ORDER``, 2 ``MAX_ORDER``]) the difference to the coarser level, |d₂|.

Neither is a bound: a sequence that changes optimum or structure between levels can fool both,
and so can a bang-bang switch whose O(h²) cost depends on where it falls in its interval (two
levels agreeing by coincidence: the athlete front max_speed at N = 80 and 160). So once they
agree, the finest level is solved again with the other control parametrisation on the same mesh
(``mesh.cross_check``) and each bar is at least ``CROSS_FACTOR`` times the difference: if the
second parametrisation's error is at most half the first's (measured 5 to 200 times smaller),
that is a bound (docs/direct.md "Converged solves"). The cross-check runs on the first level whose
estimates agree and that is solved (verified in full), its node defect within the margin or not;
a finer level (refined on for its defect, or because a bar was too wide) carries that bound: its
bar is at least the cross-checked level's plus the change since (|e_k| <= |v_k - v_c| + |e_c|),
and only where that is above the tolerance is the finer level cross-checked again (measured on
the front max_speed: the cross-check at N = 160 instead of 320, half the cost).

The levels stop when every estimate is within ``mesh.tolerance`` (relative), the finest level
is solved (verified in full) with its node defect within ``mesh.defect_margin`` of the
verification's threshold, and the cross-checked (or carried) bars are within it too; or at
``mesh.max_N``. ``summary["discretisation_error"]`` holds the estimates, the levels, every
cross-check and whether the tolerance was met.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .spec import RunSpec, as_spec, plain
from .problem import InitialGuess
from .result import Result
from .direct import guess_from_result, solve

#: Ipopt near the coarse optimum (measured on the athlete front kick: the same optimum in
#: 121 iterations at N = 480 where the default barrier took 1002 or drifted to a worse optimum).
#: Bang-bang controls on a uniform mesh: second order at best where a switch falls inside an
#: interval (measured on the athlete kicks: observed 1.5 to 2.7 on smooth sequences).
MAX_ORDER = 2.0
MIN_ORDER = 0.5
NEAR_OPTIMUM = {"mu_init": 1e-6, "bound_push": 1e-8, "bound_frac": 1e-8}
#: The cross-check's bar is this times the difference between the two control parametrisations:
#: |e₁| <= |J₁ - J₂| + |e₂| and |e₂| <= |e₁| / 2 give |e₁| <= 2 |J₁ - J₂| (docs/direct.md).
CROSS_FACTOR = 2.0
#: The coarsest level's record of its start strategy, kept in the converged result's summary.
STRATEGY_RECORD = ("starts", "best_start", "local_optima", "strategy_time_s", "starts_formulation")


def headline_figures(result: Result) -> dict[str, float]:
    """The figures whose discretisation error is estimated: cost, t1, an athlete kick's toe speed."""
    s = result.summary
    out = {"cost": float(s["cost"]), "final_time": float(s["final_time"])}
    k = s.get("kick", {})
    for name in ("toe_speed_at_target", "toe_speed_along_strike"):
        if name in k:
            out[name] = float(k[name])
    return out


def refined_guess(result: Result, factor: int, problem=None) -> InitialGuess:
    """A start for a mesh ``factor`` times finer: states re-integrated between the nodes from the
    trajectory's own controls (CVODES, ``kickocp.transcriptions._sampling``), each interval's
    control held over its child intervals (a step, not an interpolation between intervals)."""
    from .kicks import build_problem
    from .transcriptions import make_transcription
    from .transcriptions._sampling import dense_trajectory

    cfg = as_spec(result.summary["config"])
    problem = problem or build_problem(cfg)
    transcription = make_transcription(cfg.method, problem, cfg.solver)
    t1 = float(result.final_time)
    t, state, _ = dense_trajectory(problem, transcription, result.arrays, 4 * factor)
    coeffs = np.asarray(result.arrays["interval_controls"], float)  # (N, nu, d)
    N = coeffs.shape[0]
    basis = transcription.control_basis()
    grid = np.linspace(0.0, 1.0, 4 * factor + 1)[:-1]
    values = np.array([[coeffs[k] @ np.asarray(basis(g)).ravel() for g in grid] for k in range(N)])
    s_control = ((np.arange(N)[:, None] + grid[None, :]) / N)
    # Steps: each interval's last sample repeated just before the next interval starts.
    s_steps = np.concatenate([s_control, (np.arange(1, N + 1) / N - 1e-9 / N)[:, None]], axis=1).ravel()
    u_steps = np.concatenate([values, values[:, -1:]], axis=1).reshape(N * (len(grid) + 1), -1)
    return InitialGuess(t / t1, state, s_steps, u_steps, t1)


def estimate(values: list[float], factor: int) -> dict:
    """The error of the last of ``values`` (solved on meshes N, fN, f²N, ...), and how."""
    last = values[-1]
    scale = max(abs(last), 1e-12)
    if len(values) < 2:
        return {"value": last, "error": math.inf, "relative": math.inf, "method": "one level: no estimate"}
    d2 = values[-1] - values[-2]
    if len(values) >= 3:
        d1 = values[-2] - values[-3]
        observed = math.log(abs(d1) / abs(d2)) / math.log(factor) if d1 * d2 > 0 else math.nan
        # Richardson only in the asymptotic range: an observed order far above the cap is a coarse
        # level on another optimum (the front max_speed's N = 40: 9.5), not fast convergence.
        if MIN_ORDER <= observed <= 2 * MAX_ORDER:
            p = min(observed, MAX_ORDER)
            error = abs(d2) / (factor ** p - 1)
            return {"value": last, "error": error, "relative": error / scale, "extrapolated": last + math.copysign(error, d2),
                    "observed_order": observed, "method": f"Richardson, order {p:.2f} (observed {observed:.2f}) from three levels"}
    return {"value": last, "error": abs(d2), "relative": abs(d2) / scale,
            **({"observed_order": observed} if len(values) >= 3 and math.isfinite(observed) else {}),
            "method": "difference to the next coarser level (not in the asymptotic range)" if len(values) >= 3
            else "difference to the next coarser level"}


def _level_entry(result: Result, seconds: float) -> dict:
    s = result.summary
    return {"N": s["N"], "status": s["status"], "message": s["message"], "iterations": s["iterations"],
            "time_s": seconds, **({"max_defect": s["max_defect"]} if "max_defect" in s else {}), **headline_figures(result)}


def solve_converged(config: RunSpec, first=None, problem=None, progress: bool = False, log=None, finish=None) -> Result:
    """Solve ``config`` on finer meshes until ``mesh.tolerance`` is met (module docstring).

    ``first(cfg) -> Result`` solves the coarsest level (default :func:`kickocp.direct.solve`; the
    athlete kicks pass their start strategy); ``problem`` is passed to every level's solve.
    ``finish(result, solution)`` completes the finest level's result from its NLP solution
    (kickocp.athlete_sensitivity: the strength sensitivities), where that solution is known."""
    cfg = as_spec(config)
    m = cfg.mesh
    factor, t0 = m.factor, time.perf_counter()
    # No level is known to be the answer until the levels stop: the second-order certificate (and
    # the saddle escape it may start) runs on the finest level only, once (:func:`_certified`). Measured
    # on the athlete front min_time: the N = 160 level's certificate, dense there, was 3 s of CPU.
    coarse_verify = {"verify": {"max_defect": max(m.coarse_max_defect, cfg.verify.max_defect), "second_order": False}}
    no_certificate = {"verify": {"second_order": False}}
    first = first or (lambda c: solve(c, problem=problem, progress=progress))
    # One problem for every finer level and its refined start: the levels differ in N and the guess
    # only, so the problem (model, limits, guess by inverse kinematics) is not built again per level
    # (each DirectSolver takes its guess on a copy). Not the cross-check's: a family's report may
    # read the control parametrisation off the config its problem was built from (the athlete kicks').
    from .kicks import build_problem

    level_problem = problem or build_problem(cfg)
    tic = time.perf_counter()
    result = first(cfg.with_values(coarse_verify))
    levels, results, solutions, solvers = [_level_entry(result, time.perf_counter() - tic)], [result], [None], [None]
    errors, converged = {}, False
    N = cfg.method.N
    # Every finer level is verified in full; one failed only by its defect is still a level
    # of the error estimate (its mesh too coarse), and the next level starts from it.
    cross = anchor = None  # the last cross-check, and its level's bars: {"N", "errors"}
    crosses = []
    while N * factor <= m.max_N and (results[-1].solved or _failed_by_defect(results[-1])):
        N *= factor
        level_cfg = cfg.with_values({"method": {"N": N}, "solver": {"ipopt": {**cfg.solver.ipopt, **NEAR_OPTIMUM}},
                                     **no_certificate})
        tic = time.perf_counter()
        guess = refined_guess(results[-1], factor, level_problem)
        # The multipliers too, but not the first level's: the start strategy's optimum, another one
        # than the finer levels' where the mesh is too coarse (the front max_speed's N = 40: t1 0.423
        # s against 0.5; from its multipliers N = 80 took 56 iterations, 29 from its states alone).
        result, solution, solver = _solve_level(level_cfg, level_problem, guess, progress, results[-1] if len(results) > 1 else None)
        solutions.append(solution)
        solvers.append(solver)
        levels.append(_level_entry(result, time.perf_counter() - tic))
        results.append(result)
        if log:
            log(f"  mesh N = {N}: {result.status} cost {result.cost:.10g} t1 {result.final_time:.6g}")
        figures = [headline_figures(r) for r in results]
        estimates = {name: estimate([f[name] for f in figures], factor) for name in figures[-1]}
        errors = carried_bars(estimates, anchor)
        if len(results) >= 3 and _within(estimates, m.tolerance):
            if _cross_checked(cfg) and result.solved and (anchor is None or not _within(errors, m.tolerance)):
                # The levels agree; the other control parametrisation on the same mesh says whether
                # they agree because they are converged (module docstring). On the first solved level
                # that agrees, its defect within the margin or not: a finer level refined for its defect
                # alone carries this bar (carried_bars) instead of a cross-check of its own, twice as
                # dear. Not on a level that failed by its defect (only a point of the estimate: the
                # roundhouse's N = 160, whose cross-check took 50 iterations and whose bar the
                # levels after it outgrew).
                cross = _cross_check(level_cfg, result, problem, progress)
                crosses.append(cross)
                errors = with_cross_check(estimates, cross)
                anchor = {"N": N, "errors": errors}
            if _within(errors, m.tolerance) and _defect_resolved(result, cfg):
                converged = True
                break
    final = results[-1]
    if len(results) == 1 and final.solved:  # solved with the coarse defect threshold only
        final = _verified_in_full(final, cfg, problem, progress)
    elif cfg.verify.second_order and solvers[-1] is not None:
        tic = time.perf_counter()
        final, solutions[-1] = _certified(solvers[-1], final, solutions[-1])
        results[-1], levels[-1] = final, {**levels[-1], "status": final.status, "message": final.summary["message"],
                                          "time_s": levels[-1]["time_s"] + time.perf_counter() - tic}
        converged = converged and solutions[-1] is not None  # escaped from a saddle: the estimates are of another point
    final.summary["discretisation_error"] = {
        **errors, "tolerance": m.tolerance, "converged": converged and final.solved, "factor": factor,
        "levels": levels, **({"cross_check": cross, "cross_checks": crosses} if cross is not None else {}), "time_s": time.perf_counter() - t0}
    final.summary["config"] = plain(cfg)
    # The first level's start strategy (the athlete kicks'): which starts ran, which won, the optima.
    final.summary.update({k: results[0].summary[k] for k in STRATEGY_RECORD if k in results[0].summary and k not in final.summary})
    if finish is not None and solutions[-1] is not None and final is results[-1] and final.solved:
        finish(final, solutions[-1])
    return final


def _defect_resolved(result: Result, cfg: dict) -> bool:
    """The level's node defect well inside the verification's threshold: the defect is a
    discretisation error too (the athlete kicks': the intervals where a joint speed crosses the
    envelope's corner at zero speed), and a level that passes by a hair is not the answer."""
    return result.solved and result.summary["max_defect"] <= cfg.mesh.defect_margin * cfg.verify.max_defect


def _within(errors: dict, tolerance: float) -> bool:
    return all(e["relative"] <= tolerance for e in errors.values())


def _cross_checked(cfg: dict) -> bool:
    return cfg.mesh.cross_check and cfg.method.name == "collocation"


def other_controls(controls: str) -> str:
    return "points" if controls == "intervals" else "intervals"


def _cross_check(level_cfg: dict, level: Result, problem, progress) -> dict:
    """The finest level re-solved with the other control parametrisation (collocation: one control
    per interval <-> a control per collocation point), started from it: ``{"controls", "status",
    "N", figures}``, or only the status when it is no usable level (not converged by Ipopt)."""
    controls = other_controls(level_cfg.method.controls)
    cfg = level_cfg.with_values({"method": {"controls": controls}, "verify": {"second_order": False}})
    tic = time.perf_counter()
    result = _solve_from_level(cfg, problem, level, progress)
    entry = {"controls": controls, "N": result.summary["N"], "status": result.status, "message": result.summary["message"],
             "iterations": result.summary["iterations"], "time_s": time.perf_counter() - tic}
    if result.solved or _failed_by_defect(result):
        entry.update(headline_figures(result))
    return entry


def with_cross_check(errors: dict, cross: dict | None) -> dict:
    """Each figure's error at least CROSS_FACTOR times its difference to the same mesh's other control
    parametrisation (``cross``, :func:`_cross_check`); infinite where that solve is no level."""
    if cross is None:
        return errors
    out = {}
    for name, e in errors.items():
        if name not in cross:
            out[name] = {**e, "error": math.inf, "relative": math.inf,
                         "method": e["method"] + f"; the cross-check with controls at the {cross['controls']} failed"}
            continue
        gap = abs(cross[name] - e["value"])
        error = max(e["error"], CROSS_FACTOR * gap)
        where = "collocation points" if cross["controls"] == "points" else "intervals"
        out[name] = {**e, "error": error, "relative": error / max(abs(e["value"]), 1e-12), "cross_check_difference": gap,
                     "method": f"the larger of: {e['method']}; {CROSS_FACTOR:g} x the difference to the same mesh with the controls at the {where} ({gap:.2e})"}
    return out


def carried_bars(errors: dict, anchor: dict | None) -> dict:
    """Each figure's bar at least the bar of the cross-checked coarser level ``anchor`` plus the
    change since: |e_k| <= |v_k - v_c| + |e_c| (the triangle inequality about the same continuous
    optimum); the levels' own estimate where it is larger. ``errors`` unchanged without an anchor."""
    if anchor is None:
        return errors
    out = {}
    for name, e in errors.items():
        a = anchor["errors"].get(name)
        if a is None or not math.isfinite(a["error"]):
            out[name] = {**e, "error": math.inf, "relative": math.inf,
                         "method": e["method"] + f"; no bar at the cross-checked N = {anchor['N']}"}
            continue
        change = abs(e["value"] - a["value"])
        bar = change + a["error"]
        if bar <= e["error"]:
            out[name] = e
            continue
        gap = {"cross_check_difference": a["cross_check_difference"]} if "cross_check_difference" in a else {}
        out[name] = {**e, "error": bar, "relative": bar / max(abs(e["value"]), 1e-12), "carried_from_N": anchor["N"], **gap,
                     "method": f"the larger of: {e['method']}; the cross-checked bar at N = {anchor['N']} "
                               f"({a['error']:.2e}) plus the change since ({change:.2e})"}
    return out


def _solve_from_level(cfg, problem, level: Result, progress) -> Result:
    """``level`` re-solved on its own mesh with the other control parametrisation, from its
    primal-dual point (:func:`other_controls_start`; measured: fewer iterations than from its
    trajectory alone), or from its trajectory where that start does not converge."""
    from .direct import DirectSolver

    solver = DirectSolver(cfg, None, problem, progress, resolvable=True, guess=guess_from_result(level))
    start = other_controls_start(level, solver)
    result = solver.solve(start=start) if start is not None else None
    if result is None or not (result.solved or _failed_by_defect(result)):
        result = solver.solve(warm=False)
    return result


def other_controls_start(level: Result, solver) -> dict | None:
    """The NLP primal-dual point of ``level`` (solved with one control per interval) for the same
    mesh with a control per collocation point: every block copied, each interval's control and
    its bound multiplier given to its points, the multiplier split by the quadrature weights
    (the points' shares of the interval's control gradient: h b_j (dl/du + lambda_j df/du)). None
    where the level is not of that shape (another direction, an N that differs)."""
    nlp, tr = solver.nlp, solver.transcription
    arrays = level.arrays
    if getattr(tr, "controls", None) != "points" or level.summary["N"] != tr.N:
        return None
    d, weights = tr.degree, np.asarray(tr.B, float)
    x, lam_x, lam_g = nlp.guess.copy(), np.zeros(nlp.guess.size), np.zeros(len(nlp.bounds()["lbg"]))
    for name, block in nlp.variables.items():
        value, multiplier = arrays.get(f"variable:{name}"), arrays.get(f"bound_multiplier:{name}")
        if value is None or multiplier is None:
            return None
        if name == "control":
            value = np.repeat(value, d, axis=1)
            multiplier = np.repeat(multiplier, d, axis=1) * np.tile(weights, tr.N)[None, :]
        if np.shape(value) != block.shape:
            return None
        x[block.index], lam_x[block.index] = np.ravel(value, order="F"), np.ravel(multiplier, order="F")
    for name, block in nlp.constraints.items():
        multiplier = arrays.get(f"multiplier:{name}")
        if multiplier is None or np.shape(multiplier) != block.shape:
            return None
        lam_g[block.index] = np.ravel(multiplier, order="F")
    return {"x": x, "lam_x": lam_x, "lam_g": lam_g}


def _solve_level(cfg, problem, guess, progress, coarse: Result | None = None):
    """``(result, NLP solution, solver)`` of one level: kickocp.direct.solve's path (a saddle escaped), the
    primal-dual point kept when it is the result's (not after an escape moved it). ``coarse``: the
    level before, whose multipliers, carried to this mesh (:func:`refined_multipliers`), start
    Ipopt with ``guess`` as its primal point; from ``guess`` alone where they do not converge."""
    from .direct import DirectSolver, _escaped

    solver = DirectSolver(cfg, None, problem, progress, resolvable=coarse is not None, guess=guess)
    duals = refined_multipliers(coarse, solver) if coarse is not None else None
    first = solver.solve(start={"x": solver.data.x0, **duals}) if duals is not None else None
    if first is None or not (first.solved or _failed_by_defect(first)):
        first = solver.solve(warm=False)
    result = _escaped(solver, first)
    return result, (solver.solution if result is first else None), solver


def refined_multipliers(coarse: Result, solver) -> dict | None:
    """``{"lam_x", "lam_g"}`` of ``coarse`` (collocation, one control per interval) carried to
    ``solver``'s finer mesh. Radau collocation's multipliers estimate the costate: lambda_kj / b_j
    at each collocation point (b the quadrature weights; the defects are h f - slope, so these do
    not scale with h), minus the continuity row's at each node (measured on the athlete front
    min_time, N = 80 and 160: the same to 1e-7). Those are interpolated in time; the bound
    multipliers (a discretised measure: halved when h is) interpolated and divided by the
    factor, each interval's control's given to its children; the boundary rows', the final
    time's and the start node's (the implied bounds' pair, :mod:`kickocp.implied_bounds`) kept.
    None where a block is not of that form."""
    nlp, tr = solver.nlp, solver.transcription
    N, arrays = tr.N, coarse.arrays
    n = coarse.summary["N"]
    if getattr(tr, "controls", None) != "intervals" or getattr(tr, "scheme", None) != "radau" or N % n:
        return None
    f, d, b, tau = N // n, tr.degree, np.asarray(tr.B, float), np.asarray(tr.tau, float)
    s_points = lambda m: ((np.arange(m)[:, None] + tau[None, :]) / m).ravel()  # noqa: E731
    s_nodes = lambda m: np.arange(m + 1) / m  # noqa: E731

    def carried(values, s_from, s_to, scale=1.0):
        values = np.asarray(values, float)
        return np.array([np.interp(s_to, s_from, row) for row in values]) * scale

    weights_c, weights_f = np.tile(b, n), np.tile(b, N)
    out = {}
    for kind, blocks, prefix in (("lam_x", nlp.variables, "bound_multiplier"), ("lam_g", nlp.constraints, "multiplier")):
        vector = np.zeros(nlp.guess.size if kind == "lam_x" else len(nlp.bounds()["lbg"]))
        for name, block in blocks.items():
            value = arrays.get(f"{prefix}:{name}")
            if value is None:
                return None
            value = np.asarray(value, float)
            if name == "collocation" and kind == "lam_g":
                new = carried(value / weights_c, s_points(n), s_points(N)) * weights_f
            elif name == "continuity":
                new = carried(value, s_nodes(n)[1:], s_nodes(N)[1:])
            elif name == "control" and kind == "lam_x":
                new = np.repeat(value, f, axis=1) / f
            elif value.shape[1:] == (n + 1,):  # at the nodes: the start node kept, the others a measure
                new = np.column_stack([value[:, :1], carried(value[:, 1:], s_nodes(n)[1:], s_nodes(N)[1:], 1.0 / f)])
            elif value.shape[1:] == (n * d,):  # at the collocation points: a measure
                new = carried(value, s_points(n), s_points(N), 1.0 / f)
            else:
                new = value
            if new.shape != block.shape:
                return None
            vector[block.index] = np.ravel(new, order="F")
        out[kind] = vector
    return out


def _certified(solver, result: Result, solution):
    """``(result, NLP solution)`` of the finest level with the config's own verification, the
    second-order certificate included (the levels ran without it), a saddle escaped as a plain
    solve would (kickocp.escape; the solution None then: the point moved)."""
    from .direct import _escaped

    solver.spec = solver.spec.with_values({"verify": {"second_order": True}})
    certified = solver.certify(result, solution)
    out = _escaped(solver, certified)
    return out, (solution if out is certified else None)


def _failed_by_defect(result: Result) -> bool:
    checks = result.summary.get("verification", {}).get("checks", {})
    return bool(checks) and checks.get("solver", {}).get("pass", False) and not checks.get("max_defect", {}).get("pass", True)


def _verified_in_full(result: Result, cfg: dict, problem, progress) -> Result:
    """The finest level re-checked against the config's own verification (the levels ran with the
    coarse defect threshold): a warm solve from it at the same N, a few iterations."""
    level_cfg = cfg.with_values({"method": {"N": result.summary["N"]},
                                 "solver": {"ipopt": {**cfg.solver.ipopt, **NEAR_OPTIMUM}}})
    return solve(level_cfg, problem=problem, guess=guess_from_result(result), progress=progress)
