"""The indirect method end to end: direct solve (or a saved one) -> warm start -> Newton -> Result."""

from __future__ import annotations

import math
import time

import numpy as np

from .._version import __version__
from ..kicks import build_problem
from ..problem import OptimalControlProblem
from ..result import Result
from ..schema import DIRECT_METHODS
from ..direct import solve as solve_direct
from ..spec import RunSpec, as_spec, plain
from .conjugate import first_conjugate_time
from .contact import pinned_bounds, with_tangential_arrival, wrong_way
from .pmp import PMPRefused, PMPSystem, pmp_system
from .shooting import NewtonReport, ShootingProblem, extremal_flow, newton
from ..verify import Check, certify
from .verification import THRESHOLDS, extremal_checks
from .warmstart import check_interior_activity, costate_estimate, refuse_path_constraints


def direct_config(cfg: RunSpec) -> RunSpec:
    """The run spec of the direct solve that warm-starts the shooting."""
    cfg = as_spec(cfg)
    return cfg.with_values({"method": {"name": cfg.indirect.direct}})


def warm_start_vector(shooting: ShootingProblem, direct: Result) -> np.ndarray:
    """``z`` from a direct result: t1, λ(0) and, at interior nodes, the state and costate."""
    space = shooting.pmp.space
    est = costate_estimate(direct, shooting.pmp.problem.rotor_blocks)
    t = np.asarray(direct["t"], float)
    T = float(direct.final_time)
    M = shooting.layout.segments
    nodes = []
    for k in range(1, M):
        tk = k * T / M
        xk = space.project([np.interp(tk, t, c) for c in np.asarray(direct["state"]).T])
        nodes.append(np.concatenate([xk, space.from_ambient(xk, est.at(tk).ravel())]))
    return shooting.layout.pack(space.from_ambient(shooting.x0, est.nodes[0]), T, nodes)


def shooting_problem(cfg: RunSpec, pmp: PMPSystem, x1_guess) -> ShootingProblem:
    ind = as_spec(cfg).indirect
    null_basis = pmp.free_terminal_directions(x1_guess)
    # ``steps`` covers [0, t1]: each of the M segments gets its share, so the step length (and
    # the accuracy) does not depend on M.
    flow = extremal_flow(pmp, ind.integrator, math.ceil(ind.steps / ind.nodes), ind.integrator_tol)
    return ShootingProblem(pmp, pmp.initial_state(), null_basis, ind.nodes, flow)


def solve_indirect(config: RunSpec, init: Result | None = None,
                   problem: OptimalControlProblem | None = None) -> Result:
    """Solve by Pontryagin shooting, warm-started from a direct solve (or from ``init``).

    ``init`` may be a saved direct result (its multipliers give the costates) or a saved
    indirect result (its t1 and λ(0) are reused); a failed direct result only starts the direct
    solve. If the direct solution ends on a bound the
    wrong way (:mod:`.contact`), the direct problem is solved once more with tangential arrival
    (from the first solution) and that solution warm-starts the shooting. Problems outside the
    method (constrained arcs, controls not in closed form) raise :class:`PMPRefused`.
    """
    cfg = as_spec(config)  # the run spec (a resolved config dict is taken as one)
    t_build = time.perf_counter()
    problem = problem or build_problem(cfg)
    pmp_system(problem)  # refuse early (before any solve) what the method cannot handle
    refuse_path_constraints(problem)
    direct_time, contacts, direct, extra = 0.0, [], None, {}
    # An indirect result seeds the shooting itself when it has costates: not one that failed in its
    # direct stage. A direct result is the warm start as it is when it solved; a failed iterate
    # (or any other result) is only a start for this config's own direct solve.
    if init is not None and init.summary.get("method") == "indirect" and "costate_initial" in init.summary:
        direct_cost = init.summary.get("direct_cost", float("nan"))
        x1_guess = np.asarray(init["state"], float)[-1]
        contacts = [c for c in pinned_bounds(problem, x1_guess)
                    if any(s.startswith(c.name + " ") for s in init.summary.get("terminal_contacts", []))]
    else:
        t0 = time.perf_counter()
        if init is None or init.summary.get("method") not in DIRECT_METHODS or not init.solved:
            direct = solve_direct(direct_config(cfg), init=init, problem=problem)
        else:
            direct = init
        if not direct.solved:
            return _failed_direct(cfg, problem, direct)
        check_interior_activity(problem, direct)
        x1_guess = np.asarray(direct["state"], float)[-1]
        contacts = _wrong_way(problem, x1_guess)
        if contacts:
            # The plain direct solution hides the crossing between its collocation points; the
            # direct problem with tangential arrival gives the warm start (and the cost to match).
            extra = {"direct_cost_without_contact": float(direct.cost)}
            direct = solve_direct(direct_config(cfg), init=direct, problem=with_tangential_arrival(problem, contacts))
            if not direct.solved:
                return _failed_direct(cfg, problem, direct)
            check_interior_activity(problem, direct)
            x1_guess = np.asarray(direct["state"], float)[-1]
        direct_cost = float(direct.cost)
        direct_time = time.perf_counter() - t0
    touched = with_tangential_arrival(problem, contacts) if contacts else problem
    shooting = shooting_problem(cfg, pmp_system(touched), x1_guess)
    if direct is None:
        z0 = shooting.layout.pack(init.summary["costate_initial"], init.final_time, _nodes_from_indirect(init, shooting))
    else:
        z0 = warm_start_vector(shooting, direct)
    build_time = time.perf_counter() - t_build - direct_time

    t_solve = time.perf_counter()
    shooting, report, contacts = shoot(cfg, problem, z0, x1_guess, contacts)
    solve_time = time.perf_counter() - t_solve
    result = indirect_result(cfg, problem, shooting, report, contacts, direct, direct_cost, build_time, solve_time, direct_time)
    result.summary.update(extra)
    return result


