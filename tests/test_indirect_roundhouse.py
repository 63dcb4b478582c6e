"""Pontryagin shooting on SO(3) x SO(2): the roundhouse kick's costate space, warm start and extremal.

The sign of the coadjoint term and the right-trivialized derivatives are checked against things
they were not derived from: the same problem written in ambient quaternion coordinates (a
Euclidean costate in R⁴, mapped by ``p = Eᵀ λ_q``), the planar kick embedded on the maximal
torus, and finite differences along ``q ⊗ exp(ε a)``.
"""

from indirect_checks import assert_shooting_converged
from shared_solves import offer

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import kickocp
from kickocp import lie
from kickocp.indirect import solve_indirect
from kickocp.indirect.group import RotorStates
from kickocp.indirect.method import shooting_problem, warm_start_vector
from kickocp.indirect.pmp import EuclideanStates, pmp_system
from kickocp.indirect.shooting import newton
from kickocp.indirect.warmstart import costate_estimate
from kickocp.kicks import build_problem
from kickocp.methods import solve

CONFIG = "configs/roundhouse_kick.toml"
#: One pytest-xdist worker for the module: its tests share the roundhouse's indirect solve.
pytestmark = pytest.mark.xdist_group("indirect_roundhouse")
RNG = np.random.default_rng(7)


def config(path=CONFIG, **indirect):
    cfg = kickocp.load_config(path)
    cfg["method"]["name"] = "indirect"
    cfg["indirect"].update(indirect)
    return kickocp.resolve(cfg)


@pytest.fixture(scope="module")
def problem():
    return build_problem(config())


def flow_end(pmp, y0, t1):
    sol = solve_ivp(lambda t, y: np.asarray(pmp.flow(y)).ravel(), (0, t1), y0, method="DOP853", rtol=1e-13, atol=1e-13)
    return sol.y[:, -1]


class OppositeCoadjoint(RotorStates):
    """The same space with the coadjoint term's sign flipped (what the test must rule out)."""

    def costate_rate(self, hamiltonian, x, lam, xdot):
        rate = super().costate_rate(hamiltonian, x, lam, xdot)
        p = lam[0:3]
        return ca.vertcat(rate[0:3] - 2 * lie.ad_star(self.body_rate(x[0:4], xdot[0:4]), p), rate[3:])


def test_costate_layout(problem):
    pmp = pmp_system(problem)
    assert isinstance(pmp.space, RotorStates)
    assert (pmp.nx, pmp.nl) == (9, 8)
    assert pmp.space.costate_names(problem.state_names)[:4] == ["hip_body_x", "hip_body_y", "hip_body_z", "knee_angle"]


def test_group_costate_flow_equals_the_ambient_quaternion_flow(problem):
    """p = Eᵀ λ_q along the flow, E = ∂(q ⊗ exp(ε))/∂ε; only the +ad* sign reproduces it."""
    ambient = pmp_system(problem, EuclideanStates(problem.nx))
    group, wrong = pmp_system(problem), pmp_system(problem, OppositeCoadjoint(problem.nx, problem.rotor_blocks))
    space = group.space
    for _ in range(3):
        q = RNG.normal(size=4)
        x0 = np.r_[q / np.linalg.norm(q), RNG.uniform(-2, 0), 0.5 * RNG.normal(size=4)]
        lam_q = 0.5 * RNG.normal(size=9)
        ya = flow_end(ambient, np.r_[x0, lam_q], 0.7)
        yg = flow_end(group, np.r_[x0, space.from_ambient(x0, lam_q)], 0.7)
        yw = flow_end(wrong, np.r_[x0, space.from_ambient(x0, lam_q)], 0.7)
        mapped = space.from_ambient(ya[:9], ya[9:])
        np.testing.assert_allclose(yg[:9], ya[:9], atol=1e-11, rtol=0)
        np.testing.assert_allclose(yg[9:], mapped, atol=1e-11, rtol=0)
        assert np.max(np.abs(yw[9:] - mapped)) > 1e-3
        # Same Hamiltonian: H(x, Eᵀλ_q) = H_ambient(x, λ_q), to the flows' relative accuracy
        # (two different ODEs integrated separately; |H| reaches about 12 here).
        H_group, H_ambient = float(group.hamiltonian(yg[:9], yg[9:])), float(ambient.hamiltonian(ya[:9], ya[9:]))
        assert abs(H_group - H_ambient) < 1e-12 * max(1.0, abs(H_ambient))


