"""The direct method in stages: structure built once, data updated, certify a stage of its own.

A re-solve changes ``DirectSolver.data`` (kickocp.nlp.NLPData) and nothing of
``DirectSolver.structure`` (kickocp.nlp_structure.NLPStructure); the checks here compare such a
data update with a solver built afresh for the changed config (independent of the update path).
"""

import dataclasses

import numpy as np
import pytest

import kickocp
from kickocp.config import load_config, with_values

PLANAR = "configs/planar_front_kick.toml"


def _same_solution(a, b):
    """Bit for bit: the same NLP from the same data gives the same iterates."""
    return np.array_equal(a.x, b.x) and np.array_equal(a.lam_g, b.lam_g) and a.stats["iter_count"] == b.stats["iter_count"]


def test_a_bound_change_is_data_and_a_cold_resolve_equals_a_fresh_build():
    cfg = with_values(load_config(PLANAR), {"method": {"N": 12}, "verify": {"max_defect": 1.0}})
    solver = kickocp.DirectSolver(cfg)
    structure, problem = solver.structure, solver.problem
    solver.solve()
    solver.solve(cost={"a": 1.1})  # a weight changed first: the bound change keeps it
    changed = {"cost": {"a": 1.1}, "bounds": {"final_time": [0.1, 2.3]}}
    again = solver.solve(warm=False, bounds=changed["bounds"])
    assert solver.structure is structure and solver.structure.nlp is structure.nlp
    # the problem the solver had is not patched: the update is a new problem, not a mutation
    assert problem.final_time.upper[0] == cfg["bounds"]["final_time"][1]
    assert solver.problem.final_time.upper[0] == 2.3 and solver.data.ubx[solver.nlp.variables["final_time"].index][0] == 2.3
    fresh = kickocp.DirectSolver(with_values(cfg, changed), resolvable=False)
    fresh_result = fresh.solve()
    assert _same_solution(solver.solution, fresh.solution) and again.cost == fresh_result.cost
    assert abs(again.final_time - 2.3) < 1e-8 and again.solved


def test_the_athlete_time_budget_is_data_not_a_rebuild():
    """kick.final_time (the athlete kicks' bounds on t1, not a [bounds] key) moves only bounds and
    the guess: a data update on the same structure, equal to a fresh build of the changed config."""
    cfg = with_values(load_config("configs/athlete_front_kick.toml"), {"method": {"N": 10}, "verify": {"max_defect": 1.0}})
    solver = kickocp.DirectSolver(cfg)
    structure = solver.structure
    lo, hi = cfg["kick"]["final_time"]
    changed = {"kick": {"final_time": [lo, 0.9 * hi]}}
    solver.update(**changed)
    assert solver.structure is structure and solver.config["kick"]["final_time"] == [lo, 0.9 * hi]
    solver.solve(warm=False)
    fresh = kickocp.DirectSolver(with_values(cfg, changed), resolvable=False)
    fresh.solve()
    assert np.array_equal(solver.data.x0, fresh.data.x0)  # the guess follows the budget, as a fresh build's
    assert _same_solution(solver.solution, fresh.solution)


def test_a_change_of_the_problems_functions_needs_a_new_solver_and_changes_nothing():
    cfg = with_values(load_config(PLANAR), {"method": {"N": 12}})
    solver = kickocp.DirectSolver(cfg)
    data = solver.data
    with pytest.raises(kickocp.ConfigError, match="new DirectSolver"):
        solver.update(model={"m1": 1.5 * cfg["model"]["m1"]})  # the dynamics differ
    with pytest.raises(kickocp.ConfigError, match="new DirectSolver"):
        solver.update(method={"N": 14})
    assert solver.data is data and solver.config == kickocp.config.resolve(cfg)


def test_a_threshold_change_is_certify_data_and_rederives_nothing():
    cfg = with_values(load_config(PLANAR), {"method": {"N": 12}})
    solver = kickocp.DirectSolver(cfg, resolvable=False)
    problem, data = solver.problem, solver.data
    solver.update(verify={"max_defect": 1.0})
    assert solver.problem is problem and solver.config["verify"]["max_defect"] == 1.0
    assert all(np.array_equal(getattr(solver.data, f), getattr(data, f)) for f in ("p", "lbx", "ubx", "lbg", "ubg", "x0"))
    result = solver.solve()
    assert result.summary["verification"]["checks"]["max_defect"]["threshold"] == 1.0


