"""The roundhouse kick solved end to end (slow): the issue's acceptance checks.

The final pose is checked from the SAVED trajectory with scipy's rotations, not from the solver's
own constraints; the planar restriction is checked against a separate planar solve.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kickocp import build_spec, load, resolve
from kickocp.cli import main
from kickocp.kicks import build_problem
from kickocp.methods import solve
from kickocp.starts import distinct_optima, multistart, perturbed, torus_guess
from shared_solves import offer

PLANAR_TARGET = {"hip_axis": [0.0, 1.0, 0.0], "hip_angle": np.pi / 2}


def _check_saved(out):
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "solved"
    assert summary["boundary_residual"] < 1e-8
    assert summary["max_defect"] < 1e-6
    assert summary["max_unit_norm_error"] < 1e-12
    result = load(out)
    names = list(result["state_names"])
    q = result["state"][-1, [names.index(n) for n in ("hip_qx", "hip_qy", "hip_qz", "hip_qw")]]
    R = Rotation.from_quat(q / np.linalg.norm(q))
    thigh, hinge = R.apply([0, 0, -1.0]), R.apply([0, 1.0, 0])
    assert abs(thigh[2]) < 1e-8  # thigh horizontal
    assert abs(abs(hinge[2]) - 1) < 1e-8  # knee hinge axis vertical
    # The saved knee and foot positions agree with the saved state.
    knee = result["knee_position"][-1]
    np.testing.assert_allclose(knee, thigh * summary["config"]["model"]["l1"], atol=1e-12)
    assert result["foot_position"].shape == (summary["N"] + 1, 3)
    return summary


@pytest.mark.slow
@pytest.mark.parametrize("method", ["collocation", "ms"])
def test_roundhouse_config_solves_on_the_group(tmp_path, method):
    out = tmp_path / method
    code = main(["solve", "--config", "configs/roundhouse_kick.toml", "--method", method, "--out", str(out), "-q"])
    assert code == 0
    summary = _check_saved(out)
    offer(out)  # the shipped config's solve, for test_verify's and the certificate's tests (tests/shared_solves.py)
    # The config's coarse start (N = 15) leads both transcriptions to the cheaper optimum
    # (3.4276 collocation, 3.4290 ms; from the lift guess directly, ms reaches 4.1246).
    assert summary["coarse_start"]["N"] == 15 and summary["coarse_start"]["status"] == "solved"
    assert summary["cost"] < 3.43


@pytest.mark.slow
def test_a_changed_target_is_re_solved_without_a_rebuild_and_matches_a_fresh_solve():
    """The target (axis and angle) is an NLP parameter: the re-solve ends at the new target
    (checked on the end rotor against target_rotor of the changed config, not the solver's own
    residual) at the fresh solve's optimum."""
    from kickocp import DirectSolver
    from kickocp.kicks.roundhouse import target_rotor

    cfg = resolve({"problem": "roundhouse_kick", "method": {"N": 20}})
    solver = DirectSolver(cfg)
    assert solver.solve().solved
    for change in ({"hip_angle": 3.0}, {"hip_axis": np.array([0.0, 1.0, 2.0])}):  # numpy arrays are vectors too
        again = solver.solve(target=change)
        changed = resolve({**cfg, "target": {**again.config["target"]}})
        fresh = solve(changed)
        assert again.solved and fresh.solved and again.summary["build_time_s"] == 0.0
        assert abs(again.cost - fresh.cost) <= 1e-9 * fresh.cost
        end, goal = again["state"][-1, :4], target_rotor(changed)
        assert min(np.max(np.abs(end - goal)), np.max(np.abs(end + goal))) < 1e-8
        assert again.summary["boundary_residual"] < 1e-12
    assert again.config["target"]["hip_angle"] == 3.0  # the earlier change is kept


