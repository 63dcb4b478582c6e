"""The study driver: a Dask client, the points submitted along the continuation forest, the
table written as they finish, resume from an earlier run of the same study.

The driver holds no solver. It submits a point once its parent has finished (the parent's
primal-dual solution is a task argument: plain arrays), writes the table after every point, and
never depends on which worker finished first: the forest and every task's inputs are fixed by the
grid, so 1 and 8 workers give the same numbers. A worker that dies takes only its running task
with it; the scheduler reruns that task on another worker (finished points are on disk already).
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

from ..result import load
from ..schema import ConfigError
from . import table
from .plan import Point, prepare
from .progress import StudyProgress
from .worker import load_start, prebuild, run_chain, run_start


# A task solves a chain of up to this many points, each warm from the one before: a warm re-solve
# of the planar kick takes 15 ms, a Dask task's round trip a few ms, and Dask's own advice is
# tasks of 100 ms and more. Chains are cut at roots so that a root's branches start together.
MAX_CHAIN = 8


class Study:
    """A finished (or interrupted) study: its folder, its rows (by index) and study.json."""

    def __init__(self, folder: Path, rows: list[dict], info: dict):
        self.folder, self.rows, self.info = folder, sorted(rows, key=lambda r: r["index"]), info

    @property
    def solved(self) -> bool:
        return len(self.rows) == self.info["points"] and all(r["status"] == "solved" for r in self.rows)

    def __repr__(self):
        n = sum(r["status"] == "solved" for r in self.rows)
        return f"Study({str(self.folder)!r}: {n}/{self.info['points']} points solved)"


def open_client(scheduler: str = "", workers: int = 0):
    """``(client, cluster)``: a client of ``scheduler``, or of a new LocalCluster with ``workers``
    single-threaded worker processes (0: one per core; cluster is None for an external scheduler)."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:  # ValueError: not an address (no port)
            raise ConfigError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    n = workers or os.cpu_count() or 1
    # processes: CasADi and Ipopt hold the GIL, threads would not run in parallel.
    # Loopback only, the scheduler's HTTP endpoints (it has them without a dashboard) on a free
    # port rather than 8787 (taken by any other cluster); each worker imports kickocp (CasADi: a
    # third of a second) as it starts, not in its first task.
    import dask

    with dask.config.set(QUIET_CLUSTER):  # read by the scheduler here and sent to each worker by its nanny
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               host="127.0.0.1", scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.ERROR, preload=["kickocp.studies.worker"])
    return Client(cluster), cluster


# The local cluster's own periodic work, made rare: with one worker per core there is no spare core
# for it, and every CPU-second it takes is the study's. Dask's defaults (a statistical profiler
# sampling each worker's task thread every 10 ms, event-loop health checks every 20 ms, system
# metrics every 500 ms, memory checks every 100 ms) kept an idle 2-worker cluster at 0.11 cores
# (0.21 s of the driver's and 0.33 s of the workers' CPU in 5 s), and cost the planar 16-point
# study 0.2 s of its 1.6 s of CPU (driver 0.22 -> 0.15 s, workers 1.38 -> 1.2 s; loaded machine,
# CPU times). Idle with these: 0.012 cores. No dashboard profile; a worker over its memory limit
# is still stopped, within a second.
QUIET_CLUSTER = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s", "distributed.worker.memory.monitor-interval": "1s"}


def _earlier(folder: Path) -> dict[str, list[str]]:
    """Point folders already in ``folder`` by the part of their name after the index (the config
    hash): a grown or reordered grid finds its points at their old indices."""
    out: dict[str, list[str]] = {}
    if folder.is_dir():
        for entry in sorted(os.scandir(folder), key=lambda e: e.name):
            if entry.is_dir() and entry.name.startswith("p") and "-" in entry.name:
                out.setdefault(entry.name.split("-", 1)[1], []).append(entry.name)
    return out


def _resumed(point: Point, folder: Path, earlier: dict[str, list[str]]) -> tuple[dict, dict | None] | None:
    """The row (its ``folder`` included) and warm start of a point solved earlier for the same
    resolved config, or None."""
    tail = point.folder_name.split("-", 1)[1]
    names = [point.folder_name] + [n for n in earlier.get(tail, []) if n != point.folder_name]
    for name in names:
        where = folder / name
        try:
            result = load(where)
        except (OSError, ValueError):
            continue
        study = result.summary.get("study", {})
        if not result.solved or study.get("config_hash") != point.config_hash:
            continue
        start = load_start(where) if point.start_index is None else None
        if point.start_index is None and start is None:
            continue
        from .worker import summary_row

        return {"index": point.index, **summary_row(result.summary), "folder": name}, start
    return None


