"""A result called "solved" is a verified local minimum (issue 12, the direct method).

Checks made on the returned trajectory decide the status; the cost is that of the returned
variables; every result carries a second-order certificate; saddles are escaped.
"""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

import kickocp
from kickocp.config import load_config, with_values
from kickocp.nlp import NLP
from kickocp.report import summary_text
from kickocp.second_order import LagrangianDerivatives, certificate, dynamics_split, null_space
from kickocp.direct import DirectSolver
from shared_solves import shared_solve

PLANAR, ROUNDHOUSE = "configs/planar_front_kick.toml", "configs/roundhouse_kick.toml"
IN_PLANE = {"target": {"hip_axis": [0.0, 1.0, 0.0], "hip_angle": math.pi / 2}}
EMBEDDED_PLANAR_COST = 4.0232  # the planar optimum, a saddle of the roundhouse NLP for this target


def solved(path, **sections):
    """``kickocp.solve`` of the config at ``path`` with ``sections`` changed, once per test run."""
    return shared_solve(with_values(load_config(path), sections))


# --- item 1: verification decides the status -------------------------------------------------
@pytest.mark.slow  # Ipopt wanders about 20 s before it stops on this infeasible budget
def test_a_trajectory_that_does_not_follow_the_dynamics_is_failed():
    r = solved(PLANAR, bounds={"hip_torque": [-1.0, 1.0], "final_time": [0.1, 0.5]})
    assert r.status == "failed"
    assert r.summary["message"].startswith("verification failed: max defect")
    checks = r.summary["verification"]["checks"]
    assert not checks["max_defect"]["pass"] and checks["max_defect"]["value"] > 1.0
    assert checks["max_defect"]["threshold"] == 5e-4
    assert "\n" not in r.summary["message"]


@pytest.mark.slow
def test_thin_limbs_are_solved_only_on_a_mesh_that_follows_them():
    """Thin limbs spin the thigh fast: the N = 15 coarse start misses the dynamics (it was used,
    and its 1.2e-3 defect carried into a "solved" N = 60 result); now it is refused, and the N = 60
    solve from the guess follows the dynamics to 1.9e-4, below the default 5e-4."""
    r = solved(ROUNDHOUSE, model={"radius": 0.05})
    assert r.summary["coarse_start"]["status"] == "failed"
    v = r.summary["verification"]["checks"]["max_defect"]
    assert r.solved and v["pass"] and v["value"] < v["threshold"] == 5e-4
    tight = solved(ROUNDHOUSE, model={"radius": 0.05}, verify={"max_defect": 1e-4})
    assert tight.status == "failed" and tight.summary["message"].startswith("verification failed: max defect 0.000")


def test_the_thresholds_are_config_keys():
    tight = solved(PLANAR, verify={"max_defect": 1e-9})
    assert tight.status == "failed" and "max defect" in tight.summary["message"]


def test_verification_is_reported_for_a_solved_result():
    r = solved(PLANAR)
    v = r.summary["verification"]
    assert r.solved and v["passed"] and v["reason"] == ""
    for name in ("solver", "max_defect", "boundary_residual", "bounds", "constraints", "path_between_nodes", "second_order"):
        assert v["checks"][name]["pass"], name
    # the values are those of the returned arrays
    assert v["checks"]["max_defect"]["value"] == r.summary["max_defect"]
    assert np.max(r["state"][:, 1]) <= 0.0  # knee bound, honoured exactly by the returned nodes


def test_a_path_violated_between_the_nodes_is_caught():
    """hip_rate >= 0 holds at the nodes; between them the motion of a coarse mesh dips below."""
    r = solved("configs/planar_front_kick_region.toml", method={"N": 15})
    between = r.summary["verification"]["checks"]["path_between_nodes"]
    assert between["value"] > 1e-3  # the nodes satisfy it to Ipopt's tolerance, the motion does not
    assert r.summary["verification"]["checks"]["constraints"]["value"] < 1e-7
    tight = solved("configs/planar_front_kick_region.toml", method={"N": 15}, verify={"path_tol": 1e-4})
    assert tight.status == "failed" and "path violation between nodes" in tight.summary["message"]


