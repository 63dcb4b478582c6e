"""kickocp.replan.reach: the leg's workspace and the aim's projection into it, against the model's
forward kinematics sampled on a grid (not the tables the module inverts), and the time reserve.

No solve: the problem is built (about a second), the rest is arithmetic.
"""

from __future__ import annotations

import numpy as np
import pytest

from kickocp.config import load_config
from kickocp.kicks import build_problem
from kickocp.replan.setup import workspace

HIP, KNEE = (-0.5, 2.6), (-2.4, 0.0)  # configs/replan_front_random.toml's ranges


@pytest.fixture(scope="module")
def front():
    cfg = load_config("configs/replan_front_random.toml")
    assert tuple(cfg["athlete"]["hip_range"]) == HIP and tuple(cfg["athlete"]["knee_range"]) == KNEE
    problem = build_problem(cfg)
    return cfg, problem, problem.outputs["toe_position"]


def _toe(toe, a, b):
    return np.asarray(toe([a, b, 0.0, 0.0])).ravel()


def test_points_the_leg_reaches_are_inside_and_left_alone(front):
    cfg, problem, toe = front
    ws = workspace(cfg, problem, 0.0)
    rng = np.random.default_rng(0)
    for a, b in zip(rng.uniform(*HIP, 200), rng.uniform(*KNEE, 200)):
        p = _toe(toe, a, b)
        assert ws.contains(p)
        assert np.array_equal(ws.project(p), p)


def test_hip_angles_outside_the_range_are_outside(front):
    """The knee fixes the distance, the hip the direction: one pose per point, so a pose with
    the hip out of its range puts the toe outside the workspace."""
    cfg, problem, toe = front
    ws = workspace(cfg, problem, 0.0)
    rng = np.random.default_rng(1)
    for a, b in zip(rng.uniform(HIP[1] + 0.05, 2 * np.pi + HIP[0] - 0.05, 100), rng.uniform(KNEE[0] + 0.05, -0.05, 100)):
        assert not ws.contains(_toe(toe, a, b))
    # the near target above the hip that the offline kick (Ipopt) reported infeasible, and one it solves
    assert not ws.contains([-0.85, 0.0, 0.1]) and ws.contains([-0.9, 0.0, 0.1])


def test_projection_is_the_nearest_reachable_point(front):
    """Outside points move to the workspace, no farther than the nearest pose of a dense grid of
    the forward kinematics (plus the grid's spacing)."""
    cfg, problem, toe = front
    ws = workspace(cfg, problem, 0.0)
    a, b = (g.ravel() for g in np.meshgrid(np.linspace(*HIP, 311), np.linspace(*KNEE, 241)))
    poses = np.vstack([a, b, np.zeros_like(a), np.zeros_like(a)])
    grid = np.asarray(toe.map(poses.shape[1])(poses)).T
    spacing = 1.2 * (1.12 * (HIP[1] - HIP[0]) / 310)  # the grid's widest step (the hip's, at full reach)
    rng = np.random.default_rng(2)
    points = [[-0.85, 0.0, 0.1], [-0.75, 0.0, 0.12], [-1.2, 0.0, 0.1], [-1.15, 0.0, 0.3], [0.3, 0.0, 0.2]]
    points += [[r * np.cos(t), 0.0, r * np.sin(t)] for r, t in zip(rng.uniform(0.3, 1.3, 40), rng.uniform(-np.pi, np.pi, 40))]
    moved = 0
    for p in np.asarray(points, float):
        q = ws.project(p)
        assert ws.contains(q, tol=1e-6)
        nearest = float(np.min(np.linalg.norm(grid - p, axis=1)))
        assert np.linalg.norm(q - p) <= nearest + spacing
        moved += not ws.contains(p)
    assert moved >= 10  # the random points did test the outside


def test_margin_keeps_the_aim_off_the_straight_leg(front):
    cfg, problem, toe = front
    margin = 0.005
    ws = workspace(cfg, problem, margin)
    far = ws.project([-1.3, 0.0, 0.1])
    assert np.linalg.norm(far) == pytest.approx(ws.r_max - margin, abs=1e-12)
    assert far[2] / -far[0] == pytest.approx(0.1 / 1.3)  # the same direction
    inside = np.array([-1.0, 0.0, 0.1])
    assert np.array_equal(ws.project(inside), inside)


def test_roundhouse_uses_the_shell_only():
    cfg = load_config("configs/replan_roundhouse_jump.toml")
    problem = build_problem(cfg)
    ws = workspace(cfg, problem, 0.0)
    p = np.array([-1.0, 0.5, 0.4])
    q = ws.project(p)
    assert np.linalg.norm(q) == pytest.approx(ws.r_max) and np.allclose(q / np.linalg.norm(q), p / np.linalg.norm(p))
    assert ws.contains(0.9 * ws.r_max * p / np.linalg.norm(p))


def test_time_reserve_caps_long_plans_only(front):
    """``replan.time_reserve``: a plan with more than ``reserve_release`` left must impact that
    much before the budget's end; a shorter one gets the whole budget."""
    from kickocp.replan.loop import Setup
    from kickocp.spec import as_spec

    cfg, problem, _ = front
    spec = as_spec(cfg).with_values({"replan": {"time_reserve": 0.03, "reserve_release": 0.1}})
    setup = Setup(spec, problem, *([None] * 9))
    budget = problem.final_time.upper[0]
    assert setup.window(0.2, 0.25)[1] == pytest.approx(budget - 0.03 - 0.2)
    assert setup.window(0.42, 0.06)[1] == pytest.approx(budget - 0.42)
    assert setup.window(0.2)[1] == pytest.approx(budget - 0.2)  # no plan given: the whole budget
