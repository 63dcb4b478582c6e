"""The NLP-multiplier costate estimate converges to the indirect costate along the whole kick.

Measured (planar_front_kick.toml, tangential-arrival problem, max over the trajectory):
Radau degree 3 node estimates ~order 5 (2.7e-2, 7.2e-4, 8.0e-6, 3.1e-7 for N = 10, 20, 40, 80),
its collocation-point estimates ~order 3; RK4 multiple shooting (piecewise-constant controls)
order 2 (2.7e-2, 6.9e-3, 2.0e-3, 4.9e-4).
"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import kickocp
from kickocp.indirect.contact import pinned_bounds, with_tangential_arrival
from kickocp.indirect.warmstart import costate_estimate
from kickocp.kicks import build_problem
from kickocp.methods import solve
from shared_solves import shared_solve

#: One pytest-xdist worker for the module: its tests share the module's direct and indirect solves.
pytestmark = pytest.mark.xdist_group("indirect_warmstart")


@pytest.fixture(scope="module")
def reference():
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["name"] = "indirect"
    indirect = shared_solve(cfg)  # the shipped planar kick, shot: solved once per test run
    assert indirect.solved and indirect.summary["method"] == "indirect"
    problem = build_problem(cfg)
    touched = with_tangential_arrival(problem, pinned_bounds(problem, indirect["state"][-1]))
    return cfg, touched, indirect, CubicSpline(indirect["t"], indirect["costate"])


def errors(reference, method, N):
    cfg, touched, indirect, costate = reference
    c = kickocp.resolve({**cfg, "method": {**cfg["method"], "name": method, "N": N}})
    direct = solve(c, problem=touched)
    assert direct.solved
    est = costate_estimate(direct)
    # Compare at the same normalised time s = t / t1 (the direct t1 differs by O(h^p)).
    scale = indirect.final_time / direct.final_time
    nodes = np.max(np.abs(est.nodes - costate(est.t_nodes * scale)))
    points = np.max(np.abs(est.points - costate(est.t_points * scale))) if len(est.t_points) else np.nan
    return nodes, points


def observed_order(errs, Ns):
    return np.polyfit(np.log(Ns), np.log(errs), 1)[0] * -1


def test_radau_multipliers_converge_to_the_indirect_costate(reference):
    Ns = [20, 40, 80]
    node_errs, point_errs = zip(*(errors(reference, "collocation", N) for N in Ns))
    assert node_errs[-1] < 1e-6 and point_errs[-1] < 1e-3
    assert np.all(np.diff(np.log(node_errs)) < 0) and np.all(np.diff(np.log(point_errs)) < 0)
    assert observed_order(node_errs, Ns) > 4.0  # measured ~5.6 over N = 20..80
    assert observed_order(point_errs, Ns) > 2.5  # measured ~2.9


def test_multiple_shooting_multipliers_converge_at_order_two(reference):
    Ns = [10, 20, 40]
    node_errs = [errors(reference, "ms", N)[0] for N in Ns]
    assert np.all(np.diff(np.log(node_errs)) < 0)
    assert 1.7 < observed_order(node_errs, Ns) < 2.5
    assert node_errs[-1] < 5e-3


def test_initial_costate_estimate_needs_the_sign_flip(reference):
    """lambda(0) = -(initial multiplier + bound multiplier), not +: a wrong sign is far off."""
    cfg, touched, indirect, _ = reference
    direct = solve(kickocp.resolve({**cfg, "method": {**cfg["method"], "name": "collocation", "N": 40}}), problem=touched)
    lam0 = np.array(indirect.summary["costate_initial"])
    est = costate_estimate(direct).nodes[0]
    assert np.max(np.abs(est - lam0)) < 1e-5
    assert np.max(np.abs(np.asarray(direct["multiplier:initial"]).ravel() - lam0)) > 1.0