def test_tangent_basis_is_the_derivative_of_the_exponential(problem):
    space = pmp_system(problem).space
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    x = np.r_[q, RNG.normal(size=5)]
    eps = ca.SX.sym("eps", 3)
    dq = ca.Function("dq", [eps], [ca.jacobian(lie.qmul(q, lie.exp(eps)), eps)])(np.zeros(3))
    E = space.tangent_basis(x)
    np.testing.assert_allclose(E[0:4, 0:3], np.asarray(dq), atol=1e-15)
    np.testing.assert_allclose(E[4:, 3:], np.eye(5), atol=0)


def test_right_trivialized_jacobian_by_finite_differences(problem):
    """Rows of space.jacobian(h) against central differences of h(q ⊗ exp(ε a), r + ε b)."""
    space = pmp_system(problem).space
    x = ca.SX.sym("x", 9)
    h = problem.terminal.residual(x)
    A = ca.Function("A", [x], [space.jacobian(h, x)])
    hf = ca.Function("h", [x], [h])
    q = RNG.normal(size=4)
    x0 = np.r_[q / np.linalg.norm(q), RNG.normal(size=5)]
    for k in range(8):
        d = np.zeros(8)
        d[k] = 1.0

        def moved(e):
            qq = np.asarray(lie.qmul(x0[:4], lie.exp(e * d[:3]))).ravel()
            return np.asarray(hf(np.r_[qq, x0[4:] + e * d[3:]])).ravel()

        fd = (moved(1e-6) - moved(-1e-6)) / 2e-6
        np.testing.assert_allclose(np.asarray(A(x0))[:, k], fd, atol=1e-8)


def test_planar_embedding_reproduces_the_planar_extremal_flow():
    """On the maximal torus (hip rotor exp(α e2)) the group flow is the planar flow: λ_α = p_y."""
    planar = pmp_system(build_problem(kickocp.resolve(kickocp.load_config("configs/planar_front_kick.toml"))))
    rh_cfg = kickocp.resolve(kickocp.load_config(CONFIG))
    group = pmp_system(build_problem(rh_cfg))

    def embed(y):
        a, b, pa, pb, la, lb, lpa, lpb = y
        return np.r_[np.cos(a / 2), 0, np.sin(a / 2), 0, b, 0, pa, 0, pb, 0, la, 0, lb, 0, lpa, 0, lpb]

    for _ in range(3):
        y0 = np.r_[RNG.uniform(0, 1.5), RNG.uniform(-2, 0), 0.5 * RNG.normal(size=2), RNG.normal(size=4)]
        np.testing.assert_allclose(flow_end(group, embed(y0), 1.0), embed(flow_end(planar, y0, 1.0)), atol=1e-10, rtol=0)


