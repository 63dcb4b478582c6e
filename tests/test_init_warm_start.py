"""``--init`` of a result of the same NLP starts from its primal-dual solution (kickocp.solve:
trajectory.npz keeps every block's multipliers); of another NLP, from its trajectory alone."""

from __future__ import annotations

import pytest

from kickocp import load, load_config, solve
from kickocp.config import apply_override
from kickocp.direct import DirectSolver, primal_dual_start


@pytest.fixture(scope="module")
def planar_cfg():
    return apply_override(load_config("configs/planar_front_kick.toml"), "method.N=30")  # conftest's planar_dir


def test_init_from_the_same_nlp_is_a_primal_dual_warm_start(planar_dir, planar_cfg):
    init = load(planar_dir)
    warm = solve(planar_cfg, init=init)
    primal_only = DirectSolver(planar_cfg, init, resolvable=False).solve()  # what --init did before
    assert warm.solved and warm.summary["warm_start"] == "primal-dual"
    assert warm.cost == pytest.approx(init.cost, rel=1e-8)
    # measured: 1 iteration against 12 from the trajectory alone (N = 60: 1 against 12, 14 cold)
    assert warm.summary["iterations"] <= 2 < primal_only.summary["iterations"]


def test_an_older_result_without_the_values_warm_starts_from_its_trajectory_and_multipliers(planar_dir, planar_cfg):
    from kickocp.result import Result

    init = load(planar_dir)
    older = Result(init.summary, {k: v for k, v in init.arrays.items() if not k.startswith("variable:")})
    warm = solve(planar_cfg, init=older)
    # measured: 3 iterations (the collocation states interpolated from the trajectory), against 12
    assert warm.solved and warm.summary["warm_start"] == "primal-dual" and warm.summary["iterations"] <= 4


def test_init_from_another_nlp_starts_from_its_trajectory(planar_dir, planar_cfg):
    init = load(planar_dir)
    other = apply_override(planar_cfg, "method.N=20")
    assert primal_dual_start(init, DirectSolver(other, init, resolvable=False).nlp) is None
    result = solve(other, init=init)
    assert result.solved and result.summary["warm_start"] == "primal"
