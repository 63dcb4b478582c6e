"""Pontryagin shooting on the planar kick: convergence, accuracy, agreement with the direct method."""

from indirect_checks import assert_shooting_converged
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import kickocp
from kickocp.indirect import PMPRefused, pmp_system, solve_indirect
from kickocp.indirect.contact import pinned_bounds, with_tangential_arrival
from kickocp.indirect.method import shooting_problem, warm_start_vector
from kickocp.indirect.verification import bound_violation
from kickocp.indirect.shooting import newton
from kickocp.kicks import build_problem
from kickocp.methods import solve

#: One pytest-xdist worker for the module: its tests share the module's solves of each planar config.
pytestmark = pytest.mark.xdist_group("indirect_shooting")

CONFIGS = ["configs/planar_front_kick.toml", "configs/planar_front_kick_thesis.toml"]


def config(path, **indirect):
    cfg = kickocp.load_config(path)
    cfg["method"]["name"] = "indirect"
    cfg["indirect"].update(indirect)
    return kickocp.resolve(cfg)


@pytest.fixture(scope="module", params=CONFIGS)
def solved(request, shared_solve):
    return request.param, shared_solve(config(request.param))


def test_converges_from_the_warm_start(solved):
    _, r = solved
    s = r.summary
    assert_shooting_converged(r)  # beta <= 0 on the whole fine grid included
    assert len(s["costate_initial"]) == 4 and np.isfinite(s["direct_cost"])
    # The knee arrives tangentially at its bound (see test_plain_extremal_crosses_the_knee_bound).
    assert [c.split()[0] for c in s["terminal_contacts"]] == ["knee_angle"]
    assert abs(r["velocities"][-1, 1]) < 1e-10
    assert s["terminal_multipliers"][-1] < 0  # KKT sign of n(t1) >= 0 in the minimum form


def true_terminal_residual(cfg, r):
    """The shooting residual re-integrated by an independent integrator (SciPy DOP853)."""
    problem = build_problem(cfg)
    touched = with_tangential_arrival(problem, pinned_bounds(problem, r["state"][-1]))
    pmp = pmp_system(touched)
    lam0, T = np.array(r.summary["costate_initial"]), r.final_time
    y0 = np.concatenate([np.zeros(4), lam0])
    sol = solve_ivp(lambda s, y: T * np.asarray(pmp.flow(y)).ravel(), (0, 1), y0, method="DOP853", rtol=2.3e-14, atol=1e-15)
    y1 = sol.y[:, -1]
    shooting = shooting_problem(cfg, pmp, r["state"][-1])
    return float(np.max(np.abs(np.asarray(shooting._terminal(y1[:4], y1[4:])[0]))))


def test_shooting_residual_holds_for_an_independent_integrator(solved):
    path, r = solved
    assert true_terminal_residual(config(path), r) < 1e-10


@pytest.mark.parametrize("segments", [1, 3])
def test_jacobian_matches_finite_differences(segments):
    cfg = config(CONFIGS[0], nodes=segments)
    problem = build_problem(cfg)
    direct = solve(kickocp.resolve({**cfg, "method": {**cfg["method"], "name": "collocation", "N": 20}}))
    shooting = shooting_problem(cfg, pmp_system(problem), direct["state"][-1])
    z = warm_start_vector(shooting, direct)
    F, J = shooting.jacobian(z)
    np.testing.assert_allclose(F, shooting.residual(z), atol=1e-10)
    eps = 1e-6
    fd = np.column_stack([(shooting.residual(z + eps * e) - shooting.residual(z - eps * e)) / (2 * eps)
                          for e in np.eye(len(z))])
    assert np.max(np.abs(J - fd)) < 1e-6 * max(1.0, np.max(np.abs(J)))


