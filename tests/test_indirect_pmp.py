"""The PMP system built by AD, checked against hand formulas and finite differences."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

import kickocp
from kickocp.indirect.pmp import PMPRefused, pmp_system
from kickocp.kicks import build_problem


def planar(convention="joint", **cost):
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["model"]["torque_convention"] = convention
    cfg["cost"].update(cost)
    return build_problem(kickocp.resolve(cfg)), cfg


@pytest.mark.parametrize("convention", ["joint", "thesis"])
def test_optimal_control_matches_the_hand_formula(convention):
    problem, cfg = planar(convention, a=1.3, b=0.7)
    pmp = pmp_system(problem)
    rng = np.random.default_rng(1)
    a, b = cfg["cost"]["a"], cfg["cost"]["b"]
    for _ in range(5):
        x, lam = rng.standard_normal(4), rng.standard_normal(4)
        u = np.asarray(pmp.control(x, lam)).ravel()
        # dH/du = 0 with H = 1 + a/2 g^2 + b/2 m^2 + lam . f: the torques enter (eta, nu) only.
        if convention == "joint":  # eta' += g, nu' += m
            expected = [-lam[2] / a, -lam[3] / b]
        else:  # eta' += g - m, nu' += m
            expected = [-lam[2] / a, (lam[2] - lam[3]) / b]
        np.testing.assert_allclose(u, expected, atol=1e-13)


def test_costate_rate_is_minus_dH_dx_by_finite_differences():
    problem, _ = planar()
    pmp = pmp_system(problem)
    rng = np.random.default_rng(2)
    x, lam = rng.standard_normal(4), rng.standard_normal(4)
    ydot = np.asarray(pmp.flow(np.concatenate([x, lam]))).ravel()
    u = np.asarray(pmp.control(x, lam)).ravel()

    def H(xx, ll):  # the Hamiltonian at a fixed control, from the problem's own functions
        return float(problem.running_cost(xx, u) + ll @ np.asarray(problem.dynamics(xx, u)).ravel())

    eps = 1e-6
    grad_x = [(H(x + eps * e, lam) - H(x - eps * e, lam)) / (2 * eps) for e in np.eye(4)]
    grad_l = [(H(x, lam + eps * e) - H(x, lam - eps * e)) / (2 * eps) for e in np.eye(4)]
    np.testing.assert_allclose(ydot[4:], -np.array(grad_x), atol=1e-8)
    np.testing.assert_allclose(ydot[:4], grad_l, atol=1e-8)
    # H at u* is the minimum over u (convex): any other control gives a larger value.
    for du in rng.standard_normal((5, 2)):
        assert float(problem.running_cost(x, u + 0.1 * du) + lam @ np.asarray(problem.dynamics(x, u + 0.1 * du)).ravel()) > H(x, lam)
    assert abs(float(pmp.hamiltonian(x, lam)) - H(x, lam)) < 1e-12


def test_refuses_a_hamiltonian_not_quadratic_in_u():
    problem, _ = planar()
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    quartic = ca.Function("running_cost", [x, u], [1 + ca.sumsqr(u) ** 2])
    with pytest.raises(PMPRefused, match="not quadratic in the controls"):
        pmp_system(dataclasses.replace(problem, running_cost=quartic))


def test_refuses_a_concave_control_hamiltonian():
    problem, _ = planar()
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    concave = ca.Function("running_cost", [x, u], [1 - ca.sumsqr(u)])
    with pytest.raises(PMPRefused, match="not strictly convex"):
        pmp_system(dataclasses.replace(problem, running_cost=concave))


def test_transversality_projection_leaves_only_the_free_direction():
    """With the hard end, the free direction is the knee rate: changing nu(t1) alone."""
    problem, _ = planar()
    pmp = pmp_system(problem)
    x1 = np.array([np.pi / 2, 0.0, 0.3, 0.2])
    N = pmp.free_terminal_directions(x1)
    assert N.shape == (4, 1)
    # Along N: alpha, beta and the hip rate e = (G^-1 pi)_0 do not change.
    e = lambda x: float(problem.outputs["velocities"](x)[0])  # noqa: E731
    d = N[:, 0] * 1e-6
    assert abs(d[0]) < 1e-15 and abs(d[1]) < 1e-15
    assert abs(e(x1 + d) - e(x1 - d)) < 1e-14