@pytest.mark.slow
def test_planar_restriction_in_the_nlp_and_the_cheaper_out_of_plane_kick():
    """Target a rotation by π/2 about e2 (the planar end pose): the embedded planar optimum is
    a critical point of the roundhouse NLP with the planar cost; a slightly perturbed start finds
    a cheaper kick that leaves the plane (the thesis's §2.3.1 hypothesis does not hold)."""
    # No saddle escape here: the embedded critical point itself is under test.
    cfg = resolve({"problem": "roundhouse_kick", "target": PLANAR_TARGET, "verify": {"max_escapes": 0}})
    guess, planar = torus_guess(build_spec(cfg))  # with this target, Eq. 3.1 is the plain embedding
    assert planar.solved
    embedded = solve(cfg, problem=build_problem(cfg), guess=guess)
    # The embedding is a critical point but not a minimum (below): Ipopt reaches it only to its
    # acceptable level (tol 1e-6 rather than 1e-10), which kickocp labels "failed". The KKT point
    # itself is checked here: feasible, accurate, and at the planar cost.
    assert embedded.summary["verification"]["checks"]["solver"]["value"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert embedded.summary["second_order"]["verdict"] == "saddle" and not embedded.solved
    assert embedded.summary["boundary_residual"] < 1e-8 and embedded.summary["max_defect"] < 1e-6
    assert abs(embedded.cost - planar.cost) <= 1e-6 * planar.cost
    assert np.max(np.abs(embedded["state"][:, [1, 3, 5, 7]])) < 1e-8  # it stayed in the plane

    off = solve(cfg, problem=build_problem(cfg), guess=perturbed(guess, np.random.default_rng(1), 0.1))
    assert off.solved and off.summary["boundary_residual"] < 1e-8
    assert off.cost < 0.95 * planar.cost  # measured: 3.79998 vs 4.02322 (5.5 % cheaper)
    assert np.max(np.abs(off["state"][:, [1, 3]])) > 0.5  # far out of the plane


@pytest.mark.slow
def test_planar_restriction_in_the_multiple_shooting_nlp():
    """The same embedding check for multiple shooting on the group (RKMK4 on SO(3) x SO(2)):
    restricted to the plane it is the planar RK4 multiple shooting, terminal knee-rate
    inequality included. The embedding is exact at any N: N = 30 (half the config's) keeps it cheap."""
    cfg = resolve({"problem": "roundhouse_kick", "target": PLANAR_TARGET, "method": {"name": "ms", "N": 30},
                   "verify": {"max_escapes": 0}})  # the embedded critical point itself, not escaped from
    guess, planar = torus_guess(build_spec(cfg))
    assert planar.solved and planar.summary["method"] == "ms"
    embedded = solve(cfg, problem=build_problem(cfg), guess=guess)
    assert "RKMK4" in embedded.summary["method_description"]  # the group-preserving transcription
    # As for collocation: a critical point that is not a minimum, reached to Ipopt's acceptable level.
    assert embedded.summary["verification"]["checks"]["solver"]["value"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert embedded.summary["second_order"]["verdict"] == "saddle" and not embedded.solved
    assert embedded.summary["boundary_residual"] < 1e-8 and embedded.summary["max_defect"] < 1e-6
    assert abs(embedded.cost - planar.cost) <= 1e-9 * planar.cost
    assert abs(embedded.final_time - planar.final_time) <= 1e-6
    assert np.max(np.abs(embedded["state"][:, [1, 3, 5, 7]])) < 1e-8  # it stayed in the plane
    # The terminal knee-rate inequality n(t1) >= 0 acts alike in both (active: n(t1) ~ 0).
    assert abs(embedded["velocities"][-1, -1] - planar["velocities"][-1, -1]) < 1e-7


@pytest.mark.slow
def test_multistart_lists_distinct_optima():
    cfg = resolve({"problem": "roundhouse_kick", "method": {"N": 30}})
    result = multistart(build_spec(cfg), 2)
    assert [s["start"] for s in result.summary["starts"]] == ["torus", "lift"]
    optima = result.summary["local_optima"]
    cheapest = min(o["cost"] for o in optima)
    # multistart keeps the first start (in start order) within 1e-9 of the cheapest: equal
    # optima reached from two starts differ in the last bits
    assert optima and abs(result.cost - cheapest) <= 1e-9 * cheapest
    assert {"cost", "final_time", "final_knee_rate", "starts"} <= set(optima[0])


def test_distinct_optima_groups_equal_costs():
    entries = [{"start": "a", "status": "solved", "cost": 2.0, "final_time": 1.0, "final_knee_rate": 3.0},
               {"start": "b", "status": "solved", "cost": 2.0 + 1e-9, "final_time": 1.0, "final_knee_rate": 3.0},
               {"start": "c", "status": "solved", "cost": 1.5, "final_time": 2.0, "final_knee_rate": 1.0},
               {"start": "d", "status": "failed", "cost": 0.1, "final_time": 2.0, "final_knee_rate": 1.0}]
    optima = distinct_optima(entries)
    assert [o["starts"] for o in optima] == [["c"], ["a", "b"]]
