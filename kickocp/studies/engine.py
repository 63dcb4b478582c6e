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
from typing import Iterator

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
    """Submit the points (:class:`_StudyRun` decides what and where), follow their tasks as they
    finish, and keep the table, the progress bar and study.json up to date."""
    from distributed import as_completed

    run = _StudyRun(client, points, parent, folder, info)
    bar = StudyProgress(len(points), skipped=len(run.rows), force=show is True, stream=None)
    if show is False:
        bar.active = False
    table.write_study(folder, info)
    table.write_csv(folder, info["keys"], list(run.rows.values()))
    t0 = time.perf_counter()
    first = run.first_chains()
    ac = as_completed([run.submit(c) for c in first])
    running = sum(map(len, first))
    try:
        bar.update(running)
        for fut in ac:
            indices, done = run.finished(fut)
            for row in done:
                running -= 1
                bar.update(running, row["status"] == "solved")
                if log:
                    log(_row_line(row, info["keys"]))
            if not run.starts_mode:  # the children first: the workers need not wait for the table's write
                for chain in run.next_chains(indices):
                    ac.add(run.submit(chain))
                    running += len(chain)
                bar.update(running)
            table.write_csv(folder, info["keys"], list(run.rows.values()))
        info["state"] = "finished"
    except KeyboardInterrupt:
        info["state"] = "interrupted"
        for fut in list(run.indices_of):
            fut.cancel()
        raise
    finally:
        bar.finish()
        info["elapsed_s"] = time.perf_counter() - t0
        run.collect_cancelled()
        rows = list(run.rows.values())
        info["solved"] = sum(r["status"] == "solved" for r in rows)
        table.write_csv(folder, info["keys"], rows)
        table.write_parquet(folder, info["keys"], rows)
        table.write_study(folder, info)
    return Study(folder, list(run.rows.values()), info)


