"""Conjugate times (kickocp.indirect.conjugate) against answers computed by hand."""

import casadi as ca
import numpy as np
import pytest

from kickocp.indirect.conjugate import first_conjugate_time
from kickocp.indirect.pmp import pmp_system
from kickocp.problem import BoundarySet, Box, InitialGuess, OptimalControlProblem


def toy_problem(f, l, nx, nu, x0):
    """A free-end problem ``ẋ = f(x, u)``, cost ∫ l, from ``x0`` (only its flow is used)."""
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    names = tuple(f"x{i}" for i in range(nx))
    return OptimalControlProblem(
        name="toy", dynamics=ca.Function("f", [x, u], [f(x, u)]), running_cost=ca.Function("l", [x, u], [l(x, u)]),
        terminal_cost=ca.Function("phi", [x], [0]), initial=BoundarySet.point(x0, names),
        terminal=BoundarySet(ca.Function("free", [x], [ca.DM.zeros(0, 1)]), "free"),
        state_names=names, control_names=tuple(f"u{i}" for i in range(nu)), final_time=Box([0.1], [10.0]),
        state_bounds=Box.unbounded(nx), control_bounds=Box.unbounded(nu),
        guess=InitialGuess(np.array([0.0, 1.0]), np.zeros((2, nx)), np.array([0.0, 1.0]), np.zeros((2, nu)), 1.0))


def test_harmonic_jacobi_equation_fixed_final_time():
    """min ∫ (u² - x²)/2, ẋ = u, x(0) = 0 (fixed t1). By hand: 𝓗 = (u² - x²)/2 + λu, u* = -λ,
    λ̇ = -∂𝓗/∂x = x, so ẍ = -λ̇ = -x; the Jacobi field from δx(0) = 0 is δx = -δλ(0) sin t, which
    vanishes first at t = π: the first conjugate time is π (for any λ(0))."""
    pmp = pmp_system(toy_problem(lambda x, u: u, lambda x, u: (u**2 - x**2) / 2, 1, 1, [0.0]))
    for lam0 in (0.3, -2.0):
        r = first_conjugate_time(pmp, [0.0], [lam0], 5.0, fixed_final_time=True)
        assert r.time == pytest.approx(np.pi, abs=1e-10)
    assert first_conjugate_time(pmp, [0.0], [0.3], 3.0, fixed_final_time=True).time is None  # π > t1


def sphere():
    """Geodesics of the unit sphere, free final time: x = (θ, φ) (colatitude, longitude),
    θ̇ = u1, φ̇ = u2 / sin θ (so |velocity|² = θ̇² + sin²θ φ̇² = |u|²), cost ∫ (1 + |u|²)/2.
    𝓗 = (1 + |u|²)/2 + λ1 u1 + λ2 u2 / sin θ, u* = (-λ1, -λ2/sin θ), 𝓗* = ½ (1 - λ1² - λ2²/sin²θ):
    𝓗 = 0 forces unit speed, the extremals are unit-speed great circles. The level set 𝓗 = 0 is
    the circle of initial directions, so the map (direction, t) ↦ x(t) is the sphere's
    exponential map in polar coordinates: singular, away from t = 0, first at the antipode,
    t = π (the Jacobi field sin t · e⊥ of a great circle vanishes there)."""
    return toy_problem(lambda x, u: ca.vertcat(u[0], u[1] / ca.sin(x[0])), lambda x, u: (1 + ca.sumsqr(u)) / 2, 2, 2,
                       [np.pi / 2, 0.0])


@pytest.mark.parametrize("theta0, heading", [(np.pi / 2, np.pi / 2), (np.pi / 3, np.pi / 3), (2.0, -0.4)])
def test_sphere_geodesic_free_final_time(theta0, heading):
    pmp = pmp_system(sphere())
    # unit speed in direction (cos h, sin h) of (θ̇, sin θ φ̇): u = (cos h, sin h), λ = -(u1, u2 sin θ)
    lam0 = [-np.cos(heading), -np.sin(heading) * np.sin(theta0)]
    assert float(pmp.hamiltonian([theta0, 0.0], lam0)) == pytest.approx(0.0, abs=1e-15)
    r = first_conjugate_time(pmp, [theta0, 0.0], lam0, 4.0)
    assert r.time == pytest.approx(np.pi, abs=1e-9)
    assert first_conjugate_time(pmp, [theta0, 0.0], lam0, 3.1).time is None


def test_the_plane_has_no_conjugate_points():
    """ẋ = u in R², cost ∫ (1 + |u|²)/2: straight lines at unit speed, δx = t δu, never singular
    on the level set (δu ⊥ ẋ) together with ẋ."""
    pmp = pmp_system(toy_problem(lambda x, u: u, lambda x, u: (1 + ca.sumsqr(u)) / 2, 2, 2, [0.0, 0.0]))
    assert first_conjugate_time(pmp, [0.0, 0.0], [-0.6, -0.8], 50.0).time is None


