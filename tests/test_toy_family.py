"""Adding a problem family touches one place (README "Adding: a problem family"), proven: a
pendulum swing-up defined here alone, registered like the kicks, is solved by every direct
transcription (and fatrop's stage-wise layout), verified and certified, with no other module
edited. Its torques are replayed by scipy, which the solvers do not use."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import kickocp
from kickocp.kicks import PROBLEMS, Family
from kickocp.problem import BoundarySet, Box, InitialGuess, OptimalControlProblem, Parameters
from kickocp.schema import ConfigError, Key, non_negative, positive, positive_lower

NAME = "toy_pendulum_swing_up"
SECTIONS = {
    "cost": {"effort": Key("float", 1.0, non_negative, "w: running cost 1 + w/2 u^2")},
    "bounds": {"final_time": Key("range", [0.5, 20.0], positive_lower),
               "torque": Key("float", 0.8, positive, "|u| at most this (less than g/l: it must swing back first)")},
}


def pendulum(cfg: dict) -> OptimalControlProblem:
    """θ'' = -sin θ + u (g/l = 1) from hanging at rest to upright at rest, minimum 1 + w/2 u²."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    P = Parameters({"cost.effort": cfg["cost"]["effort"]})
    dynamics = ca.Function("dynamics", [x, u], [ca.vertcat(x[1], -ca.sin(x[0]) + u)], ["x", "u"], ["xdot"])
    running, running_p = P.function("running_cost", [x, u], 1 + P["cost.effort"] / 2 * u**2, ["x", "u"], ["l"])
    terminal_cost = ca.Function("terminal_cost", [x], [ca.DM(0)], ["x"], ["phi"])
    b, s = cfg["bounds"], np.linspace(0, 1, 41)
    t1 = 8.0
    guess = InitialGuess(s, np.column_stack([math.pi * s, np.full_like(s, math.pi / t1)]), s, np.zeros((len(s), 1)), t1)
    return OptimalControlProblem(
        name=NAME, dynamics=dynamics, running_cost=running, terminal_cost=terminal_cost,
        initial=BoundarySet.point([0.0, 0.0], ("angle", "rate")), terminal=BoundarySet.point([math.pi, 0.0], ("angle", "rate")),
        state_names=("angle", "rate"), control_names=("torque",), final_time=Box([b["final_time"][0]], [b["final_time"][1]]),
        state_bounds=Box.unbounded(2), control_bounds=Box([-b["torque"]], [b["torque"]]), guess=guess,
        parameters=P, parametric={"running_cost": running_p})


def no_model(cfg):
    raise ConfigError(f"{NAME} has no mechanics model to simulate")


FAMILY = Family(NAME, SECTIONS, pendulum, no_model, "a toy: the pendulum swung up (tests/test_toy_family.py)")

CASES = {
    "radau collocation": {"method.name": "collocation"},
    "legendre collocation": {"method.name": "collocation", "method.scheme": "legendre"},
    "collocation, one control per interval": {"method.name": "collocation", "method.controls": "intervals"},
    "multiple shooting": {"method.name": "ms"},
    "multiple shooting by fatrop (stage-wise)": {"method.name": "ms", "solver.name": "fatrop"},
}


@pytest.fixture()
def registered(monkeypatch):
    monkeypatch.setitem(PROBLEMS, NAME, FAMILY)  # what one entry in kicks.PROBLEMS does


def _config(changes: dict) -> dict:
    cfg = kickocp.resolve({"problem": NAME, "method": {"N": 40}})
    for key, value in changes.items():
        cfg = kickocp.apply_override(cfg, f"{key}={value!r}".replace("'", '"'))
    return cfg


@pytest.mark.parametrize("case", list(CASES))
def test_a_family_defined_here_solves_by_every_transcription(registered, case):
    result = kickocp.solve(_config(CASES[case]))
    assert result.solved, result.summary["message"]
    assert result.summary["problem"] == NAME and result.summary["geometry"] is None  # it draws nothing: none given
    assert result.summary["second_order"]["verdict"] == "strict local minimum"  # the certificate
    assert result.summary["verification"]["passed"]
    x, u = result["state"], result["control"]
    assert abs(x[-1, 0] - math.pi) < 1e-8 and abs(x[-1, 1]) < 1e-8
    assert np.max(np.abs(u)) <= 0.8 * (1 + 1e-7) and np.max(np.abs(u)) > 0.79  # less than g/l: the bound is used
    assert 3.0 < result.final_time < 20.0
    if np.asarray(result["interval_controls"]).shape[2] == 1:  # one torque per interval: replayed by scipy
        _replayed_by_scipy(result)


def _replayed_by_scipy(result):
    """The returned torques integrated by scipy (not by kickocp) reach upright at rest, and the
    cost 1 + u²/2 integrated exactly is the solver's."""
    from scipy.integrate import solve_ivp

    t, x0, coeffs = result["t"], result["state"][0], np.asarray(result["interval_controls"])[:, 0, 0]
    state = x0
    for k, uk in enumerate(coeffs):
        sol = solve_ivp(lambda _, y: [y[1], -math.sin(y[0]) + uk], (t[k], t[k + 1]), state, method="DOP853",
                        rtol=1e-12, atol=1e-12)
        state = sol.y[:, -1]
    np.testing.assert_allclose(state, [math.pi, 0.0], atol=1e-5)
    assert result.cost == pytest.approx(t[-1] + np.sum(np.diff(t) * coeffs**2) / 2, rel=1e-10)


def test_the_transcriptions_agree_on_the_toy_optimum(registered, tmp_path):
    results = {case: kickocp.solve(_config(CASES[case])) for case in ("radau collocation", "multiple shooting")}
    costs = {case: r.cost for case, r in results.items()}
    a, b = costs.values()
    again = kickocp.load(results["multiple shooting"].save(tmp_path / "toy"))  # its summary follows the schema (conftest)
    assert again.cost == b and again.geometry is None
    assert abs(a - b) <= 1e-3 * abs(a), costs  # measured: 6.97197 and 6.97405 at N = 40
