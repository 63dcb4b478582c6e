"""Physics of the roundhouse model, each check against something it was not derived from.

* the planar model (docs/model.md §3 maximal torus): vector field and flow;
* conservation laws of the uncontrolled flow and the angular-momentum balance of Newton–Euler
  mechanics, with the angular momentum computed here in numpy from positions and velocities;
* central finite differences along the group (w ⊗ exp(ε a)) for δH/δw and Hamilton's equations;
* the thesis's G (Eq. 2.11) and δV/δw (Eq. 2.12), in the corrected form docs/roundhouse.md gives.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kickocp import lie
from kickocp.models import LegParameters, PlanarFrontKick, RoundhouseKick

RNG = np.random.default_rng(20261214)
P = LegParameters()


def random_rotor(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def random_state(rng, scale=1.0):
    return np.r_[random_rotor(rng), rng.uniform(-2.5, 0.0), scale * rng.normal(size=4)]


def embed(xp):
    """Planar state (α, β, η, ν) -> roundhouse state (hip rotor about e2)."""
    a, b, eta, nu = xp
    return np.r_[np.cos(a / 2), 0.0, np.sin(a / 2), 0.0, b, 0.0, eta, 0.0, nu]


def embed_rate(xp, xpdot):
    a = xp[0]
    qdot = 0.5 * xpdot[0] * np.array([-np.sin(a / 2), 0.0, np.cos(a / 2), 0.0])
    return np.r_[qdot, xpdot[1], 0.0, xpdot[2], 0.0, xpdot[3]]


def integrate(f, x0, u, t1, tol=1e-14):
    x, p = ca.SX.sym("x", f.size1_in(0)), ca.SX.sym("u", f.size1_in(1))
    F = ca.integrator("F", "cvodes", {"x": x, "p": p, "ode": f(x, p)}, 0.0, np.linspace(0, t1, 41)[1:],
                      {"abstol": tol, "reltol": tol, "max_num_steps": 200000})
    return np.column_stack([x0, np.asarray(F(x0=x0, p=u)["xf"])]).T


@pytest.mark.parametrize("convention", ["joint", "thesis"])
def test_planar_restriction_vector_field(convention):
    rh, pl = RoundhouseKick(P, convention), PlanarFrontKick(P, convention)
    for _ in range(20):
        xp = np.r_[RNG.uniform(-3, 3), RNG.uniform(-3, 0), RNG.normal(size=2)]
        up = RNG.normal(size=2)
        expected = embed_rate(xp, np.asarray(pl.dynamics(xp, up)).ravel())
        got = np.asarray(rh.dynamics(embed(xp), np.r_[0.0, up[0], 0.0, up[1]])).ravel()
        np.testing.assert_allclose(got, expected, atol=1e-12, rtol=0)


def test_planar_restriction_flow_and_positions():
    rh, pl = RoundhouseKick(P), PlanarFrontKick(P)
    xp0, up = np.array([0.2, -0.3, 0.5, -0.2]), np.array([0.7, -0.4])
    planar = integrate(pl.dynamics, xp0, up, 2.0)
    full = integrate(rh.dynamics, embed(xp0), np.r_[0.0, up[0], 0.0, up[1]], 2.0)
    np.testing.assert_allclose(full, np.array([embed(x) for x in planar]), atol=1e-10, rtol=0)
    # Same rotors, same leg: knee and foot coincide (the leg swings toward -e1, docs/model.md §3).
    for xp, x in zip(planar[::10], full[::10]):
        for a, b in zip(pl.world_points(xp[:2]), rh.world_points(x[:5])):
            np.testing.assert_allclose(np.asarray(b).ravel(), np.asarray(a).ravel(), atol=1e-10)
    foot = np.asarray(pl.world_points([np.pi / 2, 0.0])[1]).ravel()
    np.testing.assert_allclose(foot, [-(P.l1 + 2 * P.l2), 0, 0], atol=1e-15)


# --- an independent Newton–Euler description of the same leg (numpy + scipy) ----------------
def _rotations(x):
    Ra = Rotation.from_quat([x[1], x[2], x[3], x[0]]).as_matrix()  # scipy is scalar-last
    Rb = Rotation.from_rotvec([0.0, x[4], 0.0]).as_matrix()
    return Ra, Rb


def angular_momentum(x, v):
    """World angular momentum about the hip, from positions and body velocities (e, n)."""
    Ra, Rb = _rotations(x)
    e, n = v[:3], v[3]
    r1, r2 = np.array([0, 0, -P.l1]), np.array([0, 0, -2 * P.l2])
    I1 = np.diag([P.m1 * P.l1**2 / 3] * 2 + [P.m1 * P.radius**2 / 2])
    I2 = np.diag([P.m2 * P.l2**2 / 3] * 2 + [P.m2 * P.radius**2 / 2])
    omega_shank = e + n * np.array([0, 1.0, 0])  # thigh frame: the hinge axis is the thigh's e2
    c_body = r1 + Rb @ r2 / 2
    c_rate_body = np.cross(e, c_body) + Rb @ np.cross([0, n, 0], r2 / 2)
    c, c_rate = Ra @ c_body, Ra @ c_rate_body
    return Ra @ I1 @ e + Ra @ Rb @ I2 @ Rb.T @ omega_shank + P.m2 * np.cross(c, c_rate)


def gravity_torque(x):
    Ra, Rb = _rotations(x)
    r1, r2 = np.array([0, 0, -P.l1]), np.array([0, 0, -2 * P.l2])
    down = np.array([0, 0, -P.g])
    return P.m1 * np.cross(Ra @ r1 / 2, down) + P.m2 * np.cross(Ra @ (r1 + Rb @ r2 / 2), down)


def test_uncontrolled_conservation_of_energy_and_vertical_angular_momentum():
    rh = RoundhouseKick(P)
    x0 = np.r_[np.asarray(lie.exp([0.4, -0.3, 0.9])).ravel(), -0.8, 0.3, -0.2, 0.5, 0.4]
    traj = integrate(rh.dynamics, x0, np.zeros(4), 5.0)
    H = np.array([float(rh.hamiltonian(x)) for x in traj])
    Lz = np.array([angular_momentum(x, np.asarray(rh.velocities(x)).ravel())[2] for x in traj])
    assert np.ptp(H) < 1e-9 * max(1.0, abs(H[0]))
    assert np.ptp(Lz) < 1e-9
    assert np.std(traj[:, 5:8]) > 0.1  # the motion is far from trivial
    # CVODES is not group-preserving; at 1e-12 it stays on the unit sphere anyway.
    assert np.max(np.abs(np.linalg.norm(traj[:, :4], axis=1) - 1)) < 1e-9


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_angular_momentum_balance_with_torques(seed):
    """dL/dt = gravity torque + hip torque (world), the knee torque internal (joint convention).

    Catches the sign of the coadjoint term, the torque frame and G at once.
    """
    rng = np.random.default_rng(seed)
    rh = RoundhouseKick(P)
    x0, u = random_state(rng, 0.5), rng.normal(size=4)
    dt = 1e-4
    traj = integrate(rh.dynamics, x0, u, 2 * dt)  # 41 samples over [0, 2 dt]
    t = np.linspace(0, 2 * dt, 41)
    k = 20
    L = [angular_momentum(x, np.asarray(rh.velocities(x)).ravel()) for x in (traj[k - 10], traj[k + 10])]
    rate = (L[1] - L[0]) / (t[k + 10] - t[k - 10])
    Ra, _ = _rotations(traj[k])
    np.testing.assert_allclose(rate, gravity_torque(traj[k]) + Ra @ u[:3], atol=1e-6)


def _H_perturbed(rh, x, eps, axis_block):
    """H at w_α ⊗ exp(ε a) (block 0, a ∈ R³) or β + ε (block 1)."""
    x = np.array(x, float)
    if axis_block == 0:
        x[:4] = np.asarray(lie.qmul(x[:4], lie.exp(eps))).ravel()
    else:
        x[4] += eps[0]
    return float(rh.hamiltonian(x))


def _fd_group_gradient(rh, x, h=1e-5):
    grad = []
    for i in range(3):
        d = np.zeros(3)
        d[i] = h
        grad.append((_H_perturbed(rh, x, d, 0) - _H_perturbed(rh, x, -d, 0)) / (2 * h))
    grad.append((_H_perturbed(rh, x, [h], 1) - _H_perturbed(rh, x, [-h], 1)) / (2 * h))
    return np.array(grad)


def _fd_velocity(rh, x, h=1e-5):
    v = []
    for i in range(4):
        d = np.zeros(9)
        d[5 + i] = h
        v.append((float(rh.hamiltonian(x + d)) - float(rh.hamiltonian(x - d))) / (2 * h))
    return np.array(v)


def test_right_gradient_and_vector_field_against_finite_differences_on_the_group():
    rh = RoundhouseKick(P)
    x, u = ca.SX.sym("x", 9), ca.SX.sym("u", 4)
    dH_dw = ca.Function("dHdw", [x], [lie.right_gradient(
        lambda *w: rh.hamiltonian_of(list(w), x[5:]), rh.rotors(x[:5]), rh.algebra_axes)])
    for _ in range(10):
        xs, us = random_state(RNG), RNG.normal(size=4)
        grad = _fd_group_gradient(rh, xs)
        np.testing.assert_allclose(np.asarray(dH_dw(xs)).ravel(), grad, atol=1e-8)
        # Hamilton's equations assembled from finite differences of H alone.
        v = _fd_velocity(rh, xs)
        e, eta = v[:3], xs[5:8]
        qdot = 0.5 * np.asarray(lie.qmul(xs[:4], np.r_[0.0, e])).ravel()
        eta_dot = -grad[:3] + np.cross(eta, e) + us[:3]
        nu_dot = -grad[3] + us[3]
        expected = np.r_[qdot, v[3], eta_dot, nu_dot]
        np.testing.assert_allclose(np.asarray(rh.dynamics(xs, us)).ravel(), expected, atol=1e-8)


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def test_metric_against_corrected_thesis_eq_2_11():
    """G in body velocities (e, n): Eq. 2.11 without R_α (T is left-invariant), CoM at r2/2,
    no ½ on G_ne (docs/roundhouse.md lists the differences)."""
    rh = RoundhouseKick(P)
    I1 = np.diag([P.m1 * P.l1**2 / 3] * 2 + [P.m1 * P.radius**2 / 2])
    I2 = np.diag([P.m2 * P.l2**2 / 3] * 2 + [P.m2 * P.radius**2 / 2])
    r1, r2 = np.array([0, 0, -P.l1]), np.array([0, 0, -2 * P.l2])
    e2 = np.array([0, 1.0, 0])
    for _ in range(5):
        x = random_state(RNG)
        _, Rb = _rotations(x)
        c = r1 + Rb @ r2 / 2  # shank CoM in the thigh frame
        I2t = Rb @ I2 @ Rb.T
        # m2 |e × c + n e2 × R_β r2/2|² + ⟨e + n e2, I2t (e + n e2)⟩ + ⟨e, I1 e⟩
        Ge = I1 + I2t + P.m2 * _skew(c).T @ _skew(c)
        Gne = I2t @ e2 + P.m2 * _skew(c).T @ _skew(Rb @ r2 / 2) @ e2
        Gn = e2 @ I2t @ e2 + P.m2 * (P.l2**2)
        G = np.block([[Ge, Gne[:, None]], [Gne[None, :], np.array([[Gn]])]])
        np.testing.assert_allclose(np.asarray(rh.metric(x[:5])), G, atol=1e-13)


def test_potential_gradient_against_corrected_thesis_eq_2_12():
    rh = RoundhouseKick(P)
    r1, r2 = np.array([0, 0, -P.l1]), np.array([0, 0, -2 * P.l2])
    x = ca.SX.sym("x", 9)
    dV = ca.Function("dV", [x], [lie.right_gradient(lambda *w: rh.potential(list(w)), rh.rotors(x[:5]), rh.algebra_axes)])
    for _ in range(5):
        xs = random_state(RNG)
        Ra, Rb = _rotations(xs)
        weighted = P.m1 * r1 / 2 + P.m2 * (r1 + Rb @ r2 / 2)
        up_in_thigh = Ra.T @ np.array([0, 0, 1.0])
        dV_alpha = P.g * np.cross(weighted, up_in_thigh)
        up_in_shank = Rb.T @ up_in_thigh  # the thesis writes w_β⁻¹ e3 w_β, without R_α
        dV_beta = P.g * P.m2 * np.cross(r2 / 2, up_in_shank)[1]
        np.testing.assert_allclose(np.asarray(dV(xs)).ravel(), np.r_[dV_alpha, dV_beta], atol=1e-13)


def test_momenta_invert_the_velocities():
    """``momenta(q, v)`` (G v) and ``velocities(x)`` (G⁻¹ π, a linear solve) are inverse maps."""
    rh = RoundhouseKick(P)
    for _ in range(5):
        x = random_state(RNG)
        v = np.asarray(rh.velocities(x)).ravel()
        np.testing.assert_allclose(np.asarray(rh.momenta(x[:5], v)).ravel(), x[5:], rtol=1e-12, atol=1e-13)