def test_the_free_final_time_test_differs_from_the_fixed_one():
    """On the sphere the fixed-time test (both fields) sees the same antipode; on the harmonic
    problem with a free final time the level-set basis is empty and the test reduces to ẋ = 0,
    i.e. x = -λ(0) sin t stops at t = π/2: the free-time exponential map (t ↦ x(t)) folds there."""
    pmp = pmp_system(sphere())
    assert first_conjugate_time(pmp, [np.pi / 2, 0.0], [0.0, -1.0], 4.0, fixed_final_time=True).time == pytest.approx(np.pi, abs=1e-9)
    harmonic = pmp_system(toy_problem(lambda x, u: u, lambda x, u: (u**2 - x**2) / 2, 1, 1, [0.0]))
    assert first_conjugate_time(harmonic, [0.0], [0.3], 3.0).time == pytest.approx(np.pi / 2, abs=1e-10)


@pytest.mark.slow
def test_the_embedded_planar_kick_is_not_a_local_minimum_of_the_roundhouse_problem(shared_solve):
    """With an in-plane target the roundhouse problem contains the planar extremal, embedded on the
    maximal torus (q = exp(α e2), p_α = (0, λ_α, 0), p_η = (0, λ_η, 0); the flows agree to 1e-10,
    tests/test_indirect_roundhouse.py), a saddle of the 3-D problem by the direct method's second-order
    analysis. The planar Jacobi fields have no conjugate point before 4.81 > t1; the 3-D ones (with the
    out-of-plane variations) have one at 2.2805 < t1, and the indirect result is labelled failed."""
    from pathlib import Path

    import kickocp
    from kickocp.indirect.contact import pinned_bounds, with_tangential_arrival
    from kickocp.indirect.method import indirect_result, shooting_problem
    from kickocp.indirect.shooting import newton
    from kickocp.kicks import build_problem

    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["name"] = "indirect"
    planar = shared_solve(cfg)  # the shipped planar kick, shot
    la, lb, lpa, lpb = planar.summary["costate_initial"]
    T = planar.final_time
    rh = kickocp.load_config("configs/roundhouse_kick.toml")
    rh["method"]["name"] = "indirect"
    rh["target"]["hip_axis"], rh["target"]["hip_angle"] = [0.0, 1.0, 0.0], np.pi / 2
    rh = kickocp.resolve(rh)
    problem = build_problem(rh)
    lam0 = [0.0, la, 0.0, lb, 0.0, lpa, 0.0, lpb]
    pmp = pmp_system(problem)
    x0 = pmp.initial_state()
    conj = first_conjugate_time(pmp, x0, lam0, T).time
    assert conj is not None and 0 < conj < T
    doc = (Path(__file__).resolve().parents[1] / "docs" / "indirect.md").read_text()
    assert f"one at t = {conj:.6f} < t1 = {T:.6f}" in doc
    # the same extremal shot in the 3-D problem (knee tangential arrival, as in the planar kick)
    x1 = np.r_[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0, np.zeros(5)]
    contacts = [c for c in pinned_bounds(problem, x1) if c.name == "knee_angle"]
    shooting = shooting_problem(rh, pmp_system(with_tangential_arrival(problem, contacts)), x1)
    report = newton(shooting, shooting.layout.pack(lam0, T), 1e-11, 5)
    assert report.converged and report.iterations <= 1
    r = indirect_result(rh, problem, shooting, report, contacts, None, float("nan"), 0.0, 0.0, 0.0)
    assert r.summary["cost"] == pytest.approx(planar.cost, rel=1e-10)
    assert r.status == "failed" and r.summary["message"] == (
        f"conjugate point at t = {conj:.6g} inside (0, t1): the extremal is not a local minimum")
    assert f'"conjugate point at t = {conj:.6g} inside\n(0, t1)' in doc
    assert f"planar cost {planar.cost:.10f}" in doc and "no conjugate\npoint before 4.813582" in doc