def test_cli_exit_code_1_with_the_reason(tmp_path, capsys):
    from kickocp.cli import main

    code = main(["solve", "--config", PLANAR, "--set", "verify.max_defect=1e-12", "--out", str(tmp_path / "r"), "-q"])
    assert code == 1
    saved = kickocp.load(tmp_path / "r")
    assert saved.status == "failed" and saved.summary["verification"]["checks"]["max_defect"]["pass"] is False


@pytest.mark.slow  # two roundhouse solves
def test_the_coarse_start_is_verified_against_its_own_defect_threshold():
    r = solved(ROUNDHOUSE)  # its N = 15 start misses the dynamics by 3.3e-4: below start_max_defect
    assert r.solved and r.summary["coarse_start"]["status"] == "solved"
    tight = solved(ROUNDHOUSE, verify={"start_max_defect": 1e-5})
    assert tight.summary["coarse_start"]["status"] == "failed"  # not used: the fine mesh starts from the guess
    assert tight.solved and tight.cost == pytest.approx(r.cost, rel=1e-8)


# --- item 2: the cost of what is returned -----------------------------------------------------
@pytest.mark.parametrize("path, sections, quoted", [  # the costs docs/direct.md quotes
    pytest.param(ROUNDHOUSE, {"target": {"hip_angle": 0.0}}, "0.100000001", marks=pytest.mark.slow),
    (PLANAR, {"bounds": {"final_time": [0.05, 0.1]}}, "11813.52478"),
])
def test_the_cost_is_at_least_t1(path, sections, quoted):
    r = solved(path, **sections)
    assert r.cost >= r.final_time  # the integrand 1 + a/2 |gamma|^2 + b/2 mu^2 is at least 1
    assert f"{r.cost:.{len(quoted.replace('.', '').lstrip('0'))}g}" == quoted
    lo, hi = r.config["bounds"]["final_time"]
    assert lo <= r.final_time <= hi
    assert "ipopt_objective" in r.summary


def test_the_cost_is_re_evaluated_from_the_returned_variables():
    """The reported cost against an independent quadrature of the returned trajectory: the
    Radau weights on each interval's collocation points (B of the collocation scheme)."""
    r = solved(PLANAR, bounds={"final_time": [0.05, 0.1]})
    c = r.config["cost"]
    tau = np.array(ca.collocation_points(3, "radau"))
    weights = [np.polyint(np.poly1d(np.poly(np.delete(tau, j))) / np.prod(tau[j] - np.delete(tau, j)))(1.0) for j in range(3)]
    u = r["control"].reshape(60, 3, 2)
    integrand = 1 + c["a"] / 2 * u[..., 0] ** 2 + c["b"] / 2 * u[..., 1] ** 2
    h = r.final_time / 60
    assert r.cost == pytest.approx(float(np.sum(integrand @ np.array(weights)) * h), rel=1e-12)


# --- item 3: the second-order certificate -----------------------------------------------------
def _small_nlp():
    """min f = x z - y^2 + y^4/2 - w^2  s.t.  x - z = 0,  w <= 1.

    Stationary points with w = 1 (the bound active, multiplier 2 = -df/dw) and x = z = 0:
    y = 0 and y = ±1 (df/dy = -2y + 2y^3). The tangent space of x - z = 0 and w = 1 is spanned by
    (1, 0, 1, 0)/sqrt 2 and (0, 1, 0, 0); the Hessian there has x z -> 1 on the first direction
    and -2 + 6 y^2 on the second. So y = 0 is a saddle (eigenvalues -2 and 1, one negative
    direction) and y = ±1 a strict local minimum (eigenvalues 1 and 4, the smallest 1). The
    full Hessian is indefinite at both (x z has eigenvalues ±1, -w^2 gives -2): only the
    reduction to the tangent space tells them apart. With y^4 alone (f = x z + y^4 - w^2) the
    point y = 0 is degenerate: eigenvalue 0 along y.
    """
    nlp = NLP()
    v = nlp.variable("v", 4, 1, lower=[-np.inf, -np.inf, -np.inf, -np.inf], upper=[np.inf, np.inf, np.inf, 1.0])
    x, y, z, w = v[0], v[1], v[2], v[3]
    nlp.parameter("problem", [0.0])
    nlp.constrain("link", x - z)
    return nlp, (x, y, z, w)


