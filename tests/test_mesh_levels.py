"""Converged solves (kickocp.mesh_levels): the error bar brackets a closed-form answer.

The minimum-time double integrator ẍ = u, |u| ≤ 1, from (x, v) = (1, 0) to rest at the origin:
t* = 2, u = -1 then +1, switching at t = 1 (Pontryagin, by hand). On meshes of odd N the switch
falls inside an interval, so every level's t1 is above 2 and the estimate has work to do.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from kickocp.config import resolve
from kickocp.mesh_levels import estimate, solve_converged, with_cross_check
from kickocp.problem import BoundarySet, Box, InitialGuess, OptimalControlProblem
from kickocp.direct import solve


def double_integrator() -> OptimalControlProblem:
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    names = ("x", "v")
    guess = InitialGuess(np.array([0.0, 1.0]), np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([0.0, 1.0]),
                         np.zeros((2, 1)), 2.5)
    return OptimalControlProblem(
        name="double_integrator", dynamics=ca.Function("f", [x, u], [ca.vertcat(x[1], u)]),
        running_cost=ca.Function("l", [x, u], [1]), terminal_cost=ca.Function("phi", [x], [0]),
        initial=BoundarySet.point([1.0, 0.0], names), terminal=BoundarySet.point([0.0, 0.0], names),
        state_names=names, control_names=("u",), final_time=Box([0.5], [5.0]),
        state_bounds=Box.unbounded(2), control_bounds=Box([-1.0], [1.0]), guess=guess)


CONFIG = {"method": {"N": 5, "controls": "intervals"}, "mesh": {"refine": True, "tolerance": 1e-3, "factor": 3, "max_N": 135}}


@pytest.fixture(scope="module")
def converged():
    cfg = resolve(CONFIG)
    problem = double_integrator()

    def first(c):  # a start strategy's record on the coarsest level (the athlete kicks' solve_athlete)
        result = solve(c, problem=problem)
        result.summary.update(STRATEGY)
        return result

    return solve_converged(cfg, first=first, problem=problem)


def test_the_second_order_certificate_runs_once_on_the_finest_level(converged, monkeypatch):
    from kickocp.verify import Certifier

    assert converged.summary["second_order"]["verdict"] == "strict local minimum"
    assert converged.summary["verification"]["checks"]["second_order"]["pass"]
    certified, certificate = [], Certifier.certificate

    def counted(self, solution, *args):
        certified.append(self.nlp.variables["state"].shape[1] - 1)  # the N it certified
        return certificate(self, solution, *args)

    monkeypatch.setattr(Certifier, "certificate", counted)
    # four levels (a tolerance the N = 45 level misses): the levels are not the answer until they
    # stop, so one certificate, the finest level's (each level from the third on had one)
    cfg = resolve({**CONFIG, "mesh": {**CONFIG["mesh"], "tolerance": 1e-4}})
    result = solve_converged(cfg, problem=double_integrator())
    assert [level["N"] for level in result.summary["discretisation_error"]["levels"]] == [5, 15, 45, 135]
    assert certified == [135] and result.summary["second_order"]["verdict"] == "strict local minimum"


def test_the_cross_check_starts_from_the_levels_primal_dual_point(converged):
    import casadi as ca

    from kickocp.mesh_levels import other_controls_start
    from kickocp.direct import DirectSolver

    cfg = resolve({**CONFIG, "method": {"N": 45, "controls": "points"}})
    solver = DirectSolver(cfg, None, double_integrator(), resolvable=True)
    start = other_controls_start(converged, solver)
    d = solver.nlp.problem_dict()
    f = ca.Function("fg", [d["x"], d["p"]], [d["f"], d["g"]])
    cost, g = (np.asarray(v).ravel() for v in f(start["x"], solver.data.p))
    # the same primal point: feasible in the points' NLP with the level's cost; every point of an
    # interval holds its control, whose bound multiplier the points share
    assert np.max(np.abs(g)) < 1e-8 and cost[0] == pytest.approx(converged.cost, abs=1e-9)
    u = solver.nlp.variables["control"].take(start["x"]).reshape(-1, 3)
    assert np.allclose(u, np.asarray(converged.arrays["variable:control"]).reshape(-1, 1))
    shared = solver.nlp.variables["control"].take(start["lam_x"]).reshape(-1, 3).sum(axis=1)
    assert np.allclose(shared, np.asarray(converged.arrays["bound_multiplier:control"]).ravel())
    assert np.array_equal(start["lam_g"], np.concatenate([np.ravel(converged.arrays[f"multiplier:{n}"], order="F")
                                                          for n in solver.nlp.constraints]))


STRATEGY = {"starts": [{"start": "a"}, {"start": "b"}], "best_start": "b", "local_optima": [{"starts": ["b"]}],
            "strategy_time_s": 0.5}


def test_the_coarsest_levels_start_strategy_is_in_the_converged_summary(converged):
    assert converged.summary["discretisation_error"]["levels"][-1]["N"] > 5  # a finer level's result
    assert {k: converged.summary[k] for k in STRATEGY} == STRATEGY


def test_error_bar_brackets_the_exact_minimum_time(converged):
    e = converged.summary["discretisation_error"]
    assert converged.solved and e["converged"]
    assert [level["N"] for level in e["levels"]][:3] == [5, 15, 45]
    # docs/direct.md's table (scripts/athlete_convergence.py --toy)
    assert [level["final_time"] for level in e["levels"]] == pytest.approx([2.041241, 2.004459, 2.000494], abs=1e-6)
    t1 = e["final_time"]
    assert t1["value"] > 2.0  # the switch inside an interval costs time: the bar has work to do
    assert abs(t1["value"] - 2.0) <= t1["error"]
    assert t1["relative"] <= 1e-3
    assert abs(e["cost"]["value"] - 2.0) <= e["cost"]["error"]  # the cost is t1
    # the cross-check (a control per collocation point on N = 45): nearer t* = 2 (a switch between
    # the points), on the same side here, so the difference alone would not bracket; twice it does
    # (its error, 5.2e-5 s, is within half the level's: docs/direct.md)
    cross = e["cross_check"]
    assert cross["controls"] == "points" and cross["N"] == 45 and cross["status"] == "solved"
    assert 2.0 < cross["final_time"] < t1["value"] and cross["final_time"] == pytest.approx(2.0000516, abs=1e-6)
    assert t1["cross_check_difference"] < t1["value"] - 2.0 < t1["error"] == pytest.approx(2 * t1["cross_check_difference"])
    assert t1["cross_check_difference"] == pytest.approx(t1["value"] - cross["final_time"])


def test_estimate_richardson_and_fallback():
    # values 1 + 1/N² on N = 1, 2, 4: observed order 2, the error of the last exactly 1/16
    r = estimate([2.0, 1.25, 1.0625], 2)
    assert r["observed_order"] == pytest.approx(2.0)
    assert r["error"] == pytest.approx(0.0625)
    # not shrinking (another optimum on the way): the last difference, no extrapolation
    r = estimate([1.0, 1.1, 1.3], 2)
    assert r["error"] == pytest.approx(0.2) and r["observed_order"] < 0 and "not in the asymptotic range" in r["method"]
    # an observed order of 3.3: capped at 2, the bar is |d2| / 3
    r = estimate([0.0, 1.0, 1.1], 2)
    assert r["error"] == pytest.approx(0.1 / 3) and r["observed_order"] == pytest.approx(3.32, abs=0.01)
    # a jump to another optimum claims order 10: not asymptotic, the last difference
    r = estimate([0.0, 1.0, 1.001], 2)
    assert r["error"] == pytest.approx(0.001) and "not in the asymptotic range" in r["method"]


def test_cross_check_widens_a_bar_it_exceeds_and_fails_without_a_value():
    errors = {"final_time": {"value": 1.0, "error": 1e-4, "relative": 1e-4, "method": "m"},
              "cost": {"value": 2.0, "error": 1e-2, "relative": 5e-3, "method": "m"}}
    out = with_cross_check(errors, {"controls": "points", "final_time": 1.003, "cost": 2.001})
    assert out["final_time"]["error"] == pytest.approx(6e-3) and out["final_time"]["relative"] == pytest.approx(6e-3)
    assert out["cost"]["error"] == 1e-2  # the level estimate was larger than twice the difference: kept
    assert "collocation points" in out["final_time"]["method"]
    failed = with_cross_check(errors, {"controls": "points", "status": "failed"})
    assert all(e["error"] == np.inf for e in failed.values())
    assert with_cross_check(errors, None) is errors


def test_summary_prints_the_error_bar(converged):
    from kickocp.report import discretisation_lines

    (line,) = discretisation_lines(converged.summary)
    assert "within mesh.tolerance 0.001, meshes N = 5, 15, 45" in line
    assert "t1 2.000494 ± 0.000885 s" in line  # twice the cross-check's difference, 4.42e-4 s


@pytest.mark.parametrize("changes, match", [({"mesh": {"factor": 7}}, "mesh.factor"), ({"mesh": {"tolerance": -1.0}}, "mesh.tolerance"),
                                            ({"mesh": {"max_N": 0}}, "mesh.max_N")])
def test_bad_mesh_keys_are_one_line(changes, match):
    from kickocp.config import ConfigError

    with pytest.raises(ConfigError, match=match):
        resolve(changes)


def test_multipliers_carried_to_a_finer_mesh_are_its_own():
    """Radau multipliers estimate the costate (docs in kickocp.mesh_levels.refined_multipliers):
    carried from N = 15 to 45 they are near those of the N = 45 solve from its own guess, and the
    warm solve from them reaches that solve's optimum."""
    from kickocp.mesh_levels import refined_guess, refined_multipliers
    from kickocp.direct import DirectSolver

    problem = double_integrator()
    level = {n: resolve({**CONFIG, "mesh": {"refine": False}, "method": {"N": n, "controls": "intervals"}}) for n in (15, 45)}
    coarse, fine = solve(level[15], problem=problem), solve(level[45], problem=problem)
    solver = DirectSolver(level[45], None, problem, resolvable=True, guess=refined_guess(coarse, 3, problem))
    carried = refined_multipliers(coarse, solver)
    for kind, blocks, prefix in (("lam_g", solver.nlp.constraints, "multiplier"), ("lam_x", solver.nlp.variables, "bound_multiplier")):
        for name, block in blocks.items():
            own = np.asarray(fine.arrays[f"{prefix}:{name}"])
            # the costate is continuous but for the switch's interval: within 10 % of the block's scale
            assert np.max(np.abs(block.take(carried[kind]) - own)) <= 0.1 * max(np.max(np.abs(own)), 1e-9), (kind, name)
    warm = solver.solve(start={"x": solver.data.x0, **carried})
    assert warm.solved and warm.final_time == pytest.approx(fine.final_time, abs=1e-8)