class _StudyRun:
    """What the driver knows of a running study, and what it submits next.

    ``rows`` and ``solutions``: the finished points (resumed ones included) and the warm starts
    their children use; ``start_of``: the start each point was submitted with; ``submitted``: the
    points in tasks not yet finished, ``indices_of`` their points by future. The forest
    (``parent``, ``children``, ``root_of``) is the grid's and never changes.
    """

    def __init__(self, client, points: list[Point], parent: list[int | None], folder: Path, info: dict):
        self.client, self.points, self.parent, self.folder, self.info = client, points, parent, folder, info
        self.by_index = {p.index: p for p in points}
        self.starts_mode = info["starts"] > 0
        self.rows: dict[int, dict] = {}
        self.solutions: dict[int, dict | None] = {}  # grid index -> warm start its children use
        self.start_of: dict[int, dict | None] = {}  # the warm start a point is submitted with
        self.submitted: set[int] = set()
        self.indices_of: dict = {}  # future -> the indices of its points
        self.builds: list = []  # the prebuild futures: kept, as a dropped future is cancelled
        earlier = _earlier(folder)
        for p in points:
            old = _resumed(p, folder, earlier)
            if old is not None:
                self.rows[p.index] = {**old[0], "resumed": True, **_values_of(p)}
                self.solutions[p.index] = old[1]
        self.children: dict[int, list[int]] = {}
        for i, q in enumerate(parent):
            if q is not None:
                self.children.setdefault(q, []).append(i)
        # With at least as many roots as workers, each root's subtree stays on the worker that solved
        # the root (a preference: another worker takes it if that one is gone). Left to the
        # scheduler, planar 16 points on 2 workers ran its chains 4 + 4 on one worker and 3 + 3 on
        # the other after the roots (9 points against 7); kept home, 8 and 8. Where it runs never
        # changes a point's result (its inputs are fixed by the grid).
        self.root_of = list(range(len(parent)))
        for i in range(len(parent)):
            while parent[self.root_of[i]] is not None:
                self.root_of[i] = parent[self.root_of[i]]
        self.home: dict[int, str] = {}  # root -> the address of the worker that solved it
        self.keep_home = not self.starts_mode and parent.count(None) >= len(client.nthreads())

    def task_for(self, p: Point) -> dict:
        return {"index": p.index, "config": p.spec if self.starts_mode else p.config, "config_hash": p.config_hash,
                "structure": p.structure,
                "structure_key": p.structure_key, "folder": str(self.folder / p.folder_name),
                "parent": None if self.starts_mode else self.parent[p.index], "start": self.start_of.get(p.index),
                "start_index": p.start_index, "seed": self.info["seed"]}

    def submit(self, chain: list[Point]):
        """One task: a start, or a chain of points each warm from the one before (its parent)."""
        head = chain[0]
        if self.starts_mode:
            fn, arg, kind = run_start, self.task_for(head), "start"
        else:
            fn, arg, kind = run_chain, {"points": [self.task_for(p) for p in chain], "start": self.start_of.get(head.index)}, "chain"
        # Longer chains first: the two workers then end together (planar 16 points: chains of 4, 4,
        # 3, 3 after the roots run 4 + 3 on each worker, not 3 + 3 on one and 4 + 4 on the other).
        where = self.home.get(self.root_of[head.index]) if self.keep_home else None
        placed = {"workers": [where], "allow_other_workers": True} if where else {}
        fut = self.client.submit(fn, arg, key=f"kickocp-{kind}-{head.index}-{head.config_hash[:16]}-{time.time_ns()}",
                                 pure=False, priority=len(chain), **placed)
        self.indices_of[fut] = [p.index for p in chain]
        self.submitted.update(self.indices_of[fut])
        return fut

    def chain_from(self, head: Point) -> list[Point]:
        """``head`` and, unless it is a root (whose other branches should not wait for this one),
        its first child, that one's first child, ... : up to MAX_CHAIN points not yet done."""
        chain = [head]
        while self.parent[head.index] is not None and len(chain) < MAX_CHAIN:
            nxt = [j for j in self.children.get(chain[-1].index, []) if j not in self.rows and j not in self.submitted]
            if not nxt:
                break
            chain.append(self.by_index[nxt[0]])
        return chain

    def first_chains(self) -> list[list[Point]]:
        """The tasks to start with: every start not done (``--starts``), or the chains from the
        points ready now (roots, children of resumed points)."""
        if self.starts_mode:
            return [[p] for p in self.points if p.index not in self.rows]
        # With one structure, every worker builds it first, all at once, not one after the other
        # as points reach it. With several (a varied N), a worker builds what its points need.
        structures = {p.structure_key: p for p in self.points}
        self.builds = [self.client.submit(prebuild, p.structure_key, p.structure, workers=[address], pure=False,
                                          key=f"kickocp-build-{p.structure_key[:16]}-{address}-{time.time_ns()}")
                       for p in (structures.values() if len(structures) == 1 else ()) for address in self.client.nthreads()]
        first = []
        for p in _ready(self.points, self.parent, self.rows, self.solutions, self.start_of, self.submitted):
            first.append(self.chain_from(p))
            self.submitted.update(q.index for q in first[-1])  # no two first chains share a point
        self.submitted.clear()  # submit() marks them
        return first

    def finished(self, fut) -> tuple[list[int], list[dict]]:
        """A finished task's points and their rows, recorded (a task that died: an error row each)."""
        indices = self.indices_of.pop(fut)
        try:
            outs = fut.result()
        except Exception as exc:  # the task itself died (KilledWorker: its workers kept dying at it)
            message = f"{type(exc).__name__}: {exc}"[:500]
            outs = [{"row": {"index": i, "status": "error", "message": message, "worker": "", "parent": self.parent[i]
                             if not self.starts_mode else None}, "solution": None} for i in indices]
        outs = outs if isinstance(outs, list) else [outs]
        rows = []
        for i, out in zip(indices, outs):
            p = self.by_index[i]
            row = {**out["row"], "resumed": False, "folder": p.folder_name, **_values_of(p)}
            self.rows[i] = row
            self.solutions[i] = out["solution"]
            if self.keep_home and self.parent[i] is None and out.get("address"):
                self.home[i] = out["address"]
            rows.append(row)
        return indices, rows

    def next_chains(self, indices: list[int]) -> Iterator[list[Point]]:
        """The chains from the children of ``indices`` that are ready now, one at a time: the
        caller submits each before the next is made, which then skips its points."""
        for i in indices:
            for q in _ready([self.by_index[j] for j in self.children.get(i, [])], self.parent, self.rows,
                            self.solutions, self.start_of, self.submitted):
                yield self.chain_from(q)

    def collect_cancelled(self) -> None:
        """Points a cancelled chain finished are on disk: the table lists them too."""
        for p in self.points:
            if p.index not in self.rows:
                old = _resumed(p, self.folder, {})
                if old is not None:
                    self.rows[p.index] = {**old[0], "resumed": False, **_values_of(p)}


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