@pytest.mark.parametrize("y, quartic, verdict, smallest, negative", [
    (0.0, 0.5, "saddle", -2.0, 1), (1.0, 0.5, "strict local minimum", 1.0, 0), (-1.0, 0.5, "strict local minimum", 1.0, 0),
    (0.0, 1.0, "degenerate", 0.0, 0),
])
def test_a_small_nlp_with_known_answers(y, quartic, verdict, smallest, negative):
    nlp, (xs, ys, zs, ws) = _small_nlp()
    nlp.minimize(xs * zs - (ys**2 if quartic == 0.5 else 0) + quartic * ys**4 - ws**2)
    point = np.array([0.0, y, 0.0, 1.0])
    cert = certificate(LagrangianDerivatives(nlp), point, [0.0], np.zeros(1), np.array([0, 0, 0, 2.0]), nlp.bounds())
    assert cert.verdict == verdict
    assert cert.min_eigenvalue == pytest.approx(smallest, abs=1e-12)
    assert cert.negative_directions == negative
    assert cert.active_bounds == 1 and cert.tangent_dimension == 2
    if verdict == "saddle":  # the escape direction: along y, within the tangent space
        assert abs(abs(cert.direction[1]) - 1) < 1e-12


def test_the_planar_optimum_is_a_strict_local_minimum():
    so = solved(PLANAR).summary["second_order"]
    assert so["verdict"] == "strict local minimum" and so["negative_directions"] == 0
    assert so["min_eigenvalue"] > 1e3 * so["tolerance"]


@pytest.mark.parametrize("method", ["collocation", "ms"])
def test_the_reduced_hessian_agrees_with_scipy(method):
    """The eliminated (LU) basis against scipy's SVD null space of the whole active Jacobian."""
    from scipy.linalg import eigh, null_space as scipy_null_space

    cfg = with_values(load_config(PLANAR), {"method": {"name": method, "N": 20}})
    s = DirectSolver(cfg, resolvable=False)
    s.solve()
    sol, b = s.solution, s.data.bounds()
    d = LagrangianDerivatives(s.nlp)
    dep, det = dynamics_split(s.nlp)
    cert = certificate(d, sol.x, s.data.p, sol.lam_g, sol.lam_x, b, dependent=dep, determining=det)
    dense = certificate(d, sol.x, s.data.p, sol.lam_g, sol.lam_x, b)
    g, J = d._jac(sol.x, s.data.p)
    g, J = np.asarray(g).ravel(), np.asarray(ca.densify(J))
    H = d.hessian(sol.x, s.data.p, sol.lam_g)
    active = (b["lbg"] == b["ubg"]) | ((np.minimum(g - b["lbg"], b["ubg"] - g) < 1e-6) & (np.abs(sol.lam_g) > 1e-6))
    at_bound = np.minimum(sol.x - b["lbx"], b["ubx"] - sol.x) < 1e-6
    A = np.vstack([J[active], np.eye(len(sol.x))[at_bound & (np.abs(sol.lam_x) > 1e-6)]])
    Z = scipy_null_space(A)
    reference = eigh(Z.T @ H @ Z, eigvals_only=True)
    assert cert.tangent_dimension == dense.tangent_dimension == Z.shape[1]
    assert cert.min_eigenvalue == pytest.approx(reference[0], rel=1e-7)
    assert dense.min_eigenvalue == pytest.approx(reference[0], rel=1e-7)


def test_null_space_of_a_rank_deficient_matrix():
    A = np.array([[1.0, 0, 0], [2.0, 0, 0]])
    Z, licq = null_space(A, 3)
    assert not licq and Z.shape == (3, 2) and np.allclose(A @ Z, 0) and np.allclose(Z.T @ Z, np.eye(2))


# --- item 4: the embedded planar kick is a saddle, and escaped -----------------------------
@pytest.mark.slow
def test_the_embedded_planar_kick_is_a_saddle():
    r = solved(ROUNDHOUSE, **IN_PLANE, verify={"max_escapes": 0})
    so = r.summary["second_order"]
    assert r.cost == pytest.approx(EMBEDDED_PLANAR_COST, abs=1e-4)
    assert so["verdict"] == "saddle" and so["negative_directions"] >= 1 and so["min_eigenvalue"] < 0
    assert r.status == "failed"
    assert "escaped_saddles" not in r.summary


