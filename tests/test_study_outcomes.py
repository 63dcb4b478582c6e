"""What a study reports of its points (kickocp.studies.cli, .table.outcome, .plot): an infeasible
point is a verdict (exit 0), an errored or missing one is not (exit 1); the counts add up; the
curve draws points without a solution apart from the data, with units and an honest y range."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from kickocp.studies import cli, table

ROW = {"status": "solved", "message": "Solve_Succeeded", "cost": 1.0, "t1": 2.0, "start": "warm", "resumed": False}


def _rows(*specs):
    return [{**ROW, "index": i, "cost.a": 0.5 + i, **spec} for i, spec in enumerate(specs)]


def test_outcome_tells_infeasible_from_failed_and_error():
    assert [table.outcome(r) for r in _rows({}, {"status": "failed", "message": "Infeasible_Problem_Detected"},
                                            {"status": "failed", "message": "Maximum_Iterations_Exceeded"},
                                            {"status": "error", "message": "KilledWorker"})] == \
        ["solved", "infeasible", "failed", "error"]


@pytest.mark.parametrize("rows, points, code", [
    (_rows({}, {"status": "failed", "message": "Infeasible_Problem_Detected"}), 2, 0),  # every point has its verdict
    (_rows({}, {"status": "failed", "message": "Maximum_Iterations_Exceeded"}), 2, 0),  # ran, classified failed
    (_rows({}, {"status": "error", "message": "RuntimeError: boom"}), 2, 1),  # errored
    (_rows({}), 2, 1),  # a point did not run
])
def test_sweep_exit_code(rows, points, code, monkeypatch, capsys, tmp_path):
    from kickocp.studies import engine

    info = {"keys": ["cost.a"], "points": points, "workers": 1, "elapsed_s": 0.5}
    monkeypatch.setattr(engine, "sweep", lambda *a, **k: engine.Study(tmp_path, rows, info))
    args = argparse.Namespace(workers=None, starts=None, seed=None, roots=None, scheduler=None, vary=[], out=str(tmp_path),
                              quiet=False, plot=False, config="planar.toml")
    assert cli.run_sweep(args, {"problem": "planar_front_kick"}) == code
    out = capsys.readouterr().out
    assert ("infeasible" in out) == any(table.outcome(r) == "infeasible" for r in rows)


def test_a_repeated_study_counts_each_point_once():
    # the complaint: "14 warm from a neighbour ... 16 from an earlier run" for 16 points
    rows = _rows(*[{"resumed": True, "start": "warm" if i else "cold"} for i in range(16)])
    counts = {"solved": 16, "infeasible": 0, "failed": 0, "error": 0}
    lines = cli.summary_lines({"keys": ["cost.a"], "points": 16, "workers": 2, "elapsed_s": 1.0}, rows, counts, 0, {})
    assert lines[1] == ("  of the 16 points: 16 reused from an earlier run of this study (not solved again), 0 run now:"
                        " 0 warm-started from a neighbour's solution, 0 retried after a failed warm start, 0 from a cold start")
    fresh = _rows({"start": "cold"}, {"start": "warm"}, {"start": "retried cold"}, {"start": "athlete starts"})
    line = cli.summary_lines({"keys": ["cost.a"], "points": 4, "workers": 2, "elapsed_s": 1.0}, fresh,
                             {**counts, "solved": 4}, 0, {})[1]
    assert "0 reused" in line and "4 run now: 1 warm-started" in line and "1 retried" in line and "2 from a cold start" in line


def test_the_infeasible_budgets_are_explained_by_the_min_time():
    from kickocp.config import load_config, resolve

    cfg = resolve(load_config("configs/study_athlete_time_budget.toml"))
    infeasible = {"status": "failed", "message": "Infeasible_Problem_Detected"}
    rows = [{**ROW, **infeasible, "index": 0, "kick.final_time": "[0.05, 0.3]"},
            {**ROW, "index": 1, "kick.final_time": "[0.05, 0.5]"}]
    why = cli.explain_infeasible(cfg, ["kick.final_time"], rows)
    assert list(why) == [0] and why[0].startswith("budget t1 <= 0.3 s below the min time 0.415")  # docs/athlete.md: 0.4154 s


def test_the_curve_keeps_failed_points_apart_and_its_axes_honest():
    from kickocp.studies.plot import MIN_RELATIVE_SPAN, curve_figure

    budgets = np.linspace(0.25, 0.6, 6)
    rows = [{**ROW, "index": i, "kick.final_time": [0.05, float(b)], "toe_speed_at_target": 13.11 + 0.005 * i}
            for i, b in enumerate(budgets)]
    for r in rows[:2]:
        r.update(status="failed", message="Infeasible_Problem_Detected", toe_speed_at_target=13.0)
    fig = curve_figure({"keys": ["kick.final_time"]}, rows, "kick.final_time")
    speed = fig.axes[0]
    assert fig.axes[-1].get_xlabel().startswith("time budget $t_1 \\leq b$ [s]")
    # the failed points are vertical lines at their x (no y value among the data), with a legend entry
    lines = {line.get_label(): line for line in speed.get_lines()}
    marks = [line for line in speed.get_lines() if line.get_linestyle() == ":"]
    assert sorted(float(line.get_xdata()[0]) for line in marks) == pytest.approx(budgets[:2])
    assert "infeasible (no solution exists)" in lines
    assert 13.0 not in np.concatenate([np.asarray(line.get_ydata(), float) for line in speed.get_lines()
                                       if line.get_linestyle() != ":"])
    lo, hi = speed.get_ylim()  # a 0.15 % change over the solved points is drawn on a 2 % span
    assert (hi - lo) >= MIN_RELATIVE_SPAN * 13.12 * (1 - 1e-9)
    assert any("% of the mean" in t.get_text() for t in speed.texts)