def test_multiple_shooting_reaches_the_same_extremal(solved):
    path, single = solved
    multi = solve_indirect(config(path, nodes=4))
    assert multi.status == "solved", multi.summary["message"]
    assert multi.summary["shooting_segments"] == 4
    assert multi.summary["shooting_residual"] < 1e-10 and multi.summary["max_hamiltonian"] < 1e-8
    assert multi.summary["newton_iterations"] <= 15
    np.testing.assert_allclose(multi.summary["costate_initial"], single.summary["costate_initial"], atol=1e-8)
    assert abs(multi.final_time - single.final_time) < 1e-9
    assert abs(multi.cost - single.cost) < 1e-10


def test_plain_extremal_crosses_the_knee_bound():
    """Why tangential arrival: with plain transversality (n(t1) free) the extremal near the
    direct solution arrives with the knee flexing, n(t1) < 0, so beta > 0 just before t1."""
    cfg = config(CONFIGS[0])
    problem = build_problem(cfg)
    direct = solve(kickocp.resolve({**cfg, "method": {**cfg["method"], "name": "collocation"}}))
    shooting = shooting_problem(cfg, pmp_system(problem), direct["state"][-1])
    report = newton(shooting, warm_start_vector(shooting, direct), 1e-10, 15)
    assert report.converged
    t, y = shooting.dense(report.z, 2000)
    u = np.asarray(shooting.pmp.control.map(len(t))(y[:, :4].T, y[:, 4:].T)).T
    violation, what = bound_violation(problem, t, y[:, :4], u)
    assert what == "the bound on knee_angle" and violation > 1e-4
    assert np.all(t[y[:, 1] > 0] > 0.99 * t[-1])  # only in the last 1 % of the kick
    assert float(problem.outputs["velocities"](y[-1, :4])[1]) < -0.1


@pytest.mark.slow
@pytest.mark.parametrize("path", CONFIGS)
def test_cost_equals_a_fine_mesh_direct_solve(path, shared_solve):
    """Radau degree 3, N = 240, of the same problem (tangential arrival at the knee bound)."""
    cfg = config(path)
    indirect = shared_solve(cfg)
    problem = build_problem(cfg)
    touched = with_tangential_arrival(problem, pinned_bounds(problem, indirect["state"][-1]))
    fine = solve(kickocp.resolve({**cfg, "method": {**cfg["method"], "name": "collocation", "N": 240, "scheme": "radau", "degree": 3}}),
                 problem=touched)
    assert fine.solved
    assert abs(indirect.cost - fine.cost) / fine.cost < 1e-6
    assert abs(indirect.final_time - fine.final_time) < 1e-6


def test_refuses_active_state_constraints_in_the_interior():
    cfg = config("configs/planar_front_kick.toml")
    cfg["bounds"]["hip_angle"] = [-np.inf, np.pi / 2]
    with pytest.raises(PMPRefused, match="active inside"):
        solve_indirect(cfg)


def test_path_constraints_are_refused_before_any_solve(monkeypatch):
    import importlib

    def no_solve(*args, **kwargs):
        raise AssertionError("a direct solve ran before the refusal")

    monkeypatch.setattr(importlib.import_module("kickocp.indirect.method"), "solve_direct", no_solve)
    with pytest.raises(PMPRefused, match=r"path constraints \(hip_rate\)"):
        solve_indirect(config("configs/planar_front_kick_region.toml"))


def test_the_newton_factorisation_solves_accurately_and_refuses_singular_jacobians():
    from kickocp.indirect.shooting import _factorised

    rng = np.random.default_rng(3)
    J = rng.standard_normal((40, 40)) + 10 * np.eye(40)
    b = rng.standard_normal(40)
    x = _factorised(J)(b)
    np.testing.assert_allclose(J @ x, b, rtol=0, atol=1e-13)
    singular = J.copy()
    singular[:, 5] = singular[:, 7]  # two equal columns
    with pytest.raises(np.linalg.LinAlgError):
        _factorised(singular)
    nearly = J.copy()
    nearly[:, 5] = J[:, 7] * (1 + 1e-17) + 1e-16 * rng.standard_normal(40)  # condition far above 1e15
    with pytest.raises(np.linalg.LinAlgError):
        _factorised(nearly)
    with pytest.raises(np.linalg.LinAlgError, match="non-finite"):
        _factorised(np.full((3, 3), np.nan))