def sweep(config: dict, vary: dict | None = None, out=None, *, workers: int | None = None, scheduler: str | None = None,
          starts: int | None = None, seed: int | None = None, roots: int | None = None, progress: bool = False,
          client=None, log=None) -> Study:
    """Run a study of ``config`` over ``vary`` (``{"cost.a": [0.5, 1.0], ...}``; default: the
    config's ``[sweep]`` section) and return it; the keyword arguments override ``[sweep]``.

    ``out`` is the study folder (point folders ``p0000-<hash>`` inside, ``study.csv``,
    ``study.json``); a second run with the same folder skips the points already solved. ``client``
    runs on an existing ``distributed.Client`` (it is left open).
    """
    plan = prepare(config, vary, workers=workers, scheduler=scheduler, starts=starts, seed=seed, roots=roots)
    grid, points, roots, parent, sw = plan.grid, plan.points, plan.roots, plan.parent, plan.sweep
    folder = Path(out) if out is not None else Path("results") / "study"
    folder.mkdir(parents=True, exist_ok=True)
    info = {"keys": list(grid.keys), "shape": list(grid.shape) if grid.shape else None, "points": len(points),
            "grid_points": [list(p) for p in grid.points], "roots": roots, "parent": parent,
            "starts": sw.starts, "seed": sw.seed, "scheduler": sw.scheduler or "local", "state": "running"}
    own = client is None
    if own:
        client, cluster = open_client(sw.scheduler, sw.workers)
    else:
        cluster = None
    try:
        info["workers"] = len(client.nthreads())  # (scheduler_info() lists only the first few)
        return _run(client, points, grid, parent, folder, info, progress, log)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