def shoot(cfg, problem: OptimalControlProblem, z0, x1_guess, contacts=()):
    """Newton on the extremal with tangential arrival (:mod:`.contact`) at ``contacts``; if the
    converged extremal arrives the wrong way at another bound it ends on, once more with that one
    added. Returns the final shooting problem, the Newton report (iterations of all phases added
    up) and the contacts imposed."""
    cfg = as_spec(cfg)
    ind = cfg.indirect
    contacts = list(contacts)
    history, iterations = [], 0
    while True:
        touched = with_tangential_arrival(problem, contacts) if contacts else problem
        shooting = shooting_problem(cfg, pmp_system(touched), x1_guess)
        report = newton(shooting, z0, ind.tolerance, ind.max_newton)
        iterations += report.iterations
        history += report.history
        report.iterations, report.history = iterations, history
        if not report.converged:
            return shooting, report, contacts
        x1 = shooting.end_state(report.z)[: problem.nx]
        more = [c for c in _wrong_way(problem, x1) if c not in contacts]
        if not more:
            return shooting, report, contacts
        contacts, z0, x1_guess = contacts + more, report.z, x1


def _wrong_way(problem, x1):
    return [c for c in pinned_bounds(problem, x1) if wrong_way(problem, c, x1)]


def _nodes_from_indirect(init: Result, shooting: ShootingProblem):
    t, M = np.asarray(init["t"], float), shooting.layout.segments
    y = np.hstack([init["state"], init["costate"]])
    nx, space = shooting.pmp.nx, shooting.pmp.space
    nodes = [np.array([np.interp(k * t[-1] / M, t, c) for c in y.T]) for k in range(1, M)]
    return [np.concatenate([space.project(n[:nx]), n[nx:]]) for n in nodes]


def _failed_direct(cfg, problem, direct: Result) -> Result:
    summary = dict(direct.summary)
    summary.update(status="failed", message=f"the direct warm-start solve failed ({direct.summary['message']})",
                   method="indirect", method_description=describe(cfg), direct_cost=direct.cost,
                   conjugate_time=None, conjugate_test="not computed (no extremal: the direct warm-start solve failed)")
    return Result(summary, dict(direct.arrays))


def describe(cfg: RunSpec) -> str:
    cfg = as_spec(cfg)
    ind, m = cfg.indirect, cfg.method
    kind = "single shooting" if ind.nodes == 1 else f"multiple shooting ({ind.nodes} segments)"
    direct = f"{m.scheme} collocation degree {m.degree}" if ind.direct == "collocation" else "multiple shooting"
    return f"indirect {kind}, warm start from {direct} N={m.N}"


