"""`kickocp solve --method indirect` and `--init RESULT_DIR` from the command line."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def kickocp(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "kickocp", *args], cwd=ROOT, env=env, capture_output=True, text=True)


@pytest.fixture(scope="module")
def direct_dir(tmp_path_factory, shared_solve):
    """A saved direct solve of the shipped planar kick (the run's shared one, as `kickocp solve
    --config configs/planar_front_kick.toml` writes it), for ``--init``."""
    import kickocp

    result = shared_solve(kickocp.load_config(ROOT / "configs" / "planar_front_kick.toml"))
    assert result.solved and result.summary["method"] == "collocation"
    return result.save(tmp_path_factory.mktemp("direct"))


@pytest.mark.slow
def test_indirect_from_the_command_line(tmp_path):
    run = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", "indirect", "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr
    assert "SOLVED" in run.stdout and "shooting residual" in run.stdout
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ("shooting_residual", "max_hamiltonian", "costate_initial", "newton_iterations", "direct_cost",
                "status", "cost", "final_time", "boundary_residual"):
        assert key in s
    assert s["method"] == "indirect" and s["status"] == "solved"
    assert (tmp_path / "trajectory.npz").is_file()


@pytest.mark.slow  # 4 CPU-s, of the quick tier's most expensive
def test_indirect_from_a_saved_direct_result(direct_dir, tmp_path):
    run = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", "indirect",
                  "--init", str(direct_dir), "--out", str(tmp_path), "-q")
    assert run.returncode == 0, run.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "solved" and s["shooting_residual"] < 1e-10 and s["newton_iterations"] <= 15
    # The saved direct solution's cost is the one before tangential arrival at the knee.
    direct = json.loads((direct_dir / "summary.json").read_text())
    assert s["direct_cost_without_contact"] == pytest.approx(direct["cost"], rel=1e-12)
    # And an indirect result can seed the indirect method again.
    again = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", "indirect",
                    "--init", str(tmp_path), "--out", str(tmp_path / "again"), "-q")
    assert again.returncode == 0, again.stderr
    s2 = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert s2["newton_iterations"] <= 1 and s2["cost"] == pytest.approx(s["cost"], rel=1e-12)


def test_constrained_arcs_are_refused_in_one_line(tmp_path):
    """Path constraints are refused before any solve (the region config's e >= 0 holds on an arc)."""
    run = kickocp("solve", "--config", "configs/planar_front_kick_region.toml", "--method", "indirect",
                  "--out", str(tmp_path / "out"), "-q")
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "path constraints (hip_rate)" in lines[0] and "use a direct method" in lines[0]
    assert not (tmp_path / "out").exists()


def test_interior_activity_of_a_state_bound_is_refused_in_one_line(tmp_path):
    """A bound touched inside (0, t1) (here the knee's, at t = 2.8) is refused after the direct solve."""
    run = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", "indirect",
                  "--set", "bounds.hip_angle=[-inf,1.5707963267948966]", "--out", str(tmp_path), "-q")
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "active inside (0, t1)" in lines[0]


def test_bad_indirect_config_key_is_one_line(tmp_path):
    run = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", "indirect",
                  "--set", "indirect.nodes=0", "--out", str(tmp_path))
    assert run.returncode == 2 and "indirect.nodes" in run.stderr and len(run.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_shooting_that_does_not_converge_is_kept_and_labelled_failed(direct_dir, tmp_path):
    run = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", "indirect", "--init", str(direct_dir),
                  "--set", "indirect.max_newton=1", "--set", "indirect.tolerance=1e-30", "--out", str(tmp_path), "-q")
    assert run.returncode == 1
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "failed" and "no convergence in 1 Newton steps" in s["message"]
    assert s["newton_iterations"] == 1 and np.isfinite(s["shooting_residual"])


@pytest.mark.slow
@pytest.mark.parametrize("failed_method", ["collocation", "indirect"])
def test_indirect_from_a_failed_result_solves_directly_from_it_first(tmp_path, failed_method):
    """A failed direct iterate, or an indirect result that failed in its direct stage, is a start
    for the direct solve, not a warm start for the shooting: the config's own direct solve runs
    (it was reported as "the direct warm-start solve failed" without one, or crashed on the
    missing costate_initial)."""
    failed = tmp_path / "failed"
    run = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", failed_method, "--N", "20",
                  "--set", "solver.max_iter=2", "--out", str(failed), "-q")
    assert run.returncode == 1 and json.loads((failed / "summary.json").read_text())["status"] == "failed", run.stderr
    run = kickocp("solve", "--config", "configs/planar_front_kick.toml", "--method", "indirect", "--N", "20",
                  "--init", str(failed), "--out", str(tmp_path / "r"), "-q")
    assert run.returncode == 0, run.stderr
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["status"] == "solved" and s["shooting_residual"] < 1e-10
