"""The warm re-solve by Newton's method (kickocp.nlp_structure.NewtonResolve): the same optimum
as Ipopt's re-solve and as a cold solve, a KKT point by CasADi's own derivatives of the whole
NLP (not the interval-by-interval ones it steps with), and Ipopt where the active set changes."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import kickocp
from kickocp.config import load_config, with_values

CONFIG = with_values(load_config("configs/planar_front_kick.toml"), {"method": {"N": 30}})
A0 = CONFIG["cost"]["a"]


def _resolved(change: dict, newton: bool = True):
    """A DirectSolver that solved CONFIG, then ``change`` warm (by Newton unless ``newton`` is
    False, then by Ipopt alone)."""
    solver = kickocp.DirectSolver(CONFIG)
    assert solver.solve().solved
    if not newton:
        solver.structure.newton = None
    return solver, solver.solve(**change)


@pytest.fixture(scope="module")
def newton_step():
    return _resolved({"cost": {"a": 1.1 * A0}})


@pytest.fixture(scope="module")
def ipopt_step():
    return _resolved({"cost": {"a": 1.1 * A0}}, newton=False)


@pytest.fixture(scope="module")
def cold_step():
    return kickocp.solve(with_values(CONFIG, {"cost": {"a": 1.1 * A0}}))


def test_newton_resolve_is_certified_and_says_so(newton_step):
    solver, result = newton_step
    s = result.summary
    assert result.solved and s["newton"]["converged"] and "newton_tried" not in s
    assert s["message"].startswith("Newton re-solve") and s["iterations"] == s["newton"]["steps"] >= 1
    assert s["newton"]["kkt_error"] <= CONFIG["solver"]["tol"]
    assert s["second_order"]["verdict"] == "strict local minimum"
    assert all(c["pass"] for c in s["verification"]["checks"].values())


def test_newton_resolve_is_ipopts_and_the_cold_optimum(newton_step, ipopt_step, cold_step):
    (solver, newton), (other, ipopt) = newton_step, ipopt_step
    assert "newton" not in ipopt.summary and ipopt.summary["message"] == "Solve_Succeeded"
    # Ipopt's points sit inside its bound relaxation (1e-8 times the bound): the active knee-rate
    # row at -1e-8 instead of 0, worth about |λ| 1e-8 of cost; the Newton point is on the bound.
    for peer in (ipopt, cold_step):
        assert abs(newton.cost - peer.cost) <= 1e-9 * abs(peer.cost)
        assert abs(newton.final_time - peer.final_time) <= 1e-6
    # (not the multipliers: the terminal knee angle's own row and the continuity row into it fix
    # one variable twice, and split their multiplier in any way; the KKT test below checks them)
    assert np.max(np.abs(solver.solution.x - other.solution.x)) <= 1e-6


def test_newton_resolve_is_a_kkt_point_by_casadis_own_derivatives(newton_step):
    solver, _ = newton_step
    d = solver.nlp.problem_dict()
    lam_g = ca.MX.sym("lam_g", d["g"].numel())
    grad = ca.gradient(d["f"] + ca.dot(lam_g, d["g"]), d["x"])
    fn = ca.Function("kkt", [d["x"], d["p"], lam_g], [grad, d["g"]])
    sol, data = solver.solution, solver.data
    grad, g = (np.asarray(v).ravel() for v in fn(sol.x, data.p, sol.lam_g))
    assert np.max(np.abs(grad + sol.lam_x)) <= 1e-9  # stationarity, the bound multipliers included
    assert np.all(g >= data.lbg - 1e-10) and np.all(g <= data.ubg + 1e-10)
    assert np.all(sol.x >= data.lbx) and np.all(sol.x <= data.ubx)
    # complementarity, exact: a multiplier only on a row or bound at its value, with its sign
    inequality = data.lbg < data.ubg
    off = inequality & (np.abs(g - data.lbg) > 1e-9) & (np.abs(g - data.ubg) > 1e-9)
    assert np.all(sol.lam_g[off] == 0.0)
    at_lower = inequality & (np.abs(g - data.lbg) <= 1e-9)
    assert np.all(sol.lam_g[at_lower] <= 0.0) and at_lower.any()
    assert np.all(sol.lam_x[(sol.x > data.lbx) & (sol.x < data.ubx)] == 0.0)


def test_an_active_set_change_is_left_to_ipopt():
    """a = 0.2 a0 releases the terminal knee-rate row: Newton's multiplier crosses zero, it
    returns nothing, and Ipopt's re-solve from the same start is the cold optimum."""
    change = {"cost": {"a": 0.2 * A0}}
    _, result = _resolved(change)
    s = result.summary
    assert "newton" not in s and not s["newton_tried"]["converged"] and s["newton_tried"]["wrong_sign"] > 0
    cold = kickocp.solve(with_values(CONFIG, change))
    assert result.solved and abs(result.cost - cold.cost) <= 1e-9 * abs(cold.cost)


def test_a_newton_point_that_fails_the_checks_is_re_solved_by_ipopt():
    """The certify stage judges the Newton point like any other: with a defect threshold no
    solution meets, it fails, and Ipopt re-solves from the same start (failing the same check:
    the result says both)."""
    cfg = with_values(CONFIG, {"verify": {"max_defect": 1e-14}})
    solver = kickocp.DirectSolver(cfg)
    first = solver.solve()
    assert not first.solved and "max defect" in first.summary["message"]
    result = solver.solve(start={"x": solver.solution.x, "lam_x": solver.solution.lam_x,
                                 "lam_g": solver.solution.lam_g}, cost={"a": 1.1 * A0})
    s = result.summary
    assert not result.solved and "newton" not in s and s["newton_tried"]["converged"]
    assert "max defect" in s["newton_tried"]["failed_check"] and "max defect" in s["message"]


def test_multiple_shooting_newton_resolve_is_ipopts():
    """The same on the planar kick's multiple shooting NLP (RK4 x4 intervals: another Jacobian
    and Hessian pattern, no collocation states)."""
    cfg = with_values(CONFIG, {"method": {"name": "ms", "N": 10}, "verify": {"max_defect": 1.0}})
    change = {"cost": {"a": 1.1 * A0}}
    newton, ipopt = kickocp.DirectSolver(cfg), kickocp.DirectSolver(cfg)
    ipopt.structure.newton = None
    assert newton.solve().solved and ipopt.solve().solved
    a, b = newton.solve(**change), ipopt.solve(**change)
    assert a.solved and a.summary["newton"]["converged"] and b.solved and "newton" not in b.summary
    assert abs(a.cost - b.cost) <= 1e-9 * abs(b.cost)
    assert np.max(np.abs(newton.solution.x - ipopt.solution.x)) <= 1e-6
