"""The direct method end to end: config -> problem -> transcription -> Ipopt -> Result."""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from . import __version__
from .config import ConfigError, resolve
from .integrators import ReferenceIntegrator
from .kicks import build_problem
from .nlp import NLPSolution
from .problem import OptimalControlProblem
from .result import Result
from .transcriptions import Collocation, MultipleShooting, Transcription, Trajectory, guess_from_trajectory


def make_transcription(method: dict) -> Transcription:
    if method["name"] == "ms":
        return MultipleShooting(method["N"], method["substeps"])
    return Collocation(method["N"], method["scheme"], method["degree"])


def ipopt_options(solver_cfg: dict) -> dict:
    ipopt = {"max_iter": solver_cfg["max_iter"], "tol": solver_cfg["tol"], "print_level": solver_cfg["print_level"],
             "sb": "yes", "hessian_approximation": "exact"}
    ipopt.update(solver_cfg["ipopt"])
    return {"ipopt": ipopt, "print_time": False}


def guess_from_result(result: Result):
    a = result.arrays
    traj = Trajectory(a["t"], a["state"], a["t_control"], a["control"], None, float(result.final_time))
    return guess_from_trajectory(traj)


def max_defect(problem: OptimalControlProblem, transcription: Transcription, traj: Trajectory) -> float:
    """Largest gap between each node and a tight CVODES integration of its interval."""
    reference = ReferenceIntegrator(problem.dynamics, transcription.control_basis())
    h = traj.final_time / transcription.N
    gaps = [np.max(np.abs(reference.interval(traj.state[k], traj.interval_controls[k], h) - traj.state[k + 1]))
            for k in range(transcription.N)]
    return float(np.max(gaps))


def boundary_residual(problem: OptimalControlProblem, traj: Trajectory) -> float:
    return max(problem.initial.violation(traj.state[0]), problem.terminal.violation(traj.state[-1]))


def solve(config: dict | None = None, init: Result | None = None, problem: OptimalControlProblem | None = None) -> Result:
    """Solve the kick of ``config`` by the direct method and return a :class:`Result`.

    ``method.name = "indirect"`` hands over to :func:`kickocp.indirect.solve_indirect`, which
    solves directly first (or starts from ``init``) and then shoots.

    ``init`` starts from a previous result (any N or transcription). A solver that does not
    converge still returns a Result, with ``status == "failed"`` and the solver's message; its
    trajectory is the last iterate, kept for inspection, never a solution.
    """
    cfg = resolve(config)  # idempotent: a resolved config resolves to itself
    if cfg["method"]["name"] == "indirect":
        from .indirect import solve_indirect

        return solve_indirect(cfg, init=init, problem=problem)
    t_build = time.perf_counter()
    problem = problem or build_problem(cfg)
    if init is not None:
        problem.guess = guess_from_result(init)
    transcription = make_transcription(cfg["method"])
    nlp = transcription.transcribe(problem)
    try:
        solver = nlp.solver(ipopt_options(cfg["solver"]))
    except RuntimeError as exc:
        raise ConfigError(f"Ipopt rejected the solver options: {str(exc).splitlines()[-1]}") from None
    build_time = time.perf_counter() - t_build

    t_solve = time.perf_counter()
    out = solver(x0=nlp.guess, p=nlp.parameter_values, **nlp.bounds())
    solve_time = time.perf_counter() - t_solve
    stats = solver.stats()
    solution = NLPSolution(nlp, np.asarray(out["x"]).ravel(), np.asarray(out["lam_x"]).ravel(),
                           np.asarray(out["lam_g"]).ravel(), float(out["f"]), stats)
    traj = transcription.trajectory(solution)
    return _result(cfg, problem, transcription, solution, traj, build_time, solve_time)


def _result(cfg, problem, transcription, solution, traj, build_time, solve_time) -> Result:
    stats = solution.stats
    success = bool(stats.get("success"))
    outputs = {name: np.asarray(fn.map(len(traj.t))(traj.state.T)).T for name, fn in problem.outputs.items()}
    summary = {
        "status": "solved" if success else "failed",
        "message": stats.get("return_status", "unknown"),
        "cost": solution.objective,
        "final_time": traj.final_time,
        "boundary_residual": boundary_residual(problem, traj),
        "max_defect": max_defect(problem, transcription, traj),
        "iterations": int(stats.get("iter_count", -1)),
        "solve_time_s": solve_time,
        "build_time_s": build_time,
        "problem": problem.name,
        "method": transcription.name,
        "method_description": transcription.describe(),
        "N": transcription.N,
        "order": transcription.order,
        "config": cfg,
        "kickocp_version": __version__,
    }
    arrays = {
        "t": traj.t,
        "state": traj.state,
        "t_control": traj.t_control,
        "control": traj.control,
        "interval_controls": traj.interval_controls,
        "state_names": np.array(problem.state_names),
        "control_names": np.array(problem.control_names),
        **outputs,
    }
    for name in solution.nlp.constraints:
        arrays[f"multiplier:{name}"] = solution.multiplier(name)
    for name, block in solution.nlp.variables.items():  # multipliers of the variable bounds
        arrays[f"bound_multiplier:{name}"] = block.take(solution.lam_x)
    return Result(summary, arrays)
