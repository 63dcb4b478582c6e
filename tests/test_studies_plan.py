"""kickocp.studies without a cluster: values, grids, the continuation forest, point plans, table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kickocp import load_config
from kickocp.config import ConfigError, resolve
from kickocp.studies import table
from kickocp.studies.grid import Grid, choose_roots, continuation_forest, parse_values, parse_vary
from kickocp.studies.plan import grid_of, plan_points, study_base


def test_values_linspace_lists_and_integers():
    values = parse_values("cost.a", "0.5:2.0:16")
    assert values == pytest.approx(np.linspace(0.5, 2.0, 16), rel=1e-12, abs=0)
    # short reprs (study.csv prints repr): 1.2, not linspace's 1.2000000000000002
    assert [repr(v) for v in values] == [f"{0.5 + 0.1 * i:.1f}" for i in range(16)]
    fine = parse_values("cost.a", "1:1.000000000001:3")  # finer than 12 digits: kept distinct, as linspace gives them
    assert len(set(fine)) == 3 and fine == list(np.linspace(1, 1.000000000001, 3))
    assert parse_values("cost.a", "1,2.5") == [1.0, 2.5]
    assert parse_values("method.N", "20:40:3") == [20, 30, 40]
    assert parse_values("bounds.final_time", "[0.1,2],[0.1,5]") == [[0.1, 2], [0.1, 5]]
    assert parse_values("method.name", "collocation,ms") == ["collocation", "ms"]
    assert parse_vary(["cost.a=1,2", "cost.b=3"]) == {"cost.a": [1.0, 2.0], "cost.b": [3.0]}


@pytest.mark.parametrize("key, spec, words", [
    ("cost.a", "1:2", "lo:hi:n"), ("cost.a", "1:2:0", "n must be"), ("method.N", "20:41:3", "is an integer"),
    ("cost.zz", "1", "not a config key"), ("cost", "1", "a section"), ("sweep.workers", "1,2", "its own"),
    ("cost.a", "1,1", "repeated"), ("cost.a", "1:inf:3", "finite"), ("cost.a", "1:2:1e9", "n must be"),
])
def test_bad_values_are_one_line_errors(key, spec, words):
    with pytest.raises(ConfigError, match=words):
        parse_values(key, spec)


def test_bad_point_values_fail_before_anything_runs():
    base = study_base(load_config("configs/planar_front_kick.toml"))
    with pytest.raises(ConfigError, match="study point 1 .*cost.a.*non-negative"):
        plan_points(base, Grid.product({"cost.a": [1.0, -1.0]}))
    with pytest.raises(ConfigError, match="does not apply to problem 'planar_front_kick'"):  # a roundhouse key
        plan_points(base, Grid.product({"target.hip_angle": [3.0]}))
    with pytest.raises(ConfigError, match="not a config key of problem 'planar_front_kick'"):
        parse_values("target.hip_angle", "1,2", "planar_front_kick")
    assert parse_values("target.hip_angle", "1,2", "roundhouse_kick") == [1.0, 2.0]
    with pytest.raises(ConfigError, match="indirect"):
        plan_points(resolve({"method": {"name": "indirect"}}), Grid.product({"cost.a": [1.0]}))


@pytest.mark.parametrize("shape, roots", [((16,), 0), ((16,), 1), ((5, 4), 0), ((3, 3, 3), 2), ((1,), 0), ((7,), 3)])
def test_forest_spans_the_grid_along_neighbours(shape, roots):
    grid = Grid.product({f"cost.{k}": list(np.arange(n) + 1.0) for k, n in zip(("a", "b", "power_weight"), shape)})
    chosen, parent = continuation_forest(grid, choose_roots(grid, roots))
    assert chosen == choose_roots(grid, roots)
    assert len(set(chosen)) == len(chosen) and all(parent[r] is None for r in chosen)
    for i, q in enumerate(parent):
        if q is None:
            assert i in chosen
            continue
        assert i in grid.neighbours(q)  # one grid step
        seen, j = {i}, q  # and the chain reaches a root without a cycle
        while parent[j] is not None:
            assert j not in seen
            seen.add(j)
            j = parent[j]
        assert j in chosen
    # fixed by the grid alone: the same forest every time
    assert continuation_forest(grid, choose_roots(grid, roots))[1] == parent


def test_forest_edges_stay_within_a_structure():
    grid = Grid.product({"method.N": [20, 30, 40], "cost.a": [1.0, 2.0, 3.0, 4.0, 5.0]})
    group = [grid.values(i)["method.N"] for i in range(len(grid))]
    roots, parent = continuation_forest(grid, choose_roots(grid, 1), group)
    assert sorted(grid.values(r)["method.N"] for r in roots) == [20, 30, 40]  # one root per mesh
    assert all(q is None or group[q] == group[i] for i, q in enumerate(parent))
    assert sum(q is None for q in parent) == 3


def test_auto_roots_shorten_the_chains():
    grid = Grid.product({"cost.a": list(np.linspace(0.5, 2.0, 16))})
    assert choose_roots(grid) == [3, 11]  # one per 8 points, at the centres of the halves
    assert choose_roots(grid, 1) == [7]


def test_structure_takes_parameters_and_bounds_not_the_mesh():
    base = study_base(load_config("configs/planar_front_kick.toml"))
    points = plan_points(base, Grid.product({"cost.a": [1.0, 2.0], "bounds.final_time": [[0.1, 5.0]],
                                             "method.N": [20, 30]}))
    assert len(points) == 4
    assert points[0].changes == {"cost": {"a": 1.0}, "bounds": {"final_time": [0.1, 5.0]}}
    assert points[0].structure["method"]["N"] == 20 and points[0].structure["cost"]["a"] == base["cost"]["a"]
    assert points[0].structure_key == points[2].structure_key != points[1].structure_key  # N=20 twice, N=30
    assert len({p.config_hash for p in points}) == 4
    assert points[3].config["cost"]["a"] == 2.0 and points[3].config["method"]["N"] == 30
    # how a study runs is not part of what a point solves
    assert plan_points(study_base(resolve({**base, "sweep": {"workers": 3}})), Grid.product({"cost.a": [1.0]}))[0].config_hash \
        == plan_points(base, Grid.product({"cost.a": [1.0]}))[0].config_hash


def test_sweep_section_defines_a_grid_or_a_list():
    sw = resolve({"sweep": {"vary": {"cost.a": "1:2:3", "cost.b": [0.5, 1]}}})["sweep"]
    grid = grid_of(sw, None)
    assert grid.shape == (3, 2) and grid.points[1] == (1.0, 1.0)
    listed = grid_of(resolve({"sweep": {"points": {"keys": ["cost.a"], "values": [[1.0], [3.0]]}}})["sweep"], None)
    assert listed.shape is None and listed.points == ((1.0,), (3.0,)) and listed.neighbours(0) == [1]
    with pytest.raises(ConfigError, match="unknown config key 'sweep.wokers'"):
        resolve({"sweep": {"wokers": 2}})


def test_table_round_trips_exact_doubles(tmp_path):
    rows = [{"index": 1, "cost.a": 0.1 + 0.2, "status": "failed", "cost": math.nan, "message": "x, \"y\""},
            {"index": 0, "cost.a": 1 / 3, "status": "solved", "cost": 2 / 3, "toe_speed": 9.5}]
    table.write_csv(tmp_path, ["cost.a"], rows)
    back = table.read_csv(tmp_path)
    assert [r["index"] for r in back] == [0, 1]
    assert back[0]["cost.a"] == 1 / 3 and back[0]["cost"] == 2 / 3 and back[1]["cost.a"] == 0.1 + 0.2
    assert math.isnan(back[1]["cost"]) and back[1]["message"] == "x, \"y\"" and back[0]["toe_speed"] == 9.5
    header = (tmp_path / "study.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["index", "cost.a", "status", "cost", "t1", "toe_speed"]


def test_progress_line_counts_and_estimates():
    import io

    from kickocp.studies.progress import StudyProgress

    stream = io.StringIO()
    bar = StudyProgress(10, skipped=2, stream=stream)
    assert not bar.active  # not a terminal: quiet
    bar.update(3, True)
    assert stream.getvalue() == ""
    bar = StudyProgress(10, skipped=2, stream=stream, force=True)
    bar.update(2, True)
    bar.update(1, False)
    line = bar.line(1)
    assert "4/10 done (2 from before), 1 failed, 1 running" in line and "s left" in line
    assert stream.getvalue().startswith("\r  study: 3/10 done")


def test_docs_quote_the_optima_of_the_study():
    """docs/studies.md's table of the benchmark study: each quote is a fresh solve, rounded."""
    from pathlib import Path

    from kickocp import apply_override, solve

    text = (Path(__file__).resolve().parents[1] / "docs" / "studies.md").read_text()
    lines = text[text.index("| cost.a | cost | t1 |"):].splitlines()[2:]
    table = lines[:next((i for i, line in enumerate(lines) if not line.startswith("|")), len(lines))]  # that table only
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in table]
    assert len(rows) == 3
    cfg = load_config("configs/planar_front_kick.toml")
    for a, cost, t1 in rows:
        result = solve(apply_override(cfg, f"cost.a={a}"))
        assert result.solved
        for quote, value in ((cost, result.cost), (t1, result.final_time)):
            decimals = len(quote.split(".")[1])
            assert abs(float(quote) - value) <= 0.5 * 10.0 ** -decimals + 1e-12, (a, quote, value)