def test_a_finer_level_carries_the_cross_checked_bar_plus_the_change_since():
    """|e_k| <= |v_k - v_c| + |e_c|: the carried bar where it is the larger, the levels' own where not,
    no bar where the cross-checked level had none."""
    from kickocp.mesh_levels import carried_bars

    anchor = {"N": 160, "errors": {"cost": {"value": 2.0, "error": 4e-3}, "final_time": {"value": 1.0, "error": 1e-6},
                                   "toe": {"value": 3.0, "error": np.inf}}}
    errors = {"cost": {"value": 2.001, "error": 1e-4, "relative": 5e-5, "method": "m"},
              "final_time": {"value": 1.0000001, "error": 1e-5, "relative": 1e-5, "method": "m"},
              "toe": {"value": 3.0, "error": 1e-4, "relative": 3.3e-5, "method": "m"}}
    out = carried_bars(errors, anchor)
    assert out["cost"]["error"] == pytest.approx(1e-3 + 4e-3) and out["cost"]["carried_from_N"] == 160
    assert out["cost"]["relative"] == pytest.approx(5e-3 / 2.001) and "N = 160" in out["cost"]["method"]
    assert out["final_time"] is errors["final_time"]  # 1e-7 + 1e-6 is below the levels' own 1e-5
    assert out["toe"]["error"] == np.inf
    assert carried_bars(errors, None) is errors


def test_the_cross_check_of_a_level_refined_on_for_its_defect_is_carried():
    """A level whose bars are within the tolerance but whose node defect is not within the margin:
    the cross-check there, the finer level (refined for its defect alone) carries that bar and is
    not cross-checked again (the athlete front max_speed's N = 160 and 320)."""
    cfg = resolve({**CONFIG, "mesh": {**CONFIG["mesh"], "defect_margin": 1e-9}, "verify": {"second_order": False}})
    result = solve_converged(cfg, problem=double_integrator())
    e = result.summary["discretisation_error"]
    # N = 45 is within the tolerance but its defect is not within a margin of 1e-9: on to N = 135
    assert [level["N"] for level in e["levels"]] == [5, 15, 45, 135] and not e["converged"]
    assert [c["N"] for c in e["cross_checks"]] == [45]
    t1 = e["final_time"]
    assert t1["carried_from_N"] == 45
    t45, t135 = e["levels"][2]["final_time"], e["levels"][3]["final_time"]
    assert t1["error"] == pytest.approx(abs(t135 - t45) + 2 * (t45 - e["cross_checks"][0]["final_time"]), rel=1e-9)
    assert abs(t1["value"] - 2.0) <= t1["error"]  # the carried bar contains t* = 2
