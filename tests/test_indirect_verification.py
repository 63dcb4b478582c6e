"""The indirect method's status is decided by checks on the returned extremal (verification.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kickocp
from kickocp.indirect.verification import THRESHOLDS
from shared_solves import shared_solve

ROOT = Path(__file__).resolve().parents[1]


def test_newton_converged_on_a_coarse_integrator_is_not_solved(tmp_path):
    """With 10 GBS steps Newton converges on its own map (max |F| < 1e-11), but that map is off by
    the integrator's error: the independent integration sees 2e-4. Exit 1, result kept, one line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-m", "kickocp", "solve", "--config", "configs/planar_front_kick.toml",
                          "--method", "indirect", "--set", "indirect.steps=10", "--out", str(tmp_path), "-q"],
                         cwd=ROOT, env=env, capture_output=True, text=True)
    assert run.returncode == 1, run.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "failed" and "\n" not in s["message"]
    assert s["message"].startswith("the shooting residual re-evaluated by an independent integration is")
    assert s["shooting_residual"] < 1e-11  # Newton's own test passed
    assert s["verification"]["verified_shooting_residual"] > 1e3 * THRESHOLDS["shooting_residual"]
    assert (tmp_path / "trajectory.npz").exists()


def test_a_verified_extremal_reports_its_checks(shared_solve):
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["name"] = "indirect"
    r = shared_solve(cfg)
    s = r.summary
    assert r.status == "solved" and s["message"] == "converged and verified"
    v = s["verification"]
    assert v["thresholds"] == THRESHOLDS
    assert v["verified_shooting_residual"] < 1e-11 and v["verified_boundary_residual"] < 1e-11
    assert s["max_hamiltonian"] < THRESHOLDS["max_hamiltonian"] and s["bound_violation"] <= THRESHOLDS["bound_violation"]
    assert s["conjugate_time"] is None and "free final time" in s["conjugate_test"]
    assert s["newton_tolerance"] == 1e-11  # the hard end's rounding floor is below the default tolerance
    from kickocp.report import summary_text

    assert "first conjugate time in (0, t1): none" in summary_text(r)


def test_a_conjugate_point_fails_the_extremal():
    """verify_extremal's last check, on the planar extremal with a fake conjugate time."""
    from kickocp.indirect.verification import verify_extremal

    sys.path.insert(0, str(ROOT / "scripts"))
    import indirect_trust

    cfg = indirect_trust.indirect_config("configs/planar_front_kick.toml", "hard")
    r = shared_solve(cfg)  # solve_indirect(cfg), once per test run
    assert r.summary["method"] == "indirect"
    shooting = indirect_trust.rebuilt_shooting(cfg, r)
    z = shooting.layout.pack(r.summary["costate_initial"], r.final_time)
    t, x = np.asarray(r["t"]), np.asarray(r["state"])
    reason, _ = verify_extremal(cfg, shooting.pmp.problem, shooting, z, t, x, np.asarray(r["control"]),
                                np.asarray(r["control_hamiltonian"]), None)
    assert reason is None
    reason, _ = verify_extremal(cfg, shooting.pmp.problem, shooting, z, t, x, np.asarray(r["control"]),
                                np.asarray(r["control_hamiltonian"]), 1.5)
    assert reason == "conjugate point at t = 1.5 inside (0, t1): the extremal is not a local minimum"
    reason, _ = verify_extremal(cfg, shooting.pmp.problem, shooting, z, t, x, np.asarray(r["control"]),
                                np.asarray(r["control_hamiltonian"]), None, conjugate_computed=False)
    assert reason.startswith("the Jacobi fields cannot be integrated")


def test_scaled_tolerance_is_the_rounding_floor_between_the_user_tolerance_and_the_cap():
    from kickocp.indirect.shooting import MAX_TOLERANCE, ROUNDING_SAFETY, scaled_tolerance

    u = np.finfo(float).eps
    z = np.array([0.5, -3.0, 2.0])
    assert scaled_tolerance(np.eye(3), z, 1e-11) == 1e-11  # floor 20 u · 1 · 3 = 1.3e-14 < tol
    J = np.array([[1e5, -2e4, 0.0], [0.0, 1.0, 0.0], [3.0, 0.0, 0.0]])  # ‖J‖∞ = 1.2e5 (row sums of |J|)
    assert scaled_tolerance(J, z, 1e-11) == pytest.approx(ROUNDING_SAFETY * u * 1.2e5 * 3.0, rel=1e-14)
    assert scaled_tolerance(J, z / 100, 1e-11) == pytest.approx(ROUNDING_SAFETY * u * 1.2e5, rel=1e-14)  # max(1, ‖z‖∞)
    assert scaled_tolerance(1e12 * J, z, 1e-11) == MAX_TOLERANCE == THRESHOLDS["shooting_residual"]
    assert scaled_tolerance(np.eye(3), z, 1e-6) == 1e-6  # a looser user tolerance is the user's