def test_explicit_warm_start_does_not_depend_on_the_solvers_history():
    """DirectSolver.solve(start=...) from another solver's solution equals the warm re-solve of
    the solver that found it, bit for bit, whatever the receiving solver solved before."""
    from kickocp import DirectSolver, apply_override

    cfg = apply_override(load_config("configs/planar_front_kick.toml"), "method.N=20")
    a, b = DirectSolver(cfg), DirectSolver(cfg)
    a.solve(cost={"a": 1.2})
    start = {"x": a.solution.x, "lam_x": a.solution.lam_x, "lam_g": a.solution.lam_g}
    own = a.solve(cost={"a": 1.3})  # warm from its last solution, which is `start`
    b.solve(cost={"a": 0.5})  # another history
    b.solve(cost={"a": 3.0})
    other = b.solve(start=start, cost={"a": 1.3})
    assert other.summary["iterations"] == own.summary["iterations"] < 8
    assert other.cost == own.cost and np.array_equal(other["state"], own["state"])
    with pytest.raises(ConfigError, match="variables"):
        DirectSolver(apply_override(cfg, "method.N=10")).solve(start=start)


def test_worker_cache_builds_once_per_structure_and_stays_bounded(monkeypatch):
    from kickocp.studies import worker

    built = []

    class Fake:
        def __init__(self, structure):
            built.append(structure["n"])

    import importlib

    monkeypatch.setattr(importlib.import_module("kickocp.direct"), "DirectSolver", Fake)  # (kickocp.solve is the function)
    monkeypatch.setattr(worker, "_SOLVERS", type(worker._SOLVERS)())
    for n in [1, 2, 1, 1, 2]:
        worker.cached_solver(f"k{n}", {"n": n})
    assert built == [1, 2]
    for n in range(3, 2 + worker.MAX_CACHED):  # one over: the least recently used (k1) goes
        worker.cached_solver(f"k{n}", {"n": n})
    assert len(worker._SOLVERS) == worker.MAX_CACHED and "k1" not in worker._SOLVERS and "k2" in worker._SOLVERS


def test_headline_figures_join_the_row_and_the_curve():
    from kickocp.studies.plot import curve_figure
    from kickocp.studies.worker import summary_row

    s = {"status": "solved", "cost": -9.0, "final_time": 0.5, "toe_speed_at_target": 9.0, "toe_speed_mps": 9.0,
         "speedy": True, "N": 60}
    row = summary_row(s)
    assert row["toe_speed_at_target"] == 9.0 and row["toe_speed_mps"] == 9.0 and "speedy" not in row and "N" not in row
    rows = [{**summary_row({**s, "toe_speed_mps": v}), "index": i, "time": 0.1 * i} for i, v in enumerate([8.0, 9.5])]
    fig = curve_figure({"keys": ["time"]}, rows, "time")
    assert fig.axes[0].get_ylabel() == "toe speed at the target [m/s]"  # the headline first
    assert list(fig.axes[1].lines[0].get_ydata()) == [8.0, 9.5]  # then the other speed