def _run(client, points, grid, parent, folder, info, show, log) -> Study:
    from distributed import as_completed

    by_index = {p.index: p for p in points}
    rows: dict[int, dict] = {}
    solutions: dict[int, dict | None] = {}  # grid index -> warm start its children use
    starts_mode = info["starts"] > 0
    earlier = _earlier(folder)
    for p in points:
        old = _resumed(p, folder, earlier)
        if old is not None:
            rows[p.index] = {**old[0], "resumed": True, **_values_of(p)}
            solutions[p.index] = old[1]
    bar = StudyProgress(len(points), skipped=len(rows), force=show is True, stream=None)
    if show is False:
        bar.active = False
    table.write_study(folder, info)
    table.write_csv(folder, info["keys"], list(rows.values()))
    t0 = time.perf_counter()

    children: dict[int, list[int]] = {}
    for i, q in enumerate(parent):
        if q is not None:
            children.setdefault(q, []).append(i)
    start_of: dict[int, dict | None] = {}  # the warm start a point is submitted with
    # With at least as many roots as workers, each root's subtree stays on the worker that solved
    # the root (a preference: another worker takes it if that one is gone). Left to the
    # scheduler, planar 16 points on 2 workers ran its chains 4 + 4 on one worker and 3 + 3 on
    # the other after the roots (9 points against 7); kept home, 8 and 8. Where it runs never
    # changes a point's result (its inputs are fixed by the grid).
    root_of = list(range(len(parent)))
    for i in range(len(parent)):
        while parent[root_of[i]] is not None:
            root_of[i] = parent[root_of[i]]
    home: dict[int, str] = {}  # root -> the address of the worker that solved it
    keep_home = not starts_mode and parent.count(None) >= len(client.nthreads())

    def task_for(p: Point) -> dict:
        task = {"index": p.index, "config": p.spec if starts_mode else p.config, "config_hash": p.config_hash,
                "structure": p.structure,
                "structure_key": p.structure_key, "folder": str(folder / p.folder_name),
                "parent": None if starts_mode else parent[p.index], "start": start_of.get(p.index),
                "start_index": p.start_index, "seed": info["seed"]}
        return task

    futures = {}

    def submit(chain: list[Point]):
        """One task: a start, or a chain of points each warm from the one before (its parent)."""
        head = chain[0]
        if starts_mode:
            fn, arg, kind = run_start, task_for(head), "start"
        else:
            fn, arg, kind = run_chain, {"points": [task_for(p) for p in chain], "start": start_of.get(head.index)}, "chain"
        # Longer chains first: the two workers then end together (planar 16 points: chains of 4, 4,
        # 3, 3 after the roots run 4 + 3 on each worker, not 3 + 3 on one and 4 + 4 on the other).
        where = home.get(root_of[head.index]) if keep_home else None
        placed = {"workers": [where], "allow_other_workers": True} if where else {}
        fut = client.submit(fn, arg, key=f"kickocp-{kind}-{head.index}-{head.config_hash[:16]}-{time.time_ns()}",
                            pure=False, priority=len(chain), **placed)
        futures[fut] = [p.index for p in chain]
        submitted.update(futures[fut])
        return fut

    def chain_from(head: Point) -> list[Point]:
        """``head`` and, unless it is a root (whose other branches should not wait for this one),
        its first child, that one's first child, ... : up to MAX_CHAIN points not yet done."""
        chain = [head]
        while parent[head.index] is not None and len(chain) < MAX_CHAIN:
            nxt = [j for j in children.get(chain[-1].index, []) if j not in rows and j not in submitted]
            if not nxt:
                break
            chain.append(by_index[nxt[0]])
        return chain

    submitted: set[int] = set()
    builds = []
    if starts_mode:
        first = [[p] for p in points if p.index not in rows]
    else:
        # With one structure, every worker builds it first, all at once, not one after the other
        # as points reach it (the futures are kept: a dropped future is cancelled). With several
        # (a varied N), a worker builds what its points need.
        structures = {p.structure_key: p for p in points}
        builds = [client.submit(prebuild, p.structure_key, p.structure, workers=[address], pure=False,
                                key=f"kickocp-build-{p.structure_key[:16]}-{address}-{time.time_ns()}")
                  for p in (structures.values() if len(structures) == 1 else ()) for address in client.nthreads()]
        first = []
        for p in _ready(points, parent, rows, solutions, start_of, submitted):
            first.append(chain_from(p))
            submitted.update(q.index for q in first[-1])
        submitted.clear()
    ac = as_completed([submit(c) for c in first])
    running = sum(map(len, first))
    try:
        bar.update(running)
        for fut in ac:
            indices = futures.pop(fut)
            try:
                outs = fut.result()
            except Exception as exc:  # the task itself died (KilledWorker: its workers kept dying at it)
                message = f"{type(exc).__name__}: {exc}"[:500]
                outs = [{"row": {"index": i, "status": "error", "message": message, "worker": "", "parent": parent[i]
                                 if not starts_mode else None}, "solution": None} for i in indices]
            outs = outs if isinstance(outs, list) else [outs]
            for i, out in zip(indices, outs):
                running -= 1
                p = by_index[i]
                row = {**out["row"], "resumed": False, "folder": p.folder_name, **_values_of(p)}
                rows[i] = row
                solutions[i] = out["solution"]
                if keep_home and parent[i] is None and out.get("address"):
                    home[i] = out["address"]
                bar.update(running, row["status"] == "solved")
                if log:
                    log(_row_line(row, info["keys"]))
            if not starts_mode:  # the children first: the workers need not wait for the table's write
                for i in indices:
                    for q in _ready([by_index[j] for j in children.get(i, [])], parent, rows, solutions, start_of,
                                    submitted):
                        chain = chain_from(q)
                        ac.add(submit(chain))
                        running += len(chain)
                bar.update(running)
            table.write_csv(folder, info["keys"], list(rows.values()))
        info["state"] = "finished"
    except KeyboardInterrupt:
        info["state"] = "interrupted"
        for fut in list(futures):
            fut.cancel()
        raise
    finally:
        bar.finish()
        info["elapsed_s"] = time.perf_counter() - t0
        # Points a cancelled chain finished are on disk: the table lists them too.
        for p in points:
            if p.index not in rows:
                old = _resumed(p, folder, {})
                if old is not None:
                    rows[p.index] = {**old[0], "resumed": False, **_values_of(p)}
        info["solved"] = sum(r["status"] == "solved" for r in rows.values())
        table.write_csv(folder, info["keys"], list(rows.values()))
        table.write_parquet(folder, info["keys"], list(rows.values()))
        table.write_study(folder, info)
    return Study(folder, list(rows.values()), info)


def _ready(points, parent, rows, solutions, start_of, submitted) -> list[Point]:
    """Those of ``points`` not yet run whose parent has finished (or that are roots); each gets
    as its start the solution of its nearest solved ancestor (None: cold)."""
    out = []
    for p in points:
        i = p.index
        if i in rows or i in submitted:
            continue
        q = parent[i]
        if q is not None and q not in rows:
            continue
        while q is not None and solutions.get(q) is None:  # a failed parent: its nearest solved ancestor
            q = parent[q]
        start_of[i] = solutions.get(q) if q is not None else None
        out.append(p)
    return out


def _values_of(p: Point) -> dict:
    out = dict(p.values)
    if p.start_index is not None:
        out["start_index"] = p.start_index
    return out


def _row_line(row, keys) -> str:
    values = "  ".join(f"{k}={row.get(k)!r}" for k in keys)
    cost = row.get("cost")
    cost = f"{cost:.10g}" if isinstance(cost, float) else "-"
    return f"  point {row['index']}: {values}  {row['status']}  cost {cost}  {row.get('start', '')}  on {row['worker']}"