@pytest.mark.slow
def test_the_saddle_escape_reaches_the_3d_kick():
    r = solved(ROUNDHOUSE, **IN_PLANE)
    assert r.solved
    assert r.cost < EMBEDDED_PLANAR_COST - 0.1  # a 3-D kick, about 3.80
    assert r.summary["second_order"]["verdict"] == "strict local minimum"
    (saddle,) = r.summary["escaped_saddles"]
    assert saddle["cost"] == pytest.approx(EMBEDDED_PLANAR_COST, abs=1e-4)
    assert saddle["min_eigenvalue"] < 0 and saddle["reached_cost"] == r.cost
    assert "escaped a saddle at cost 4.02322" in summary_text(r)
    # off the plane: the hip rotor leaves the (w, y) plane of rotations about the hinge axis e2
    q = r["state"][:, :4]
    assert np.max(np.abs(q[:, [1, 3]])) > 0.05


# --- --starts: a knee rate on its bound is listed as on it ------------------------------------
def test_a_knee_rate_on_its_bound_is_listed_on_it():
    from kickocp.config import resolve
    from kickocp.result import Result
    from kickocp.starts import distinct_optima, knee_rate_at_bound

    cfg = resolve({"problem": "roundhouse_kick"})
    assert knee_rate_at_bound(cfg, -9.97e-9) and knee_rate_at_bound(cfg, 0.0)
    assert not knee_rate_at_bound(cfg, -1e-6) and not knee_rate_at_bound(cfg, 0.76)
    entries = [{"start": "torus", "status": "solved", "cost": 4.0232, "final_time": 2.42, "final_knee_rate": -9.97e-9,
                "knee_rate_at_bound": True},
               {"start": "lift", "status": "failed", "cost": 3.0, "final_time": 2.0, "final_knee_rate": 0.5}]
    s = {"problem": "roundhouse_kick", "method_description": "m", "status": "solved", "message": "", "cost": 4.0232,
         "final_time": 2.42, "boundary_residual": 0.0, "max_defect": 0.0, "iterations": 1, "build_time_s": 0.0,
         "solve_time_s": 0.0, "starts": entries, "best_start": "torus", "local_optima": distinct_optima(entries)}
    text = summary_text(Result(s))
    assert "-9.97e-09" not in text and "2.42  0*  from torus" in text
    assert "lift" not in text.split("distinct optima")[1]  # a failed start is not an optimum


# --- the numbers docs/direct.md quotes ------------------------------------------------------
def _doc_rows():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "direct.md").read_text()
    start = text.index('## What "solved" guarantees')
    rows = [line for line in text[start:].splitlines() if line.startswith("| planar_front_kick") or line.startswith("| roundhouse_kick")]
    return [[cell.strip() for cell in line.strip("|").split("|")] for line in rows]


@pytest.mark.parametrize("config, method", [
    ("planar_front_kick", "collocation"), ("planar_front_kick_region", "ms"), ("planar_front_kick_thesis", "collocation"),
    pytest.param("planar_front_kick", "ms", marks=pytest.mark.slow),
    pytest.param("planar_front_kick_region", "collocation", marks=pytest.mark.slow),
    pytest.param("planar_front_kick_thesis", "ms", marks=pytest.mark.slow),
    pytest.param("roundhouse_kick", "collocation", marks=pytest.mark.slow),
    pytest.param("roundhouse_kick", "ms", marks=pytest.mark.slow),
])
def test_the_quoted_verification_table(config, method):
    (row,) = [r for r in _doc_rows() if r[0] == config and r[1] == method]
    r = solved(f"configs/{config}.toml", method={"name": method})
    assert row[2] == r.status
    assert row[3] == f"{r.summary['max_defect']:.2e}"
    assert row[7] == f"{r.summary['verification']['checks']['path_between_nodes']['value']:.1e}"
    assert row[8] == r.summary["second_order"]["verdict"]
    assert row[9] == f"{r.summary['second_order']['min_eigenvalue']:.4g}"
    assert int(row[10]) == r.summary["second_order"]["tangent_dimension"]


def test_every_quoted_config_is_a_strict_local_minimum():
    rows = _doc_rows()
    assert len(rows) == 8 and all(r[2] == "solved" and r[8] == "strict local minimum" for r in rows)