@pytest.fixture(scope="module")
def command_line_run(tmp_path_factory):
    """``kickocp solve --config configs/roundhouse_kick.toml --method indirect``, run once: the
    command-line test reads its output, the others its saved result (the module's tests share one
    pytest-xdist worker, ``pytestmark``, so the roundhouse is shot once)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root, out = Path(__file__).resolve().parents[1], tmp_path_factory.mktemp("roundhouse_indirect")
    env = {**os.environ, "PYTHONPATH": str(root)}
    run = subprocess.run([sys.executable, "-m", "kickocp", "solve", "--config", CONFIG, "--method", "indirect",
                          "--out", str(out)], cwd=root, env=env, capture_output=True, text=True)
    if run.returncode == 0:  # the shot roundhouse, for docs/indirect.md's table (test_indirect_doc_numbers)
        offer(out)
    return run, out


@pytest.fixture(scope="module")
def solved(command_line_run):
    run, out = command_line_run
    assert run.returncode == 0, run.stderr
    return kickocp.load(out)


@pytest.mark.slow
def test_roundhouse_converges_from_the_warm_start(solved):
    s = solved.summary
    assert_shooting_converged(solved)
    assert s["max_unit_norm_error"] < 1e-12
    assert s["terminal_contacts"] == []  # the knee arrives unfolding: n(t1) > 0 (inactive)
    assert solved["velocities"][-1, 3] > 0.1
    assert len(s["costate_initial"]) == 8
    assert abs(s["cost"] - s["direct_cost"]) < 1e-6 * s["cost"]


@pytest.mark.slow
def test_roundhouse_residual_holds_for_an_independent_integrator(solved, problem):
    pmp = pmp_system(problem)
    y0 = np.r_[pmp.initial_state(), solved.summary["costate_initial"]]
    T = solved.final_time
    sol = solve_ivp(lambda s, y: T * np.asarray(pmp.flow(y)).ravel(), (0, 1), y0, method="DOP853", rtol=2.3e-14, atol=1e-15)
    y1 = sol.y[:, -1]
    shooting = shooting_problem(config(), pmp, solved["state"][-1])
    assert np.max(np.abs(np.asarray(shooting._terminal(y1[:9], y1[9:])[0]))) < 1e-10
    assert abs(np.linalg.norm(y1[:4]) - 1) < 1e-12


@pytest.mark.slow
def test_roundhouse_cost_equals_the_fine_mesh_direct_cost(solved, default_solve):
    coarse = default_solve("roundhouse_kick")  # the shipped config's direct solve
    cfg = kickocp.resolve(kickocp.load_config(CONFIG))
    cfg["method"]["N"] = 240
    fine = solve(cfg, init=coarse)
    assert fine.solved
    assert abs(fine.cost - solved.cost) < 1e-6 * fine.cost
    assert abs(fine.final_time - solved.final_time) < 1e-6


@pytest.mark.slow
def test_roundhouse_warm_start_approaches_the_costate_as_n_grows(solved, problem):
    """Node estimates (continuity multipliers, quaternion rows by Eᵀ) -> the indirect costate."""
    pmp = pmp_system(problem)
    ref, P = np.asarray(solved["costate"]), len(solved["t"]) - 1
    errors = []
    for N in (20, 40, 80):
        cfg = kickocp.resolve(kickocp.load_config(CONFIG))
        cfg["method"]["N"] = N
        d = solve(cfg)
        est = costate_estimate(d, problem.rotor_blocks)
        X = np.asarray(d["state"])
        lam = np.array([pmp.space.from_ambient(X[k], est.nodes[k]) for k in range(N + 1)])
        errors.append(np.max(np.abs(lam - ref[:: P // N])))
        shooting = shooting_problem(config(), pmp, X[-1])
        report = newton(shooting, warm_start_vector(shooting, d))
        assert report.converged and report.iterations <= 15
        np.testing.assert_allclose(report.z[:8], solved.summary["costate_initial"], atol=1e-8)
    assert errors[0] < 1e-3 and errors[1] < errors[0] / 10 and errors[2] < errors[1] / 10, errors


@pytest.mark.slow
def test_roundhouse_multiple_shooting_on_the_group(solved):
    """M = 4 segments, node rotors as raw unknowns with continuity vec(q_s⁻¹ ⊗ q_e) and |q_s|² = 1."""
    r = solve_indirect(config(nodes=4))
    s = r.summary
    assert r.status == "solved", s["message"]
    assert s["shooting_residual"] < 1e-10 and s["boundary_residual"] < 1e-10 and s["max_hamiltonian"] < 1e-8
    assert s["newton_iterations"] <= 15 and s["max_unit_norm_error"] < 1e-12
    np.testing.assert_allclose(s["costate_initial"], solved.summary["costate_initial"], atol=1e-8)
    assert abs(r.cost - solved.cost) < 1e-10 * solved.cost


@pytest.mark.slow
def test_roundhouse_indirect_from_the_command_line(command_line_run):
    import json

    run, out = command_line_run
    assert run.returncode == 0, run.stderr
    assert "SOLVED" in run.stdout and "max unit-norm error" in run.stdout
    s = json.loads((out / "summary.json").read_text())
    for key in ("shooting_residual", "max_hamiltonian", "costate_initial", "newton_iterations", "direct_cost",
                "max_unit_norm_error"):
        assert key in s
    assert s["status"] == "solved" and s["shooting_residual"] < 1e-10
