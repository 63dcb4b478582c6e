"""What runs on a Dask worker: one point (or one start) of a study, from plain data to plain data.

A task carries a resolved config and plain arrays, never CasADi objects (they do not pickle
reliably across processes). Each worker process keeps one built :class:`kickocp.DirectSolver`
per problem structure (:data:`_SOLVERS`, keyed by the structure's hash), so a study pays each
build once per worker; a point is a re-solve with its changed parameters and bounds.

Determinism: a point's re-solve starts from exactly the primal-dual arrays its parent in the
continuation forest returned (``task["start"]``), never from whatever the cached solver solved
last, and a cold solve starts from the guess of the structure's config. So a point's result
depends only on its config and its parent's, not on which worker ran it or what ran before.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..schema import ConfigError
from ..result import Result
from ..schema import DIRECT_METHODS

START_FILE = "start.npz"  # a point's NLP primal-dual solution: its children's warm start, after a resume too
# Built solvers a worker keeps, least recently used dropped first: a study over 50 values of
# method.N should not hold 50 NLPs (tens of MB each at large N) in every worker.
MAX_CACHED = 8
_SOLVERS: OrderedDict[str, object] = OrderedDict()
_LOCK = threading.Lock()  # a DirectSolver is not thread-safe; docs recommend one thread per worker anyway


def dask_setup(worker):
    """Dask's preload hook (the cluster preloads this module): the worker's BLAS on at most its
    share of the cores, its own thread count (1 in kickocp's LocalCluster), for its lifetime."""
    from ..threads import limit_process, thread_count

    global _BLAS_LIMIT
    _BLAS_LIMIT = limit_process(max(1, min(thread_count(), int(getattr(worker, "nthreads", 1) or 1))))
    # What every point runs, imported as the worker starts (CasADi and kickocp's solver and
    # certificate: ~0.3 s idle), not inside the study's first task on each worker.
    import importlib

    for name in SOLVE_MODULES:
        importlib.import_module(name)


SOLVE_MODULES = ("kickocp.direct", "kickocp.verify", "kickocp.second_order", "kickocp.structured_certificate",
                 "kickocp.escape")


_BLAS_LIMIT = None  # the worker's threadpoolctl limit, kept for its lifetime


def worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except (ImportError, ValueError):
        return "local"


def worker_address() -> str | None:
    """This Dask worker's address (where the driver may send a task back), None outside one."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return None


def kept(cache: OrderedDict, key: str, build, limit: int):
    """``cache[key]``, built by ``build()`` on first use (the least recently used dropped beyond
    ``limit``), and whether it was built now: a worker process's built solvers."""
    if key in cache:
        cache.move_to_end(key)
        return cache[key], False
    cache[key] = build()
    while len(cache) > limit:
        cache.popitem(last=False)
    return cache[key], True


def cached_solver(key: str, structure: dict):
    """The worker's DirectSolver for ``structure`` (built on first use) and whether it was built now."""
    from ..direct import DirectSolver

    return kept(_SOLVERS, key, lambda: DirectSolver(structure), MAX_CACHED)


def prebuild(key: str, structure: dict) -> str:
    """Build the worker's solver ahead of its first point (run on every worker at the start)."""
    with _LOCK:
        cached_solver(key, structure)
    return worker_name()


def _save_point(folder: Path, result: Result, solution):
    """The point's result folder, its warm start (start.npz) inside it from the same write: one
    round of flushes to disk per point, and never a folder without the start its children need."""
    extra = {}
    if solution is not None:
        arrays = {"x": solution.x, "lam_x": solution.lam_x, "lam_g": solution.lam_g}
        extra[START_FILE] = lambda fh: np.savez(fh, **arrays)
    result.save(folder, extra)


def load_start(folder) -> dict | None:
    path = Path(folder) / START_FILE
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in ("x", "lam_x", "lam_g")}


def full_changes(solver, cfg: dict) -> dict:
    """What sets ``solver`` to ``cfg`` whatever it solved before: every parameter of its problem
    at ``cfg``'s value (a re-solve keeps the last values of the parameters it is not given; a
    cached solver may come from another study), and the bounds where they differ (new bounds
    re-derive the problem: not for nothing)."""
    from ..direct import BOUND_SECTIONS

    changes: dict[str, dict] = {}
    for name in solver.problem.parameters.names:
        section, key = name.split(".", 1)
        changes.setdefault(section, {})[key] = cfg[section][key]
    current = solver.config  # its spec's resolved dict, made once here
    for section in BOUND_SECTIONS:
        differ = {k: v for k, v in cfg.get(section, {}).items() if current[section][k] != v}
        if differ:
            changes.setdefault(section, {}).update(differ)
    return changes


def uses_athlete_starts(cfg: dict) -> bool:
    """Whether ``kickocp solve`` solves ``cfg`` by the athlete kicks' multi-start strategy
    (kickocp.athlete_starts): a study's cold points must then do the same, or they stop at a worse
    local optimum than ``kickocp solve`` of the same config (measured: the front kick at a 0.5045 s
    budget, -13.10736 from the plain guess against -13.11071 from the strategy; docs/studies.md)."""
    from ..methods import start_strategy
    from ..spec import as_spec

    spec = as_spec(cfg)
    return start_strategy(spec) is not None and spec.method.name in DIRECT_METHODS