def test_the_cost_and_constraint_checks_follow_the_variables_and_parameters():
    """Cost and constraint checks share one evaluation of the NLP per point (kickocp.verify):
    at a new point, or at new parameters, both are evaluated again, never taken from the last."""
    solver = DirectSolver(with_values(load_config(PLANAR), {"method": {"N": 12}, "verify": {"max_defect": 1.0}}))
    solver.solve()
    verifier = solver._certifier.verifier
    x, p = solver.solution.x, solver.data.p
    d = solver.nlp.problem_dict()
    fg = ca.Function("fg", [d["x"], d["p"]], [d["f"], d["g"]])
    b = solver.nlp.bounds()
    inequality = b["lbg"] < b["ubg"]
    for x_k, p_k in ((x, p), (x * 1.01, p), (x * 1.01, p * 1.5), (x, p)):
        f, g = (np.asarray(v).ravel() for v in fg(x_k, p_k))
        assert verifier.cost(x_k, p_k) == float(f[0])
        g = g[inequality]
        lo, hi = b["lbg"][inequality], b["ubg"][inequality]
        with np.errstate(invalid="ignore"):  # the infinite bounds, masked
            worst = np.max(np.maximum(np.where(np.isfinite(lo), (lo - g) / np.maximum(1, np.abs(lo)), 0),
                                      np.where(np.isfinite(hi), (g - hi) / np.maximum(1, np.abs(hi)), 0)))
        assert verifier.constraint_violation(x_k, p_k) == max(0.0, float(worst))


def test_the_defect_and_between_node_checks_read_one_integration_of_the_returned_motion():
    """The verifier integrates the motion from every node once (CVODES at the sample points) and
    both checks read it: its ends against kickocp.direct.max_defect's own CVODES run, its inner
    points against scipy's integration of the same dynamics and control polynomials; a moved
    trajectory is integrated again, never read from the last."""
    from scipy.integrate import solve_ivp

    from kickocp.direct import max_defect
    from kickocp.verify import GRID

    solver = DirectSolver(with_values(load_config(PLANAR), {"method": {"N": 12}, "verify": {"max_defect": 1.0}}))
    result = solver.solve()
    verifier, problem = solver.certifier.verifier, solver.problem
    traj = solver.transcription.trajectory(solver.solution)
    assert result.summary["max_defect"] == verifier.max_defect(traj)
    assert verifier.max_defect(traj) == pytest.approx(max_defect(problem, solver.transcription, traj), abs=1e-10)
    states, controls = verifier.motion(traj)
    basis, h = solver.transcription.control_basis(), traj.final_time / solver.transcription.N
    for k in (0, 5, 11):
        U = np.asarray(traj.interval_controls[k], float)

        def rate(s, x):
            return h * np.asarray(problem.dynamics(x, U @ np.asarray(basis(s)).ravel())).ravel()

        ivp = solve_ivp(rate, (0.0, 1.0), traj.state[k], t_eval=GRID, rtol=1e-12, atol=1e-12, method="DOP853")
        assert np.max(np.abs(ivp.y.T - states[k])) < 1e-9
        assert np.allclose(controls[k], [U @ np.asarray(basis(s)).ravel() for s in GRID], rtol=0, atol=1e-14)
    moved = dataclasses.replace(traj, state=traj.state + 1e-3)
    assert not np.array_equal(verifier.motion(moved)[0], states)
    assert verifier.max_defect(moved) != verifier.max_defect(traj)


def test_the_certify_stage_fails_a_solved_result_on_a_failed_check_only():
    """kickocp.verify.certify, the stage the direct and the indirect methods both hand their
    results to: the solver's word is necessary (a failed result stays as it is), a failed check
    fails a solved one with the method's message, passing checks change nothing."""
    from kickocp.result import Result
    from kickocp.verify import Check, certify

    def result(status):
        return Result({"status": status, "message": "solver said"})

    checks = [Check("a", True), Check("b", False, "b too large"), Check("c", False, "c too small")]
    first, joined = (lambda failed: failed[0].reason), (lambda failed: "; ".join(c.reason for c in failed))
    assert certify(result("solved"), checks, first).summary == {"status": "failed", "message": "b too large"}
    assert certify(result("solved"), checks, joined).summary["message"] == "b too large; c too small"
    assert certify(result("failed"), checks, first).summary == {"status": "failed", "message": "solver said"}
    assert certify(result("solved"), checks[:1], first).summary == {"status": "solved", "message": "solver said"}
