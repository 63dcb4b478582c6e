"""The shipped athlete study (configs/study_athlete_time_budget.toml, docs/studies.md): its grid is
the documented one (12 budgets from 0.25 to 0.6 s), and its table is the one the docs print, each point the optimum ``kickocp solve``
reaches for the same config (the athlete start strategy, not a worse local optimum of the plain guess)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kickocp.config import load_config, resolve
from kickocp.studies.grid import parse_values

#: Dask clusters, one at a time: on the pytest-xdist worker of tests/test_studies_engine.py.
pytestmark = pytest.mark.xdist_group("dask")

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "study_athlete_time_budget.toml"
MIN_TIME_T1 = 0.4154  # docs/athlete.md: the min_time optimum's t1 for this target


def doc_table() -> list[list[str]]:
    text = (ROOT / "docs" / "studies.md").read_text()
    start = text.index("## A shipped study: the athlete's toe speed against the time budget")
    lines = [line for line in text[start:].splitlines() if line.startswith("|")]
    rows = []
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 6:
            break
        rows.append(cells)
    return rows


def test_the_study_is_the_documented_grid_over_the_front_kick():
    cfg = load_config(CONFIG)
    budgets = parse_values("kick.final_time", cfg["sweep"]["vary"]["kick.final_time"], cfg["problem"])
    assert [b[0] for b in budgets] == [0.05] * 12
    np.testing.assert_array_equal([b[1] for b in budgets], np.linspace(0.25, 0.6, 12))
    # apart from [sweep], the problem is the shipped athlete_front_kick's in the torque formulation
    # on one mesh (the earlier default, in which the study's table was measured)
    base = resolve(load_config(ROOT / "configs" / "athlete_front_kick.toml"))
    base["strength"]["formulation"], base["mesh"]["refine"] = "torque", False
    assert {k: v for k, v in resolve(cfg).items() if k != "sweep"} == {k: v for k, v in base.items() if k != "sweep"}


def test_the_doc_table_has_every_point_and_fails_exactly_the_infeasible_budgets():
    rows = doc_table()
    assert [float(r[0]) for r in rows] == pytest.approx(np.linspace(0.25, 0.6, 12), abs=5e-5)
    for budget, status, *_ in rows:  # below the soonest arrival the target is out of reach
        assert status.startswith("failed") == (float(budget) < MIN_TIME_T1), (budget, status)


@pytest.mark.slow
def test_the_study_reproduces_the_doc_table_and_kickocp_solve(tmp_path):
    from kickocp.methods import solve
    from kickocp.studies import sweep

    cfg = load_config(CONFIG)
    study = sweep(cfg, out=tmp_path / "study", workers=2)
    rows = sorted(study.rows, key=lambda r: r["index"])
    # every row of the doc's table, the six infeasible budgets too
    for row, (budget, status, cost, t1, toe, peak) in zip(rows, doc_table(), strict=True):
        b = json.loads(row["kick.final_time"]) if isinstance(row["kick.final_time"], str) else row["kick.final_time"]
        assert b[1] == pytest.approx(float(budget), abs=5e-5)
        assert row["status"] == status.split(" ")[0], (budget, row["message"])
        if row["status"] != "solved":
            assert row["message"] == "Infeasible_Problem_Detected"
            continue
        assert row["start"] == "athlete starts"
        assert row["cost"] == pytest.approx(float(cost), rel=1e-9)
        assert row["t1"] == pytest.approx(float(t1), abs=5e-7)
        assert row["toe_speed_at_target"] == pytest.approx(float(toe), abs=5e-7)
        assert row["peak_toe_speed"] == pytest.approx(float(peak), abs=5e-7)
        # a solved point is solved on its trajectory, not just by Ipopt's word
        assert row["boundary_residual"] < 1e-6 and row["max_defect"] < 1e-5
    # the default `kickocp solve` of the same config, at the budget where the plain guess alone
    # stopped at a worse optimum (-13.10736): the same result, bit for bit
    point = rows[8]
    b = json.loads(point["kick.final_time"]) if isinstance(point["kick.final_time"], str) else point["kick.final_time"]
    direct = solve({**resolve(cfg), "kick": {**resolve(cfg)["kick"], "final_time": b}})
    assert direct.solved and direct.cost == point["cost"]


def test_a_range_axis_is_drawn_against_its_upper_end_and_kick_figures_are_columns():
    from kickocp.studies.plot import _upper_of_ranges
    from kickocp.studies.worker import summary_row

    rows = [{"index": 0, "k": "[0.05, 0.25]"}, {"index": 1, "k": [0.05, 0.6]}]
    out, key = _upper_of_ranges(rows, "k")
    assert key == "k upper b (lower 0.05)" and [r[key] for r in out] == [0.25, 0.6]
    mixed = [{"index": 0, "k": [0.05, 0.25]}, {"index": 1, "k": [0.1, 0.6]}]  # no common lower end: labels
    assert _upper_of_ranges(mixed, "k") == (mixed, "k")
    row = summary_row({"status": "solved", "kick": {"toe_speed_at_target": 13.1, "peak_hip_speed": 8.7,
                                                    "time_of_peak_toe_speed": 0.4}})
    assert row["toe_speed_at_target"] == 13.1 and "peak_hip_speed" not in row and "time_of_peak_toe_speed" not in row