def _athlete_cold(cfg: dict):
    """(result, solution): the athlete strategy's best result (bit for bit ``kickocp solve``'s),
    and an NLP primal-dual point of it for the point's children: the same optimum re-solved by a
    solver built from that result's trajectory (a few iterations)."""
    from ..athlete_starts import solve_athlete
    from ..direct import DirectSolver

    result = solve_athlete(cfg)
    if not result.solved:
        return result, None
    polish = DirectSolver(cfg, init=result, resolvable=False)
    polished = polish.solve()
    return result, polish.solution if polished.solved else None


def _solve_point(task):
    """(result, how, solution): warm from the parent, retried cold if that fails, or cold."""
    cfg = task["config"]
    with _LOCK:
        try:
            solver, _ = cached_solver(task["structure_key"], task["structure"])
            changes = full_changes(solver, cfg)
            if task["start"] is not None:
                result, how = solver.solve(start=task["start"], **changes), "warm"
                if not result.solved and uses_athlete_starts(cfg):
                    result, solution = _athlete_cold(cfg)
                    return result, "retried athlete starts", solution
                if not result.solved:
                    result, how = solver.solve(warm=False), "retried cold"
            elif uses_athlete_starts(cfg):  # a root: kickocp solve's start, not the plain guess
                result, solution = _athlete_cold(cfg)
                return result, "athlete starts", solution
            else:
                result, how = solver.solve(warm=False, **changes), "cold"
        except ConfigError as exc:
            if "needs a new DirectSolver" not in str(exc):
                raise
            # A change this structure cannot take (a bound that adds a constraint): its own build.
            solver, _ = cached_solver(task["config_hash"], cfg)
            result, how = solver.solve(warm=False, **full_changes(solver, cfg)), "cold (own build)"
        if solver.config != cfg:  # the result must be the point's: a bug otherwise, not a failure
            raise RuntimeError(f"the worker's solver ended at another config than point {task['index']}'s")
        return result, how, solver.solution


def run_point(task: dict) -> dict:
    """Solve one point, write its result folder, return its table row and its solution's arrays."""
    t0 = time.perf_counter()
    folder = Path(task["folder"])
    row = {"index": task["index"], "worker": worker_name(), "parent": task["parent"]}
    try:
        result, how, solution = _solve_point(task)
    except Exception as exc:  # a crash at one point is that point's failure, not the study's
        return {"row": {**row, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                        "traceback": traceback.format_exc()}, "solution": None}
    result.summary["study"] = {"index": task["index"], "start": how, "parent": task["parent"],
                               "worker": row["worker"], "config_hash": task["config_hash"]}
    solved = result.solved
    _save_point(folder, result, solution if solved else None)
    start = ({"x": solution.x.copy(), "lam_x": solution.lam_x.copy(), "lam_g": solution.lam_g.copy()}
             if solved else None)
    return {"row": {**row, **summary_row(result.summary), "task_time_s": time.perf_counter() - t0}, "solution": start}


def run_chain(chain: dict) -> list[dict]:
    """Points each the continuation child of the one before, the first from ``chain["start"]``:
    each warm from its parent's solution, or, after a failed parent, from the start that parent
    had (its nearest solved ancestor's), as the driver would have given it."""
    start, outs, address = chain["start"], [], worker_address()
    for task in chain["points"]:
        out = run_point({**task, "start": start})
        outs.append({**out, "address": address})
        if out["solution"] is not None:
            start = out["solution"]
    return outs


# Headline figures a problem may put in its summary (athlete kicks: the toe speed at the target).
HEADLINE_KEYS = ("toe_speed", "toe_speed_at_target", "toe_speed_along_strike", "strike_speed", "max_toe_speed",
                 "peak_toe_speed")


def summary_row(s: dict) -> dict:
    """The table's columns of one point's summary."""
    study = s.get("study", {})
    row = {"status": s["status"], "message": s.get("message", ""), "cost": s.get("cost"), "t1": s.get("final_time"),
           "iterations": s.get("iterations"), "solve_time_s": s.get("solve_time_s"),
           "build_time_s": s.get("build_time_s"), "boundary_residual": s.get("boundary_residual"),
           "max_defect": s.get("max_defect"), "start": study.get("start", ""), "worker": study.get("worker", ""),
           "parent": study.get("parent"), "config_hash": study.get("config_hash", "")}
    kick = s.get("kick", {})  # the athlete kicks keep theirs in the summary's "kick" section: the named ones only
    figures = {**s, **{k: v for k, v in (kick.items() if isinstance(kick, dict) else ()) if k in HEADLINE_KEYS}}
    for key, value in figures.items():  # the named ones, and any other scalar "...speed..." figure
        if (key in HEADLINE_KEYS or "speed" in key) and isinstance(value, (int, float)) and not isinstance(value, bool):
            row[key] = float(value)
    return row


def run_start(task: dict) -> dict:
    """One of ``--starts K``: the K-th deterministic start of kickocp.starts (seeded), solved."""
    from ..kicks import build_problem
    from ..direct import solve
    from ..starts import start_guesses

    t0 = time.perf_counter()
    cfg, k = task["config"], task["start_index"]
    row = {"index": task["index"], "worker": worker_name(), "parent": None}
    try:
        name, guess = start_guesses(cfg, k + 1, task["seed"])[k]
        result = solve(cfg, problem=build_problem(cfg), guess=guess)
    except Exception as exc:
        return {"row": {**row, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                        "traceback": traceback.format_exc()}, "solution": None}
    result.summary["study"] = {"index": task["index"], "start": f"start {k}: {name} (seed {task['seed']})",
                               "parent": None, "worker": row["worker"], "config_hash": task["config_hash"]}
    result.save(task["folder"])
    return {"row": {**row, **summary_row(result.summary), "task_time_s": time.perf_counter() - t0}, "solution": None}
