"""kickocp.studies on real Dask clusters: determinism across worker counts, continuation against
cold solves, resume, an interrupt, a killed worker, and an external scheduler with two workers."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kickocp import load, load_config, solve
from kickocp.config import apply_override, build_spec
from kickocp.studies import open_client, sweep
from kickocp.studies import table
from test_viz_live import default_sigint

pytest.importorskip("distributed")
#: Dask clusters, one at a time: the whole file on one pytest-xdist worker (--dist loadgroup).
# Dask clusters, one at a time (one xdist worker); slow: each test starts processes (28 CPU-s of
# the quick tier together); the quick tier keeps the studies' logic (test_studies_plan.py,
# test_study_outcomes.py).
pytestmark = [pytest.mark.xdist_group("dask"), pytest.mark.slow]

VARY = {"cost.a": "0.5:2.0:6"}


@pytest.fixture(scope="module")
def cfg():
    return apply_override(load_config("configs/planar_front_kick.toml"), "method.N=30")


@pytest.fixture(scope="module")
def client2():
    client, cluster = open_client(workers=2)
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope="module")
def reference(cfg, client2, tmp_path_factory):
    """The study on the 2-worker local cluster."""
    return sweep(cfg, VARY, tmp_path_factory.mktemp("ref"), client=client2)


def _costs(study):
    return [r["cost"] for r in study.rows]


def test_every_point_is_a_result_folder_at_the_cold_optimum(cfg, reference):
    assert reference.solved and len(reference.rows) == 6
    starts = [r["start"] for r in reference.rows]
    assert starts.count("cold") == 1 and starts.count("warm") == 5  # one root for 6 points
    for r in reference.rows:
        point = load(reference.folder / r["folder"])
        assert point.summary["config"]["cost"]["a"] == r["cost.a"] and point.cost == r["cost"]
        fresh = solve(point.summary["config"])  # from the default guess: the same optimum
        assert fresh.solved and abs(fresh.cost - r["cost"]) <= 1e-9 * abs(fresh.cost)
        assert abs(fresh.final_time - r["t1"]) <= 1e-6
    warm = [r["iterations"] for r in reference.rows if r["start"] == "warm"]
    cold = [r["iterations"] for r in reference.rows if r["start"] == "cold"]
    assert max(warm) < min(cold)
    csv = table.read_csv(reference.folder)
    assert [r["cost"] for r in csv] == _costs(reference)  # the exact doubles
    assert {r["worker"] for r in csv} <= {0, 1}


def test_one_and_two_workers_give_bit_identical_costs(cfg, reference, tmp_path):
    one = sweep(cfg, VARY, tmp_path, workers=1)
    assert one.info["workers"] == 1 and reference.info["workers"] == 2
    assert _costs(one) == _costs(reference)
    assert [r["t1"] for r in one.rows] == [r["t1"] for r in reference.rows]
    assert [r["iterations"] for r in one.rows] == [r["iterations"] for r in reference.rows]


def test_with_a_root_per_worker_each_subtree_stays_on_its_roots_worker(cfg, client2, tmp_path):
    """Two roots on two workers: every point runs on the worker that solved its root (the load
    balanced by the forest, not by which worker the scheduler found free)."""
    study = sweep(cfg, {"cost.a": "0.5:2.0:8"}, tmp_path, client=client2, roots=2)
    parent = study.info["parent"]
    worker = {r["index"]: r["worker"] for r in study.rows}

    def root(i):
        return i if parent[i] is None else root(parent[i])

    assert study.solved and len(set(root(i) for i in worker)) == 2
    assert all(worker[i] == worker[root(i)] for i in worker)


def test_resume_skips_solved_points_and_reruns_the_rest(cfg, client2, reference, tmp_path):
    first = sweep(cfg, VARY, tmp_path, client=client2)
    victims = [first.rows[1]["folder"], first.rows[4]["folder"]]
    (tmp_path / victims[0] / "summary.json").unlink()  # lost
    (tmp_path / victims[1] / "summary.json").write_text("{ damaged")  # torn
    again = sweep(cfg, VARY, tmp_path, client=client2)
    rerun = [r["folder"] for r in again.rows if not r["resumed"]]
    assert sorted(rerun) == sorted(victims)
    assert _costs(again) == _costs(reference)
    # a grown grid finds the solved points at their old indices (folders named by config hash)
    grown = sweep(cfg, {"cost.a": [0.2] + list(np.linspace(0.5, 2.0, 6))}, tmp_path, client=client2)
    assert [r["resumed"] for r in grown.rows] == [False] + [True] * 6 and _costs(grown)[1:] == _costs(reference)
    assert grown.rows[1]["folder"] == first.rows[0]["folder"] and grown.rows[1]["index"] == 1
    # a changed config is a different study point: nothing is reused for it
    changed = sweep(apply_override(cfg, "cost.b=0.6"), VARY, tmp_path, client=client2)
    assert not any(r["resumed"] for r in changed.rows)


def test_interrupt_leaves_a_consistent_table_and_resumes(cfg, client2, reference, tmp_path):
    seen = []

    def interrupt_after_two(line):
        seen.append(line)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(cfg, VARY, tmp_path, client=client2, log=interrupt_after_two)
    rows = table.read_csv(tmp_path)
    # Every row is a finished point on disk (a cancelled chain's finished points included).
    assert len(rows) >= 2 and table.read_study(tmp_path)["state"] == "interrupted"
    for r in rows:
        assert load(tmp_path / r["folder"]).cost == r["cost"]
    again = sweep(cfg, VARY, tmp_path, client=client2)
    # (a cancelled chain may still finish a point after the table was written: resumed too)
    assert sum(r["resumed"] for r in again.rows) >= len(rows) and _costs(again) == _costs(reference)


@pytest.mark.slow
def test_a_killed_worker_loses_no_point(cfg, reference, tmp_path):
    import threading

    client, cluster = open_client(workers=2)
    killed, stop = [], threading.Event()

    def kill_a_busy_worker():  # beside the study: SIGKILL the first worker seen running a chain
        while not stop.is_set():
            busy = {w: [t for t in tasks if "kickocp-chain" in t] for w, tasks in client.processing().items()}
            busy = {w: tasks for w, tasks in busy.items() if tasks}
            if busy:
                victim = sorted(busy)[0]
                pid = client.run(os.getpid, workers=[victim])[victim]
                os.kill(pid, signal.SIGKILL)  # the nanny restarts it; its chain reruns
                killed.append((victim, busy[victim]))
                return
            time.sleep(0.002)

    killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
    try:
        killer.start()
        # One root for 12 points: two chains of 5 and 6 points keep both workers busy a while.
        study = sweep(cfg, {"cost.a": "0.5:2.0:12"}, tmp_path, client=client, roots=1)
    finally:
        stop.set()
        killer.join(timeout=30)
        client.close()
        cluster.close()
    assert killed, "no worker was running a chain to be killed"
    assert study.solved and len(table.read_csv(tmp_path)) == 12
    same = sweep(cfg, {"cost.a": "0.5:2.0:12"}, tmp_path / "again", workers=1, roots=1)
    assert _costs(study) == _costs(same)


def _free_env():
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


@pytest.mark.slow
def test_external_scheduler_and_two_workers_give_the_local_table(cfg, reference, tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1 (random ports), always stopped."""
    dask = [sys.executable, "-m", "dask"]  # the `dask` command of this interpreter
    loopback = ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"]  # HTTP endpoints too
    scheduler_file = tmp_path / "scheduler.json"
    procs = []
    env = _free_env()
    try:
        procs.append(subprocess.Popen([*dask, "scheduler", *loopback, "--port", "0",
                                       "--scheduler-file", str(scheduler_file)], env=env, start_new_session=True,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        import json

        deadline, address = time.monotonic() + 60, None
        while address is None and time.monotonic() < deadline:
            try:  # the scheduler writes the file in place: it can exist empty, or half written
                address = json.loads(scheduler_file.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        assert address, "the scheduler did not write its address in 60 s"
        assert address.startswith("tcp://127.0.0.1:")
        for name in ("w1", "w2"):
            procs.append(subprocess.Popen([*dask, "worker", address, *loopback, "--nthreads", "1", "--nworkers", "1",
                                           "--name", name], env=env, start_new_session=True,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as probe:
            probe.wait_for_workers(2, timeout=90)
        from kickocp.cli import main

        out = tmp_path / "study"
        code = main(["sweep", "--config", "configs/planar_front_kick.toml", "--set", "method.N=30", "--vary",
                     "cost.a=0.5:2.0:6", "--scheduler", address, "--out", str(out), "-q"])
        assert code == 0
        remote = table.read_csv(out)
        assert {r["worker"] for r in remote} <= {"w1", "w2"}
        assert [r["cost"] for r in remote] == _costs(reference)
        assert [r["t1"] for r in remote] == [r["t1"] for r in reference.rows]
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


@pytest.mark.slow
def test_cli_sweep_plot_and_errors(tmp_path):
    from kickocp.cli import main

    out = tmp_path / "s"
    args = ["sweep", "--config", "configs/planar_front_kick.toml", "--set", "method.N=20", "--out", str(out), "-q"]
    assert main([*args, "--vary", "cost.a=1,2", "--vary", "cost.b=0.5,1", "--workers", "1", "--plot"]) == 0
    assert (out / "study.csv").is_file() and (out / "figures" / "study_heatmap_cost.png").is_file()
    assert main(["plot", str(out), "--format", "svg"]) == 0 and (out / "figures" / "study_heatmap_cost.svg").is_file()
    toml = tmp_path / "study.toml"  # the grid from the config's [sweep] section
    toml.write_text((Path("configs/planar_front_kick.toml").read_text()
                     + '\n[sweep]\nvary = { "cost.a" = "1:2:2" }\nworkers = 1\n'))
    assert main(["sweep", "--config", str(toml), "--set", "method.N=20", "--out", str(tmp_path / "c"), "-q"]) == 0
    assert [r["cost.a"] for r in table.read_csv(tmp_path / "c")] == [1.0, 2.0]
    assert table.read_study(tmp_path / "c")["workers"] == 1
    assert main([*args, "--vary", "cost.a=1:2"]) == 2
    assert main([*args, "--vary", "cost.a=1,2", "--workers", "0"]) == 2
    assert main([*args]) == 2  # nothing to vary
    assert main([*args, "--vary", "cost.a=1,2", "--scheduler", "no-port"]) == 2
    assert main([*args, "--vary", "cost.a=1,2", "--scheduler", "tcp://127.0.0.1:9", "--workers", "2"]) == 2
    assert main([*args, "--vary", "cost.a=1,2", "--starts", "2"]) == 2  # planar: no starts


def test_curve_figure_plots_the_table(reference):
    from kickocp.studies.plot import curve_figure

    info, rows = table.read_study(reference.folder), table.read_csv(reference.folder)
    fig = curve_figure(info, rows, "cost.a")
    x, y = fig.axes[0].lines[0].get_data()
    assert list(x) == [r["cost.a"] for r in rows] and list(y) == [r["cost"] for r in rows]


def test_a_point_that_fails_from_its_start_is_retried_cold(cfg, tmp_path):
    """A start Ipopt cannot recover from in 25 iterations (a cold solve needs 14): retried from
    the default guess, labelled so, at the optimum of a fresh solve."""
    from kickocp import DirectSolver
    from kickocp.studies.grid import Grid
    from kickocp.studies.plan import plan_points, study_base
    from kickocp.studies.worker import run_point

    limited = apply_override(cfg, "solver.max_iter=25")
    p = plan_points(study_base(limited), Grid.product({"cost.a": [1.0]}))[0]
    nlp = DirectSolver(p.structure).nlp
    bad = {"x": np.full(nlp.guess.size, 10.0), "lam_x": np.zeros(nlp.guess.size),
           "lam_g": np.full(len(nlp.bounds()["lbg"]), 1e3)}
    task = {"index": 0, "config": p.config, "config_hash": p.config_hash, "structure": p.structure,
            "structure_key": p.structure_key, "folder": str(tmp_path / "p"), "parent": 7,
            "start": bad}
    out = run_point(task)
    assert out["row"]["status"] == "solved" and out["row"]["start"] == "retried cold"
    fresh = solve(limited)
    assert out["row"]["cost"] == fresh.cost and out["solution"] is not None
    assert load(tmp_path / "p").summary["study"]["start"] == "retried cold"


def test_heatmap_figure_plots_the_table(tmp_path):
    from kickocp.cli import main
    from kickocp.studies.plot import heatmap_figure

    out = tmp_path / "h"
    assert main(["sweep", "--config", "configs/planar_front_kick.toml", "--set", "method.N=30", "--out", str(out), "-q",
                 "--vary", "cost.a=1,2,3", "--vary", "cost.b=0.5,1", "--workers", "1"]) == 0
    info, rows = table.read_study(out), table.read_csv(out)
    image = heatmap_figure(info, rows, info["keys"]).axes[0].images[0].get_array()
    assert image.shape == (2, 3)  # cost.b up, cost.a across
    for r in rows:
        i, j = np.unravel_index(r["index"], (3, 2))
        assert image[j, i] == r["cost"] and [r["cost.a"], r["cost.b"]] == [[1.0, 2.0, 3.0][i], [0.5, 1.0][j]]


@pytest.mark.slow
def test_starts_run_as_tasks_and_match_the_serial_multistart(client2, tmp_path):
    from kickocp.starts import multistart

    rh = apply_override(load_config("configs/roundhouse_kick.toml"), "method.N=20")
    study = sweep(rh, {"cost.a": [1.0, 1.5]}, tmp_path, client=client2, starts=2, seed=3)
    assert study.solved and [(r["cost.a"], r["start_index"]) for r in study.rows] == [(1.0, 0), (1.0, 1), (1.5, 0), (1.5, 1)]
    for a in (1.0, 1.5):
        serial = multistart(build_spec(apply_override(rh, f"cost.a={a}")), 2, seed=3).summary["starts"]
        mine = [r for r in study.rows if r["cost.a"] == a]
        assert [r["cost"] for r in mine] == [e["cost"] for e in serial]  # deterministic by seed, bit for bit
        assert [r["start"].split(":")[1].split("(")[0].strip() for r in mine] == [e["start"] for e in serial]


@pytest.mark.slow
def test_ctrl_c_leaves_a_consistent_table(tmp_path):
    """SIGINT to a running `kickocp sweep`: exit 130, every row of study.csv a point on disk,
    state "interrupted", and the rerun finishes the study reusing them."""
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "kickocp", "sweep", "--config", "configs/planar_front_kick.toml", "--set", "method.N=30",
           "--vary", "cost.a=0.5:3.0:60", "--workers", "2", "--out", str(out), "-q"]  # ~0.1 s a point
    p = subprocess.Popen(cmd, env=_free_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and p.poll() is None:
            if (out / "study.csv").is_file() and len((out / "study.csv").read_text().splitlines()) > 2:
                break
            time.sleep(0.02)
        assert p.poll() is None, "the study ended before it could be interrupted"
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, err[-2000:]
    rows = table.read_csv(out)
    assert 1 <= len(rows) < 60 and table.read_study(out)["state"] == "interrupted"
    for r in rows:
        assert r["status"] == "solved" and load(out / r["folder"]).cost == r["cost"]
    again = sweep(apply_override(load_config("configs/planar_front_kick.toml"), "method.N=30"),
                  {"cost.a": "0.5:3.0:60"}, out, workers=2)
    assert again.solved and sum(r["resumed"] for r in again.rows) >= len(rows)


def test_mesh_and_bound_sweep_rebuilds_per_mesh_only(cfg, client2, tmp_path):
    """method.N needs a build per value, bounds.final_time is a re-solve: each point equals a
    fresh solve of its config (an active horizon bound included)."""
    study = sweep(cfg, {"method.N": [20, 30], "bounds.final_time": "[0.1,20.0],[0.1,2.3],[0.1,2.2]"}, tmp_path,
                  client=client2)
    assert study.solved and len(study.rows) == 6
    for r in study.rows:
        point = load(tmp_path / r["folder"])
        assert point.summary["N"] == r["method.N"] and point.summary["config"]["bounds"]["final_time"] == r["bounds.final_time"]
        fresh = solve(point.summary["config"])
        assert abs(fresh.cost - r["cost"]) <= 1e-9 * fresh.cost and abs(fresh.final_time - r["t1"]) <= 1e-6
    assert min(r["t1"] for r in study.rows if r["bounds.final_time"][1] == 2.2) == pytest.approx(2.2, abs=1e-9)
    builds = [r for r in study.rows if r["build_time_s"] > 0]
    # each mesh built once per worker at most, never per point; N = 30 may be cached already
    # (the reference study's structure on the same workers): then it is not built again
    assert any(r["method.N"] == 20 for r in builds) and len(builds) <= 2 * 2


@pytest.mark.slow
def test_bench_sweep_script_runs(tmp_path):
    """scripts/bench_sweep.py end to end on a tiny study: it checks the script, never the speed."""
    import json

    js = tmp_path / "b.json"
    p = subprocess.run([sys.executable, "scripts/bench_sweep.py", "--vary", "cost.a=1,1.5,2", "--set", "method.N=30",
                        "--repeat", "1", "--json", str(js), "--figure", str(tmp_path / "c.png")],
                       capture_output=True, text=True, env=_free_env(), timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    report = json.loads(js.read_text())
    assert report["solved"] == 3 and report["costs_identical_1_vs_2_workers"]
    assert report["iterations_per_point_continuation"] < report["iterations_per_point_cold"]
    assert (tmp_path / "c.png").stat().st_size > 1000 and "speed-up" in p.stdout


def test_a_task_that_dies_is_an_error_row_not_a_crash(cfg, tmp_path, monkeypatch):
    """A task that raises outside the point's own solve (its worker lost its disk, or
    KilledWorker) is recorded as error rows of its points; the rest of the study goes on."""
    from distributed import Client, LocalCluster

    from kickocp.studies import engine

    original = engine.run_chain

    def broken_chain(chain):
        if any(t["index"] == 0 for t in chain["points"]):
            raise OSError("the worker lost its disk")
        return original(chain)

    monkeypatch.setattr(engine, "run_chain", broken_chain)
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        study = sweep(cfg, {"cost.a": "0.5:2.0:6"}, tmp_path, client=client, roots=1)
    status = {r["index"]: r["status"] for r in study.rows}
    assert status[0] == "error" and "OSError: the worker lost its disk" in study.rows[0]["message"]
    assert sum(s == "solved" for s in status.values()) >= 3 and not study.solved
