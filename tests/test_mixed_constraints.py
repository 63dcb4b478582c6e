"""Mixed state-control path constraints c(x, u) <= 0 in every transcription.

The planar thesis kick with ``hip_torque + 0.3 hip_rate <= 1.1`` (active near the start, where
the unconstrained optimum's hip torque peaks at 1.33): each transcription must place it where
it evaluates the dynamics, hold it there (checked here from the returned trajectory, not from the
NLP's constraint values) and pay for it (the cost rises above the unconstrained optimum's).
"""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from kickocp.config import load_config, with_values
from kickocp.kicks import build_problem
from kickocp.problem import Box, PathConstraint
from kickocp.direct import solve

LIMIT, SLOPE = 1.1, 0.3


def _config(solver="ipopt", **method):
    cfg = load_config("configs/planar_front_kick.toml")
    return with_values(cfg, {"method": {"N": 60, **method}, "solver": {"name": solver}})


def _with_limit(problem):
    x, u = ca.SX.sym("x", problem.nx), ca.SX.sym("u", problem.nu)
    hip_rate = problem.outputs["velocities"](x)[0]
    fn = ca.Function("hip_limit", [x, u], [u[0] + SLOPE * hip_rate], ["x", "u"], ["c"])
    pc = PathConstraint(fn, Box([-np.inf], [LIMIT]), ("hip_limit",))
    return dataclasses.replace(problem, path_constraints=[*problem.path_constraints, pc]), pc


@pytest.fixture(scope="module")
def unconstrained_cost():
    return solve(_config()).summary["cost"]


VARIANTS = {
    "radau": dict(name="collocation"),
    "legendre": dict(name="collocation", scheme="legendre"),
    "intervals": dict(name="collocation", controls="intervals"),
    # At N = 20 and 60 plain multiple shooting reaches another local optimum (cost 5.86) whose
    # hip rate peaks between nodes past the limit (verification: failed); at N = 120 the 4.44 one.
    "ms": dict(name="ms", N=120),
    "ms_stagewise": dict(name="ms", layout="stagewise"),
    "fatrop": dict(name="ms", solver="fatrop"),
}


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_mixed_constraint_holds_where_the_dynamics_is_evaluated(variant, unconstrained_cost):
    cfg = _config(**VARIANTS[variant])
    problem, pc = _with_limit(build_problem(cfg))
    result = solve(cfg, problem=problem)
    assert result.summary["status"] == "solved"
    assert result.summary["cost"] > unconstrained_cost + 1e-4  # the constraint bites
    a, N = result.arrays, cfg["method"]["N"]
    x, u = np.asarray(a["state"]), np.asarray(a["control"])
    if cfg["method"]["name"] == "ms":
        points = [(x[:-1], u)] + ([] if variant in ("ms_stagewise", "fatrop") else [(x[1:], u)])
    elif variant == "radau":  # the last Radau point of interval k is node k + 1; s = 0 is node k
        coeffs = np.asarray(a["interval_controls"])  # (N, nu, 3) at the Radau points
        radau = np.array([0.155051025721682, 0.644948974278318, 1.0])
        at_zero = np.array([np.prod([(0 - r) / (radau[j] - r) for r in radau if r != radau[j]]) for j in range(3)])
        points = [(x[1:], u.reshape(N, 3, -1)[:, -1]), (x[:-1], coeffs @ at_zero)]
        assert np.asarray(a["multiplier:path:hip_limit"]).shape == (1, 4 * N)
    elif variant == "intervals":  # one control per interval, at both of its nodes
        points = [(x[1:], u), (x[:-1], u)]
    else:  # Legendre: the start node, 3 interior points and the end
        points = [(x[:-1], np.asarray(a["interval_controls"]) @ _legendre_basis(0.0)),
                  (x[1:], np.asarray(a["interval_controls"]) @ _legendre_basis(1.0))]
        assert np.asarray(a["multiplier:path:hip_limit"]).shape == (1, 5 * N)
    worst = max((float(pc.values(xs, us).max()) for xs, us in points), default=None)
    if worst is not None:
        assert worst <= LIMIT + 1e-7
        assert worst >= LIMIT - 1e-3  # active: the test could fail
    assert np.max(np.abs(a["multiplier:path:hip_limit"])) > 1e-6


def _legendre_basis(s):
    tau = np.polynomial.legendre.leggauss(3)[0] / 2 + 0.5
    return np.array([np.prod([(s - r) / (tau[j] - r) for r in tau if r != tau[j]]) for j in range(3)])


def test_mixed_constraint_values_and_violation_of_samples():
    problem, pc = _with_limit(build_problem(_config()))
    x = np.zeros((3, problem.nx))
    u = np.array([[1.0, 0.0], [1.2, 0.0], [0.0, 5.0]])
    assert np.allclose(pc.values(x, u).ravel(), [1.0, 1.2, 0.0])
    assert np.allclose(pc.violation(x, u).ravel(), [0.0, 0.1, 0.0])
    with pytest.raises(ValueError, match="controls"):
        pc.values(x)
