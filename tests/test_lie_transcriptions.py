"""Group-preserving transcriptions: exact unit norm, order, the planar embedding, SO(3) targets."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import kickocp

from kickocp import ConfigError, resolve
from kickocp.cli import main
from kickocp.integrators import ReferenceIntegrator, lagrange_basis, rk4_step
from kickocp.kicks import build_problem
from kickocp.kicks.roundhouse import target_rotor
from kickocp.models import RoundhouseKick
from kickocp.methods import solve
from kickocp.transcriptions import LieMultipleShooting, RotorChart

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def problem():
    return build_problem(resolve({"problem": "roundhouse_kick"}))


@pytest.fixture(scope="module")
def planar_problem():
    return build_problem(resolve({"problem": "planar_front_kick"}))


def random_state(rng, scale=1.0):
    q = rng.normal(size=4)
    return np.r_[q / np.linalg.norm(q), rng.uniform(-2.5, 0.0), scale * rng.normal(size=4)]


def test_chart_reads_the_body_angular_velocity_from_the_dynamics(problem):
    chart = RotorChart(problem)
    assert chart.nz == 8 and chart.other_index == [4, 5, 6, 7, 8]
    velocities = problem.outputs["velocities"]
    for _ in range(5):
        x, u = random_state(RNG), RNG.normal(size=4)
        z0 = np.asarray(chart.start_of(x)).ravel()
        zdot = np.asarray(chart.local_dynamics(z0, np.r_[u, x[:4]])).ravel()
        # At ξ = 0, dexp⁻¹ is the identity: ξ̇ is the body angular velocity e.
        np.testing.assert_allclose(zdot[:3], np.asarray(velocities(x)).ravel()[:3], atol=1e-13)
        np.testing.assert_allclose(zdot[3:], np.asarray(problem.dynamics(x, u)).ravel()[4:], atol=1e-13)


def test_rkmk4_keeps_rotors_unit_and_has_order_four(problem):
    ms = LieMultipleShooting(1, substeps=1).bind(problem)
    F = ms.interval()
    reference = ReferenceIntegrator(problem.dynamics, lagrange_basis([0.0]), tol=1e-13)
    x, u = random_state(RNG, 0.5), RNG.normal(size=4)
    for h in (0.5, 1.0):  # large steps: the norm is kept by construction, not by accuracy
        xf = np.asarray(F(x, u, h, problem.parameters.values)[0]).ravel()
        assert abs(np.linalg.norm(xf[:4]) - 1) < 1e-14
    errors = []
    for h in (0.1, 0.05, 0.025):
        xf = np.asarray(F(x, u, h, problem.parameters.values)[0]).ravel()
        errors.append(np.max(np.abs(xf - reference.interval(x, u[:, None], h))))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 4.5), orders  # local error O(h^5)


def embed(xp):
    a, b, eta, nu = xp
    return np.r_[np.cos(a / 2), 0.0, np.sin(a / 2), 0.0, b, 0.0, eta, 0.0, nu]


def test_planar_discrete_problem_embeds_exactly(problem, planar_problem):
    """On the maximal torus RKMK4 in the exp chart is RK4 in the joint angles, step for step."""
    F = LieMultipleShooting(1, substeps=4).bind(problem).interval()
    Fp = rk4_step(planar_problem.dynamics, planar_problem.with_parameters("running_cost"), 4)
    p, pp = problem.parameters.values, planar_problem.parameters.values
    for _ in range(5):
        xp, up, h = np.r_[RNG.uniform(-1, 2), RNG.uniform(-2, 0), RNG.normal(size=2)], RNG.normal(size=2), 0.05
        xf, q = F(embed(xp), np.r_[0, up[0], 0, up[1]], h, p)
        xpf, qp = Fp(xp, up, h, pp)
        np.testing.assert_allclose(np.asarray(xf).ravel(), embed(np.asarray(xpf).ravel()), atol=1e-13)
        assert abs(float(q) - float(qp)) < 1e-13


def test_terminal_set_accepts_both_signs_with_full_rank(problem):
    target = target_rotor(resolve({"problem": "roundhouse_kick"}))
    np.testing.assert_allclose(target, [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-15)  # docs/model.md §3
    x = ca.SX.sym("x", 9)
    J = ca.Function("J", [x], [ca.jacobian(problem.terminal.residual(x), x)])
    for sign in (1, -1):
        q = np.r_[sign * target, 0.0]
        momenta = np.asarray(RoundhouseKick().metric(q)) @ [0, 0, 0, 0.7]  # thigh at rest, knee moving
        xs = np.r_[q, momenta]
        assert problem.terminal.violation(xs) < 1e-13
        assert np.linalg.matrix_rank(np.asarray(J(xs)), tol=1e-10) == problem.terminal.size == 7
    assert problem.terminal.violation(np.r_[1, 0, 0, 0, 0, 0, 0, 0, 0.7]) > 0.5


def test_lie_collocation_solves_a_coarse_roundhouse_kick_on_the_group():
    cfg = resolve({"problem": "roundhouse_kick", "method": {"N": 12}})
    result = solve(cfg)
    assert result.solved
    assert result.summary["method_description"].startswith("radau collocation on the group")
    # Every node and every collocation point (3 per interval) is measured.
    assert result.summary["max_unit_norm_error"] < 1e-12
    assert result.summary["boundary_residual"] < 1e-8


def test_roundhouse_config_errors_are_one_line(tmp_path):
    with pytest.raises(ConfigError, match="target.hip_axis"):
        resolve({"problem": "roundhouse_kick", "target": {"hip_axis": [0, 0, 0]}})
    with pytest.raises(ConfigError, match="target.hip_axis"):
        resolve({"problem": "roundhouse_kick", "target": {"hip_axis": [0, 1]}})
    assert main(["solve", "--config", "configs/planar_front_kick.toml", "--init", "torus", "-q"]) == 2
    assert main(["solve", "--config", "configs/planar_front_kick.toml", "--starts", "3", "-q"]) == 2
    rh = "configs/roundhouse_kick.toml"
    assert main(["solve", "--config", rh, "--starts", "0", "-q"]) == 2
    assert main(["solve", "--config", rh, "--starts", "2", "--init", "torus", "-q"]) == 2
    assert main(["solve", "--config", rh, "--set", "bounds.hip_angle=[0, 1]", "-q"]) == 2
    # ... and the planar kick refuses a roundhouse target rather than ignoring it
    assert main(["solve", "--config", "configs/planar_front_kick.toml", "--set", "target.hip_angle=1.0", "-q"]) == 2
    # (refused by the planar family's schema, which has no [target])
    with pytest.raises(ConfigError, match=r"config key 'target' does not apply to problem 'planar_front_kick' \(only to roundhouse_kick\)"):
        resolve({"target": {"hip_axis": [1.0, 0.0, 0.0]}})
    # ... by rotation, not by its digits: the shipped roundhouse config writes sqrt(2)/2, the
    # schema 1/sqrt(2), one bit apart; so the roundhouse config still solves as the planar kick
    assert main(["solve", "--config", rh, "--set", "problem=planar_front_kick", "--N", "6", "-q",
                 "--out", str(tmp_path / "planar")]) == 0
    solver = kickocp.DirectSolver(resolve({"method": {"N": 6}}))
    with pytest.raises(ConfigError, match=r"'target' does not apply to problem 'planar_front_kick'"):
        solver.solve(target={"hip_angle": 1.0})  # the schema's reason, not "needs a new DirectSolver"


def test_torus_map_is_thesis_eq_3_1_and_the_plain_embedding_for_a_planar_target():
    from kickocp.kicks.roundhouse import lift_guess, torus_map

    model = RoundhouseKick()
    t = np.linspace(0, 2.0, 21)
    alpha, beta = np.pi / 2 * np.sin(np.pi * t / 4) ** 2, -np.sin(np.pi * t / 2)
    state = np.column_stack([alpha, beta, np.zeros((21, 2))])
    velocity = np.column_stack([np.gradient(alpha, t), np.gradient(beta, t)])
    control = np.column_stack([np.ones(21), 2 * np.ones(21)])
    cfg = resolve({"problem": "roundhouse_kick"})
    g = torus_map(model, cfg, t, state, velocity, t, control)
    # Eq. 3.1: w_α = cos α - sin α (b3 + b2)/√2 = (cos α, 0, sin α/√2, sin α/√2) as a quaternion.
    expected = np.column_stack([np.cos(alpha), 0 * alpha, np.sin(alpha) / np.sqrt(2), np.sin(alpha) / np.sqrt(2)])
    np.testing.assert_allclose(g.state[:, :4], expected, atol=1e-15)
    np.testing.assert_allclose(g.state[-1, :4], target_rotor(cfg), atol=1e-15)
    np.testing.assert_allclose(g.state[:, 4], beta, atol=0)
    # Momenta are G v with body velocity 2 α̇ â, n = β̇.
    axis = np.array([0, 1, 1]) / np.sqrt(2)
    for k in (3, 10):
        v = np.r_[2 * velocity[k, 0] * axis, velocity[k, 1]]
        np.testing.assert_allclose(g.state[k, 5:], np.asarray(model.metric(g.state[k, :5])) @ v, atol=1e-14)
    planar_cfg = resolve({"problem": "roundhouse_kick", "target": {"hip_axis": [0, 1, 0], "hip_angle": np.pi / 2}})
    gp = torus_map(model, planar_cfg, t, state, velocity, t, control)
    np.testing.assert_allclose(gp.state[:, :4], [embed(x)[:4] for x in state], atol=1e-15)
    np.testing.assert_allclose(gp.control, np.column_stack([0 * t, control[:, 0], 0 * t, control[:, 1]]), atol=1e-15)
    lift = lift_guess(model, cfg)
    np.testing.assert_allclose(lift.state[0, :5], [1, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(lift.state[-1, :4], target_rotor(cfg), atol=1e-12)
