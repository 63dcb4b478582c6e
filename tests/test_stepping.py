"""The steppers: Butcher tableaux, observed orders against CVODES, Newton failure handling."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kickocp.integrators import INTEGRATORS, SteppingError, gauss_legendre_tableau, lagrange_basis
from kickocp.models import PlanarFrontKick
from kickocp.simulate import ConstantTorque, ReplayedTorque, simulate

import casadi as ca

CHAOTIC_START = np.array([math.pi / 2, 0.0, 0.0, 0.0])  # leg horizontal, at rest
HORIZON = 2.0


@pytest.mark.parametrize("stages", [1, 2, 3])
def test_gauss_tableau_order_and_symplecticity(stages):
    A, b, c = gauss_legendre_tableau(stages)
    # Quadrature order 2s and stage order s (the simplifying conditions B(2s), C(s)).
    for k in range(1, 2 * stages + 1):
        assert abs(np.dot(b, c ** (k - 1)) - 1 / k) < 1e-15
    for k in range(1, stages + 1):
        assert np.max(np.abs(A @ c ** (k - 1) - c**k / k)) < 1e-15
    # Symplectic: b_i a_ij + b_j a_ji = b_i b_j (what makes quadratic invariants exact).
    M = b[:, None] * A + (b[:, None] * A).T - np.outer(b, b)
    assert np.max(np.abs(M)) < 1e-15


def smooth_torque():
    """Two intervals of quadratic torques through Radau points: exercises the stage times."""
    tau = ca.collocation_points(3, "radau")
    coeffs = np.array([[[0.3, -0.2, 0.5], [0.1, 0.4, -0.3]], [[0.5, 0.0, -0.4], [-0.3, 0.2, 0.1]]])
    return ReplayedTorque([0.0, 1.0, HORIZON], coeffs, lagrange_basis(tau))


# Steps per unit time chosen so that each method is in its asymptotic range and well above the
# reference's own error (CVODES at 1e-14 agrees with 1e-13 to 6e-11 here).
STEPS = {"rk4": [40, 80, 160, 320], "midpoint": [40, 80, 160, 320], "gauss4": [20, 40, 80, 160], "gauss6": [10, 14, 20, 28]}


@pytest.mark.parametrize("torque", ["zero", "smooth"])
@pytest.mark.parametrize("name", sorted(STEPS))
def test_observed_order_against_cvodes(name, torque):
    model = PlanarFrontKick()
    u = ConstantTorque([0.0, 0.0]) if torque == "zero" else smooth_torque()
    reference = simulate(model, CHAOTIC_START, u, HORIZON, HORIZON, "cvodes", tolerance=1e-14).state[-1]
    steps = 1 / np.array(STEPS[name], float)
    errors = [np.max(np.abs(simulate(model, CHAOTIC_START, u, HORIZON, h, name).state[-1] - reference)) for h in steps]
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert min(errors) > 1e-10, errors  # still resolved against the reference
    assert abs(slope - INTEGRATORS[name].order) < 0.3, (slope, errors)
    # docs/simulate.md prints these slopes and steps: they must be the ones measured here.
    row = DOC_ORDERS[name]
    assert row[0] == ", ".join(map(str, STEPS[name])), (row, STEPS[name])
    assert row[1 if torque == "zero" else 2] == f"{slope:.2f}", f"docs/simulate.md's order table is stale: {name}, " \
        f"{torque} torque, doc {row[1 if torque == 'zero' else 2]}, measured {slope:.2f}"


def _doc_orders() -> dict:
    text = (Path(__file__).resolve().parents[1] / "docs" / "simulate.md").read_text()
    lines = text[text.index("| integrator | steps per unit time |"):].splitlines()[2:]
    rows = []
    for line in lines:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return {row[0]: row[1:] for row in rows}


DOC_ORDERS = _doc_orders()


def test_newton_failure_is_reported_with_the_partial_trajectory():
    # A step of 2 s on the chaotic double pendulum: Newton cannot converge from its predictor.
    sim = simulate(PlanarFrontKick(), CHAOTIC_START, ConstantTorque([0.0, 0.0]), 40.0, 2.0, "gauss6")
    assert sim.failure and "try a smaller step" in sim.failure
    assert len(sim.t) == len(sim.state) == len(sim.control) < 21
    assert np.all(np.isfinite(sim.state))


def test_stepping_error_carries_states():
    err = SteppingError("x", np.zeros((3, 2)))
    assert err.states.shape == (3, 2)
