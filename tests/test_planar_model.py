"""The planar model against docs/model.md §2's formulas, written out independently in numpy."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kickocp.models import LegParameters, PlanarFrontKick

PARAMS = LegParameters(l1=1.0, l2=0.5, m1=1.0, m2=1.0, g=0.98)
ODD = LegParameters(l1=0.9, l2=0.45, m1=2.3, m2=1.1, g=9.81)


def spec_metric(beta, p):
    I1, I2 = p.m1 * p.l1**2 / 3, p.m2 * p.l2**2 / 3
    c = p.m2 * p.l1 * p.l2 * np.cos(beta)
    return np.array([[I1 + I2 + p.m2 * (p.l1**2 + p.l2**2) + 2 * c, I2 + p.m2 * p.l2**2 + c],
                     [I2 + p.m2 * p.l2**2 + c, I2 + p.m2 * p.l2**2]])


def spec_potential(alpha, beta, p):
    return -p.g * (np.cos(alpha) * (p.m1 * p.l1 / 2 + p.m2 * p.l1) + np.cos(alpha + beta) * p.m2 * p.l2)


def spec_hamiltonian(x, p):
    G = spec_metric(x[1], p)
    return 0.5 * x[2:] @ np.linalg.solve(G, x[2:]) + spec_potential(x[0], x[1], p)


def spec_vector_field(x, u, p, convention):
    """Hamilton's equations by central differences of the Hamiltonian of docs/model.md §2."""
    grad = np.zeros(4)
    for k in range(4):
        step = np.zeros(4)
        step[k] = 1e-6
        grad[k] = (spec_hamiltonian(x + step, p) - spec_hamiltonian(x - step, p)) / 2e-6
    force = np.array([u[0], u[1]]) if convention == "joint" else np.array([u[0] - u[1], u[1]])
    return np.concatenate([grad[2:], -grad[:2] + force])


@pytest.mark.parametrize("params", [PARAMS, ODD])
def test_metric_and_potential_equal_spec(rng, params):
    model = PlanarFrontKick(params)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, size=2)
        np.testing.assert_allclose(np.asarray(model.metric(q)), spec_metric(q[1], params), rtol=1e-13, atol=1e-14)
        x = np.concatenate([q, [0.0, 0.0]])
        assert abs(float(model.hamiltonian(x)) - spec_potential(*q, params)) < 1e-13


def test_momenta_are_the_spec_metric_times_the_velocities_sample_by_sample(rng):
    """The Legendre map over many samples at once (columns) against docs/model.md §2's G, row by row."""
    model = PlanarFrontKick(ODD)
    q, v = rng.uniform(-np.pi, np.pi, size=(7, 2)), rng.normal(size=(7, 2))
    pi = np.asarray(model.momenta(q.T, v.T)).T
    np.testing.assert_allclose(pi, [spec_metric(qk[1], ODD) @ vk for qk, vk in zip(q, v)], rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("convention", ["joint", "thesis"])
@pytest.mark.parametrize("params", [PARAMS, ODD])
def test_vector_field_against_finite_differences(rng, params, convention):
    model = PlanarFrontKick(params, convention)
    for _ in range(10):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.normal(size=2)])
        u = rng.normal(size=2)
        np.testing.assert_allclose(np.asarray(model.dynamics(x, u)).ravel(), spec_vector_field(x, u, params, convention),
                                   rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("convention", ["joint", "thesis"])
def test_energy_changes_by_the_work_of_the_torques(convention):
    """dH/dt equals the torques' power (thesis 2.2.1) along a controlled trajectory."""
    model = PlanarFrontKick(PARAMS, convention)
    f, H = model.dynamics, model.hamiltonian
    controls = lambda t: np.array([0.8 * np.sin(1.3 * t), -0.5 * np.cos(2.1 * t)])  # noqa: E731
    e_n = model.velocities

    def rhs(t, z):
        x, u = z[:4], controls(t)
        v = np.asarray(e_n(x)).ravel()
        # The power, written from the convention's own definition of which torque does work where.
        power = u[0] * v[0] + u[1] * v[1] if convention == "joint" else (u[0] - u[1]) * v[0] + u[1] * v[1]
        return np.concatenate([np.asarray(f(x, u)).ravel(), [power]])

    x0 = np.array([0.3, -0.4, 0.1, 0.0])
    sol = solve_ivp(rhs, (0, 5), np.concatenate([x0, [0.0]]), rtol=1e-12, atol=1e-12, dense_output=True)
    for t in np.linspace(0, 5, 11):
        z = sol.sol(t)
        assert abs(float(H(z[:4])) - float(H(x0)) - z[4]) < 1e-9
    # And the model's own power function agrees with that definition.
    z = sol.sol(2.5)
    v = np.asarray(e_n(z[:4])).ravel()
    u = controls(2.5)
    expected = u @ v if convention == "joint" else (u[0] - u[1]) * v[0] + u[1] * v[1]
    assert abs(float(model.power(z[:4], u)) - expected) < 1e-13


@pytest.mark.slow
def test_uncontrolled_flow_conserves_energy():
    model = PlanarFrontKick(PARAMS)
    f = lambda t, x: np.asarray(model.dynamics(x, [0, 0])).ravel()  # noqa: E731
    x0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])  # the thesis's release from horizontal
    sol = solve_ivp(f, (0, 20), x0, rtol=1e-12, atol=1e-12)
    energies = [float(model.hamiltonian(x)) for x in sol.y.T]
    assert np.max(np.abs(np.array(energies) - energies[0])) < 1e-9
    assert np.ptp(sol.y[1]) > 1.0  # the knee really swings: the test is not vacuous


def test_invalid_parameters_are_refused():
    with pytest.raises(ValueError, match="m1 must be positive"):
        LegParameters(m1=-1.0)
    with pytest.raises(ValueError, match="torque_convention"):
        PlanarFrontKick(PARAMS, "other")