@pytest.mark.slow
def test_the_saddle_conjugate_time_by_finite_differences_of_the_flow(shared_solve):
    """The sign change of D that the variational equations find at 2.280522 is there too with the
    Jacobi fields replaced by central differences of the flow itself (CVODES Adams at 1e-12: another
    integrator, and no variational equations): D(2.26) and D(2.30), which bracket it, differ in sign."""
    import kickocp
    from kickocp.indirect.conjugate import JacobiDeterminant, JacobiFields
    from kickocp.indirect.shooting import extremal_flow
    from kickocp.kicks import build_problem

    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["name"] = "indirect"
    planar = shared_solve(cfg)  # the shipped planar kick, shot
    la, lb, lpa, lpb = planar.summary["costate_initial"]
    rh = kickocp.load_config("configs/roundhouse_kick.toml")
    rh["target"]["hip_axis"], rh["target"]["hip_angle"] = [0.0, 1.0, 0.0], np.pi / 2
    pmp = pmp_system(build_problem(kickocp.resolve(rh)))
    x0, lam0 = pmp.initial_state(), np.array([0.0, la, 0.0, lb, 0.0, lpa, 0.0, lpb])
    fields = JacobiFields(pmp)
    det = JacobiDeterminant(fields, fields.start(x0, lam0), fixed_final_time=False)
    flow = extremal_flow(pmp, "cvodes", tol=1e-12)
    eps = 1e-5

    def D(t):
        y = flow.end(np.r_[x0, lam0], t)[0]
        cols = [(flow.end(np.r_[x0, lam0 + eps * e], t)[0] - flow.end(np.r_[x0, lam0 - eps * e], t)[0]) / (2 * eps)
                for e in np.eye(8)]
        return det(np.r_[y, np.column_stack(cols).ravel(order="F")])

    conj = first_conjugate_time(pmp, x0, lam0, planar.final_time).time
    assert 2.26 < conj < 2.30
    assert np.sign(D(2.26)) == -np.sign(D(2.30)) != 0


def test_the_determinant_along_a_grid_is_the_pointwise_one():
    """``JacobiDeterminant.along`` (every grid point at once: mapped CasADi calls, stacked products)
    against the determinant written out point by point here, on the roundhouse's 8 fields (a rotor
    block: the tangent map is not the identity) for both tests."""
    import kickocp
    from kickocp.indirect.conjugate import JacobiDeterminant, JacobiFields
    from kickocp.kicks import build_problem

    cfg = kickocp.load_config("configs/roundhouse_kick.toml")
    cfg["method"]["name"] = "indirect"
    pmp = pmp_system(build_problem(kickocp.resolve(cfg)))
    fields, rng = JacobiFields(pmp), np.random.default_rng(3)
    v0 = fields.start(pmp.initial_state(), 0.3 * rng.normal(size=pmp.nl))
    vs = fields.grid(v0, 0.6, 40)[1:]
    for fixed in (False, True):
        det = JacobiDeterminant(fields, v0, fixed)

        def at(v):
            y, Y = fields.split(v)
            T = np.asarray(fields.tangent(y[:pmp.nx]))
            cols = T @ Y[:pmp.nx] @ det.B
            if not fixed:
                cols = np.column_stack([cols, T @ np.asarray(pmp.flow(y)).ravel()[:pmp.nx]])
            return np.linalg.det(cols / np.linalg.norm(cols, axis=0))

        pointwise = np.array([at(v) for v in vs])
        assert np.all(pointwise != 0.0)
        np.testing.assert_allclose(det.along(vs), pointwise, rtol=1e-12, atol=0)


def test_the_jacobi_step_of_a_rebuilt_flow_is_the_one_built_before_and_steps_alike(monkeypatch):
    """A second JacobiFields of the same extremal flow (built again from the config, as a re-check
    of a solved extremal does) takes the step built for the first (kickocp.indirect.conjugate keeps
    them by the flow's serialized expression) and steps exactly as a step built afresh; another flow
    gets its own."""
    import kickocp
    from kickocp.indirect import conjugate
    from kickocp.kicks import build_problem

    monkeypatch.setattr(conjugate, "_STEPS", {})
    monkeypatch.setattr(conjugate, "_ACCUMULATED", {})
    cfg = kickocp.resolve(kickocp.load_config("configs/planar_front_kick.toml"))
    first = conjugate.JacobiFields(pmp_system(build_problem(cfg)))
    again = conjugate.JacobiFields(pmp_system(build_problem(cfg)))
    assert again.step is first.step and len(conjugate._STEPS) == 1
    v0 = again.start(again.pmp.initial_state(), [0.3, -0.2, 0.1, 0.4])
    shared = again.grid(v0, 1.2, 50)
    assert (first._key, 50) in conjugate._ACCUMULATED
    monkeypatch.setattr(conjugate, "_STEPS", {})
    monkeypatch.setattr(conjugate, "_ACCUMULATED", {})
    fresh = conjugate.JacobiFields(pmp_system(build_problem(cfg)))
    assert fresh.step is not first.step
    np.testing.assert_array_equal(fresh.grid(v0, 1.2, 50), shared)  # bit for bit
    other = kickocp.resolve(kickocp.apply_override(kickocp.load_config("configs/planar_front_kick.toml"), "model.m2=1.3"))
    assert conjugate.JacobiFields(pmp_system(build_problem(other))).step is not fresh.step
