"""Every registered integrator against its declared order and group property.

The test problem is a free asymmetric rigid body on ambient unit quaternions,
``q̇ = ½ q ⊗ (0, ω)``, ``I ω̇ = (I ω) × ω``: nonlinear, and with |q|² a quadratic invariant, so it
also tells which schemes keep a rotor unit. The reference is CVODES at 1e-14; the observed order
is the slope of log(error) against log(step). (CVODES at 1e-14 agrees with Gauss 6 at step
0.02 to 1e-12 here; at 1e-13 only to 1.4e-11.)
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from kickocp import config, lie
from kickocp.integrators import (INTEGRATORS, USES, RotorChart, VariationalFlow, choices, make_stepper)

INERTIA = np.array([1.0, 2.0, 3.0])
Z0 = np.r_[1.0, 0.0, 0.0, 0.0, 1.0, 0.3, -0.6]
HORIZON = 4.0

# Steps chosen per method so the errors lie in the asymptotic range and above the reference's.
STEPS = {
    "rk4": [0.2, 0.1, 0.05, 0.025],
    "midpoint": [0.1, 0.05, 0.025, 0.0125],
    "gauss4": [0.4, 0.2, 0.1, 0.05],
    "gauss6": [1.0, 0.8, 0.5, 0.4],
    "gbs": [2.0, 4 / 3, 1.0, 0.8],
    "rkmk4": [0.2, 0.1, 0.05, 0.025],
}


def body_dynamics():
    z = ca.SX.sym("z", 7)
    q, w = z[:4], z[4:]
    I = ca.DM(INERTIA)
    qdot = 0.5 * lie.qmul(q, ca.vertcat(0, w))
    wdot = ca.cross(I * w, w) / I
    return z, ca.vertcat(qdot, wdot)


def rhs_function():
    z, zdot = body_dynamics()
    t, p = ca.SX.sym("t"), ca.SX.sym("p", 0)
    return ca.Function("rigid_body", [z, t, p], [zdot])


class RigidBodyProblem:
    """What :class:`RotorChart` reads of a problem: one rotor block, no control, no cost."""

    nx, nu, rotor_blocks = 7, 1, (0,)

    def __init__(self):
        z, zdot = body_dynamics()
        u = ca.SX.sym("u", 1)
        self.dynamics = ca.Function("rigid_body", [z, u], [zdot])
        self.parameters = type("NoParameters", (), {"size": 0})()
        p = ca.SX.sym("p", 0)
        self._cost = ca.Function("no_cost", [z, u, p], [ca.SX(0)])

    def with_parameters(self, name):
        return self._cost


def run(name: str, h: float, tol: float = 1e-12) -> np.ndarray:
    """The states at t = k h up to HORIZON (rows) by integrator ``name``."""
    n = int(round(HORIZON / h))
    cls = INTEGRATORS[name]
    if "simulate" in cls.uses:
        return make_stepper(name, rhs_function(), tol).segment(Z0, 0.0, h, n, [])
    if name == "rkmk4":
        step = cls.interval(RotorChart(RigidBodyProblem()), 1)
        states = [Z0]
        for _ in range(n):
            states.append(np.asarray(step(states[-1], 0.0, h, [])[0]).ravel())
        return np.array(states)
    raise AssertionError(f"no way to run {name!r} in this test: add one")


REFERENCE = None


def reference() -> np.ndarray:
    global REFERENCE
    if REFERENCE is None:
        REFERENCE = run("cvodes", HORIZON, tol=1e-14)[-1]
    return REFERENCE


def test_every_integrator_declares_itself():
    for name, cls in INTEGRATORS.items():
        assert cls.name == name
        assert cls.order is None or cls.order >= 1
        assert isinstance(cls.preserves_group, bool)
        assert cls.uses and cls.uses <= set(USES), (name, cls.uses)
    # Every fixed-order integrator has its order regression below.
    assert {n for n, c in INTEGRATORS.items() if c.order is not None} == set(STEPS)


def test_config_choices_are_the_registry():
    assert config.SCHEMA["simulate"]["integrator"].check("gauss6") is None
    for use, key in (("simulate", "simulate"), ("indirect", "indirect")):
        for name in INTEGRATORS:
            ok = config.SCHEMA[key]["integrator"].check(name) is None
            assert ok == (name in choices(use)), (key, name)
    assert set(VariationalFlow.KINDS) == set(choices("indirect"))


@pytest.mark.parametrize("name", sorted(STEPS))
def test_observed_order(name):
    errors = [np.max(np.abs(run(name, h)[-1] - reference())) for h in STEPS[name]]
    slope = np.polyfit(np.log(STEPS[name]), np.log(errors), 1)[0]
    assert min(errors) > 1e-11, errors  # resolved against the reference (error ~1e-12)
    order = INTEGRATORS[name].order
    # High orders reach their asymptotic range late (GBS, order 12: 11.5 over these steps).
    assert abs(slope - order) < max(0.3, 0.05 * order), (slope, errors)


@pytest.mark.parametrize("name", sorted(STEPS))
def test_group_preservation_is_as_declared(name):
    states = run(name, STEPS[name][0])
    drift = np.max(np.abs(np.linalg.norm(states[:, :4], axis=1) - 1))
    if INTEGRATORS[name].preserves_group:
        assert drift < 1e-13, drift
    else:  # not kept: the drift is the method's error, far above rounding at this step
        assert drift > 1e-10, drift


def test_cvodes_accuracy_follows_its_tolerance():
    errors = [np.max(np.abs(run("cvodes", HORIZON, tol)[-1] - reference())) for tol in (1e-6, 1e-9)]
    assert errors[0] < 1e-4 and errors[1] < 1e-7, errors
    assert errors[1] < errors[0] / 30, errors


def test_group_transcriptions_take_a_group_preserving_integrator():
    from kickocp.transcriptions import (LieMultipleShooting, MultipleShooting, StagewiseLieMultipleShooting,
                                        StagewiseMultipleShooting)

    for group in (LieMultipleShooting, StagewiseLieMultipleShooting):
        assert group.integrator.preserves_group and "interval" in group.integrator.uses
    for plain in (MultipleShooting, StagewiseMultipleShooting):
        assert "interval" in plain.integrator.uses