def indirect_result(cfg, problem, shooting: ShootingProblem, report: NewtonReport, contacts, direct, direct_cost,
                    build_time, solve_time, direct_time) -> Result:
    cfg = as_spec(cfg)
    pmp = shooting.pmp
    z = report.z
    lam0, T, _ = shooting.layout.split(z)
    per_segment = max(1, math.ceil(cfg.indirect.dense_points / shooting.layout.segments))
    try:
        t, y = shooting.dense(z, per_segment)
        x, lam = y[:, : pmp.nx], y[:, pmp.nx :]
        u = np.asarray(pmp.control.map(len(t))(x.T, lam.T)).T
        H = np.asarray(pmp.hamiltonian.map(len(t))(x.T, lam.T)).ravel()
        cost = float(shooting.cost(z))
        ok_integration = True
    except RuntimeError:
        t, x, lam, u, H, cost, ok_integration = (np.zeros(0),) * 5 + (float("nan"), False)
    # Jacobi fields from the initial Lagrangian subspace along the extremal (:mod:`.conjugate`).
    conjugate = (first_conjugate_time(pmp, shooting.x0, lam0, float(T), cfg.indirect.dense_points).summary()
                 if ok_integration else {"conjugate_time": None, "conjugate_test": "not computed (no extremal)"})
    nu = pmp.terminal_multipliers(x[-1], lam[-1]) if ok_integration else np.zeros(0)
    # The report stage: Newton's word (necessary); no extremal to certify when it cannot be integrated.
    status, message = ("solved", "converged and verified") if report.converged else ("failed", report.message)
    if ok_integration:
        checks, measured = extremal_checks(cfg, problem, shooting, z, t, x, u, H, conjugate["conjugate_time"],
                                           conjugate_computed=not conjugate["conjugate_test"].startswith("not computed"))
    else:
        checks, measured = [], {}
        status, message = "failed", "the extremal cannot be integrated at the final iterate"
    contact_multipliers = nu[len(nu) - len(contacts):] if contacts else np.zeros(0)
    checks += [Check(f"contact {c.name}", not c.multiplier_sign * k < -1e-9,  # KKT sign of the terminal inequality
                     f"tangential arrival of {c.name}: its multiplier {k:.3g} has the wrong sign")
               for c, k in zip(contacts, contact_multipliers)]
    violation = measured.get("bound_violation", 0.0)
    # The end point of the shooting integration itself (the dense grid's is a second integration).
    boundary = (max(problem.initial.violation(x[0]), problem.terminal.violation(shooting.end_state(z)[: pmp.nx]))
                if ok_integration else float("nan"))
    summary = {
        "status": status,
        "message": message,
        "cost": cost,
        "final_time": float(T),
        "boundary_residual": boundary,
        "shooting_residual": report.residual,
        "max_hamiltonian": float(np.max(np.abs(H))) if ok_integration else float("nan"),
        "costate_initial": np.asarray(lam0, float).tolist(),
        "terminal_multipliers": nu.tolist(),
        "terminal_contacts": [f"{c.name} on its {c.side} bound at t1: d/dt {c.name}(t1) = 0" for c in contacts],
        "terminal_conditions": pmp.problem.terminal.description,
        "newton_iterations": report.iterations,
        "newton_history": report.history,
        "iterations": report.iterations,
        "direct_cost": direct_cost,
        "bound_violation": violation,
        **conjugate,
        "newton_tolerance": report.tolerance,
        "verification": {**{k: v for k, v in measured.items() if k.startswith("verified_")}, "thresholds": dict(THRESHOLDS)},
        **({"max_unit_norm_error": max(pmp.space.unit_norm_error(x), pmp.space.unit_norm_error(shooting.end_state(z)[: pmp.nx]))}
           if problem.rotor_blocks and ok_integration else {}),
        "shooting_segments": shooting.layout.segments,
        "integrator": f"{shooting.flow.kind} ({shooting.flow.steps} steps per segment)" if shooting.flow.kind == "gbs"
        else f"cvodes adams tol {shooting.flow.tol:g}",
        "solve_time_s": solve_time,
        "build_time_s": build_time,
        "direct_time_s": direct_time,
        "problem": problem.name,
        "method": "indirect",
        "method_description": describe(cfg),
        "N": cfg.method.N,
        "config": plain(cfg),
        "geometry": problem.geometry,  # what the views draw (kickocp.kicks.geometry)
        "kickocp_version": __version__,
    }
    outputs = {name: np.asarray(fn.map(len(t))(x.T)).T for name, fn in problem.outputs.items()} if ok_integration else {}
    arrays = {
        "t": t, "state": x, "costate": lam, "t_control": t, "control": u, "control_hamiltonian": H,
        "state_names": np.array(problem.state_names), "control_names": np.array(problem.control_names),
        "costate_names": np.array([f"costate:{n}" for n in pmp.space.costate_names(problem.state_names)]),
        **outputs,
    }
    if direct is not None:
        est = costate_estimate(direct, problem.rotor_blocks)
        arrays.update({"direct:t": np.asarray(direct["t"]), "direct:state": np.asarray(direct["state"]),
                       "direct:costate_nodes": est.nodes})
    # the certify stage the direct method's results pass through too: the first failed check says why
    return certify(Result(summary, arrays), checks, lambda failed: failed[0].reason)


__all__ = ["PMPRefused", "solve_indirect"]