def test_certify_checks_the_solves_own_data():
    """The certify stage is separate from the solver call: the same solution, certified against
    data whose bound on t1 it violates, fails the bounds check (checked against that bound here)."""
    cfg = with_values(load_config(PLANAR), {"method": {"N": 12}, "verify": {"max_defect": 1.0}})
    solver = kickocp.DirectSolver(cfg, resolvable=False)
    first = solver.solve()
    assert first.solved
    solution, t1 = solver.solution, first.final_time
    index = solver.nlp.variables["final_time"].index
    ubx = solver.data.ubx.copy()
    ubx[index] = t1 - 0.01
    solver.data = dataclasses.replace(solver.data, ubx=ubx)
    again = solver.certify(solver.report(solution, 0.0, 0.0), solution)
    bounds = again.summary["verification"]["checks"]["bounds"]
    assert not bounds["pass"] and bounds["value"] == pytest.approx(0.01 / max(1.0, t1 - 0.01), rel=1e-9)
    assert again.status == "failed" and "bound violation" in again.summary["message"]


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if not k.endswith("time_s")}
    return value


def test_starts_on_one_nlp_equal_separate_solves_bit_for_bit_and_a_repeated_point_is_not_solved_again():
    """kickocp.direct.ColdStarts (a start strategy's starts on one DirectSolver, restarted from each
    guess) against a solve built afresh per guess: every array and figure identical, not close; a
    guess whose NLP point is an earlier one's gets that start's result (the fresh solve's, checked)."""
    from kickocp.kicks import build_model, build_problem
    from kickocp.kicks.athlete_guess import athlete_guess
    from kickocp.direct import ColdStarts, solve
    from kickocp.spec import as_spec

    cfg = with_values(load_config("configs/athlete_roundhouse_kick.toml"),
                      {"method": {"N": 10}, "verify": {"max_defect": 1.0}, "kick": {"start": "guess"}})
    spec = as_spec(cfg)
    problem, model = build_problem(spec), build_model(spec)
    guesses = [athlete_guess(model, spec), athlete_guess(model, spec, chamber=1.5, t1=0.4, via=((0.0, 0.7, 0.7), 0.0))]
    starts = ColdStarts(spec, problem)
    on_one = []
    for label, guess in zip(("plain swing", "side chamber"), guesses):
        on_one.append(starts.solve(guess, label))
        assert starts.repeats is None
    for guess, reused in zip(guesses, on_one):
        fresh = solve(spec, problem=problem, guess=guess)
        assert _without_timings(fresh.summary) == _without_timings(reused.summary)
        assert fresh.arrays.keys() == reused.arrays.keys()
        assert all(np.array_equal(fresh.arrays[k], reused.arrays[k]) for k in fresh.arrays)
    assert on_one[0].cost != on_one[1].cost  # the starts differ: the restart took each guess
    assert on_one[1].summary["build_time_s"] == 0.0  # built once
    # The plain swing's t1 given (0.4 s, the max_speed default): the same NLP point, not solved again
    again = starts.solve(athlete_guess(model, spec, t1=0.4), "t1 given")
    assert again is on_one[0] and starts.repeats == "plain swing"


def test_the_strategys_start_that_repeats_an_earlier_ones_point_says_so():
    """The front kick's min_time strategy: the quick swing (t1 0.3 s) is the plain swing's guess
    (min_time's default t1 is 0.3 s), so it is not solved again and its record names the start."""
    from kickocp.athlete_starts import solve_athlete

    cfg = with_values(load_config("configs/athlete_front_kick_min_time.toml"),
                      {"method": {"N": 10}, "strength": {"formulation": "torque"}, "mesh": {"refine": False}})
    guess, quick = solve_athlete(cfg).summary["starts"]
    assert "repeats" not in guess and quick["repeats"] == "guess" and quick["solve_time_s"] == 0.0
    assert {k: v for k, v in quick.items() if k not in ("start", "description", "repeats", "solve_time_s")} == \
        {k: v for k, v in guess.items() if k not in ("start", "description", "solve_time_s")}
