"""The direct method on the planar kick: both transcriptions, convergence, guesses, results."""

import json

import numpy as np
import pytest

import kickocp
from kickocp.config import load_config
from shared_solves import shared_solve

CONFIGS = ["configs/planar_front_kick.toml", "configs/planar_front_kick_thesis.toml"]


def solved(config_path, method, N=60, **sections):
    """``kickocp.solve`` of the config at ``config_path`` by ``method`` on N intervals, ``sections``
    changed, once per test run."""
    cfg = load_config(config_path)
    cfg["method"].update(name=method, N=N)
    for section, values in sections.items():
        cfg[section].update(values)
    return shared_solve(cfg)


@pytest.mark.parametrize("method", ["collocation", "ms"])
@pytest.mark.parametrize("config", CONFIGS)
def test_solves_to_the_required_accuracy(config, method):
    r = solved(config, method)
    assert r.status == "solved" and r.summary["message"] == "Solve_Succeeded"
    assert r.summary["boundary_residual"] < 1e-8
    assert r.summary["max_defect"] < 1e-6
    # The anatomical optimum: the knee only flexes, the thigh overshoots horizontal (docs/model.md §6).
    assert np.max(r["state"][:, 1]) <= 1e-9
    assert np.max(r["state"][:, 0]) > np.pi / 2 + 0.1


@pytest.mark.parametrize("config", CONFIGS)
def test_transcriptions_agree(config):
    a, b = solved(config, "collocation"), solved(config, "ms")
    assert abs(a.cost - b.cost) / abs(a.cost) < 1e-3
    assert abs(a.final_time - b.final_time) / a.final_time < 1e-3


def test_the_region_problem_is_stricter():
    free, region = solved(CONFIGS[0], "collocation"), solved("configs/planar_front_kick_region.toml", "collocation")
    assert region.solved
    assert region.cost > free.cost
    assert np.max(region["state"][:, 0]) <= np.pi / 2 + 1e-8
    assert np.min(region["velocities"][:, 0]) >= -1e-8


@pytest.mark.parametrize("guess", [{"kind": "linear"}, {"kind": "rest"}, {"kind": "smooth", "knee_flexion": 2.0, "final_time": 3.0}])
def test_different_initial_guesses_reach_the_same_optimum(guess):
    reference = solved(CONFIGS[0], "collocation")
    r = solved(CONFIGS[0], "collocation", guess=guess)
    assert r.solved
    assert abs(r.cost - reference.cost) < 1e-8
    assert abs(r.final_time - reference.final_time) < 1e-6


@pytest.mark.slow
def test_collocation_cost_converges_at_the_declared_order():
    """Radau degree 3 is of order 2d - 1 = 5 in the cost; regress the error on N."""
    reference = solved(CONFIGS[0], "collocation", N=320).cost
    Ns = [15, 30, 60]
    errors = [abs(solved(CONFIGS[0], "collocation", N=N).cost - reference) for N in Ns]
    slope = np.polyfit(np.log(Ns), np.log(errors), 1)[0]
    assert solved(CONFIGS[0], "collocation").summary["order"] == 5
    assert -slope > 5 - 0.5, (errors, slope)


@pytest.mark.parametrize("scheme,degree", [pytest.param("legendre", 1, marks=pytest.mark.slow),
                                           pytest.param("legendre", 3, marks=pytest.mark.slow),
                                           pytest.param("radau", 1, marks=pytest.mark.slow), ("radau", 2), ("radau", 5)])
def test_every_scheme_solves_and_converges(scheme, degree):
    """Each scheme converges to the Radau-3 N = 320 cost (the order itself is checked above)."""
    reference = solved(CONFIGS[0], "collocation", N=320).cost
    errors = []
    for N in (20, 40):
        cfg = load_config(CONFIGS[0])
        cfg["method"].update(N=N, scheme=scheme, degree=degree)
        r = kickocp.solve(cfg)
        failed = [name for name, c in r.summary["verification"]["checks"].items() if not c["pass"]]
        # Degree 1 at N = 20 misses the dynamics by 0.2 (more than verify.max_defect, so not
        # "solved"), and its motion between the nodes leaves the bounds: a coarse mesh, not a
        # solver failure; every other check must pass.
        assert r.solved or set(failed) <= {"max_defect", "path_between_nodes"}, failed
        errors.append(abs(r.cost - reference))
    assert errors[1] < errors[0] / 2 or errors[1] < 1e-10, errors


def test_save_load_round_trip_and_summary_keys(tmp_path):
    r = solved(CONFIGS[0], "collocation")
    r.save(tmp_path / "res")
    back = kickocp.load(tmp_path / "res")
    for key in ("status", "cost", "final_time", "boundary_residual", "max_defect", "iterations", "solve_time_s",
                "build_time_s", "problem", "method", "N", "config", "kickocp_version"):
        assert key in back.summary
    assert back.summary == json.loads(json.dumps(back.summary))
    assert back.config == r.config
    np.testing.assert_array_equal(back["state"], r["state"])
    assert list(back["state_names"]) == ["hip_angle", "knee_angle", "hip_momentum", "knee_momentum"]
    assert back["control"].shape == (60 * 3, 2) and back["t_control"].shape == (180,)
    assert not list((tmp_path / "res").glob(".*tmp"))  # atomic writes leave no temporaries


def test_warm_start_from_a_result_at_another_N_and_method():
    coarse = solved(CONFIGS[0], "ms", N=30)
    cfg = load_config(CONFIGS[0])
    r = kickocp.solve(cfg, init=coarse)
    assert r.solved
    assert abs(r.cost - solved(CONFIGS[0], "collocation").cost) < 1e-9
    assert r.summary["iterations"] < solved(CONFIGS[0], "collocation").summary["iterations"]


def test_a_solver_failure_is_reported_not_passed_off():
    cfg = load_config(CONFIGS[0])
    cfg["solver"]["max_iter"] = 3
    r = kickocp.solve(cfg)
    assert r.status == "failed"
    assert r.summary["message"] == "Maximum_Iterations_Exceeded"
    assert r.summary["iterations"] == 3


def test_same_config_same_result():
    cfg = load_config(CONFIGS[0])
    a, b = kickocp.solve(cfg), kickocp.solve(cfg)
    assert a.cost == b.cost
    np.testing.assert_array_equal(a["state"], b["state"])


def test_piecewise_constant_collocation_controls_converge_at_order_2():
    """docs/model.md §6: with one control per interval collocation drops to order 2 in the cost."""
    reference = solved(CONFIGS[0], "collocation", N=320).cost
    errors = []
    for N in (20, 40, 80):
        cfg = load_config(CONFIGS[0])
        cfg["method"].update(N=N, controls="intervals")
        r = kickocp.solve(cfg)
        assert r.solved and r.summary["order"] == 2
        errors.append(abs(r.cost - reference))
    slope = np.polyfit(np.log([20, 40, 80]), np.log(errors), 1)[0]
    assert 1.5 < -slope < 2.5, (errors, slope)


def test_warm_resolve_with_a_changed_weight_matches_a_fresh_solve():
    cfg = load_config(CONFIGS[0])
    solver = kickocp.DirectSolver(cfg)
    first = solver.solve()
    again = solver.solve(cost={"a": 1.1})
    fresh_cfg = load_config(CONFIGS[0])
    fresh_cfg["cost"]["a"] = 1.1
    fresh = kickocp.solve(fresh_cfg)
    assert first.solved and again.solved
    assert abs(first.cost - solved(CONFIGS[0], "collocation").cost) < 1e-9
    assert abs(again.cost - fresh.cost) < 1e-9 * fresh.cost
    assert again.summary["build_time_s"] == 0.0  # nothing rebuilt
    assert again.summary["iterations"] < fresh.summary["iterations"]
    assert again.config["cost"]["a"] == 1.1
    with pytest.raises(kickocp.ConfigError, match="changing it needs a new DirectSolver"):
        solver.solve(method={"N": 30})
    with pytest.raises(kickocp.ConfigError, match="cost.a = -1.0: must be non-negative"):
        solver.solve(cost={"a": -1.0})


def test_the_users_ipopt_options_override_the_resolve_defaults_but_not_the_warm_start():
    from kickocp.direct import WARM_RESOLVE_DEFAULTS, WARM_START_OPTIONS, ipopt_options, warm_options

    solver_cfg = kickocp.config.resolve({})["solver"]
    solver_cfg["ipopt"] = {"nlp_scaling_method": "gradient-based", "mu_init": 0.1}
    warm = warm_options(ipopt_options(solver_cfg))["ipopt"]
    assert warm["nlp_scaling_method"] == "gradient-based"  # the user's, over WARM_RESOLVE_DEFAULTS
    assert warm["mu_init"] == WARM_START_OPTIONS["mu_init"]  # the warm start is not negotiable
    assert warm["mumps_pivot_order"] == WARM_RESOLVE_DEFAULTS["mumps_pivot_order"]
    assert warm["tol"] == solver_cfg["tol"]


def test_warm_resolve_of_a_soft_end_matches_a_fresh_solve():
    """The re-solver runs without NLP scaling (WARM_RESOLVE_DEFAULTS); a stiff soft end, whose
    terminal gradients are large, still re-solves to the fresh optimum."""
    cfg = kickocp.config.resolve({"terminal": {"mode": "soft", "soft_weight": 1e4}, "method": {"N": 30}})
    solver = kickocp.DirectSolver(cfg)
    assert solver.solve().solved
    again = solver.solve(cost={"a": 1.1})
    fresh = kickocp.solve(kickocp.config.resolve({**cfg, "cost": {**cfg["cost"], "a": 1.1}}))
    assert again.solved and fresh.solved
    assert abs(again.cost - fresh.cost) < 1e-9 * fresh.cost
    assert again.summary["iterations"] < fresh.summary["iterations"]


def test_parameters_hold_numbers_and_vectors():
    from kickocp.problem import Parameters

    P = Parameters({"cost.a": 1.0, "target.axis": [0.0, 1.0, 2.0], "cost.b": 0.5})
    assert P.size == 5 and P.names == ("cost.a", "target.axis", "cost.b")
    assert P["cost.a"].shape == (1, 1) and P["target.axis"].shape == (3, 1)
    flat = P.updated({"target.axis": [3.0, 4.0, 5.0], "cost.b": 2.0})
    np.testing.assert_array_equal(flat, [1.0, 3.0, 4.0, 5.0, 2.0])
    assert P.as_dict(flat) == {"cost.a": 1.0, "target.axis": [3.0, 4.0, 5.0], "cost.b": 2.0}
    np.testing.assert_array_equal(P.updated(P.as_dict(flat)), flat)
    with pytest.raises(ValueError, match="target.axis has 3 entries, not 2"):
        P.updated({"target.axis": [1.0, 2.0]})
    with pytest.raises(KeyError, match="not a parameter of this problem: cost.c"):
        P.updated({"cost.c": 1.0})


def test_successive_resolves_keep_earlier_changes():
    """Changing a, then b: the second re-solve still uses the new a (and numpy scalars are numbers)."""
    cfg = load_config(CONFIGS[0])
    solver = kickocp.DirectSolver(cfg)
    solver.solve()
    solver.solve(cost={"a": 2.0})
    both = solver.solve(cost={"b": np.float64(1.5)})
    fresh_cfg = load_config(CONFIGS[0])
    fresh_cfg["cost"].update(a=2.0, b=1.5)
    fresh = kickocp.solve(fresh_cfg)
    assert both.config["cost"]["a"] == 2.0 and both.config["cost"]["b"] == 1.5
    assert abs(both.cost - fresh.cost) < 1e-9 * fresh.cost


def test_acceptable_level_is_not_reported_as_solved():
    cfg = load_config(CONFIGS[0])
    cfg["solver"]["ipopt"] = {"acceptable_tol": 1e3, "acceptable_iter": 1, "acceptable_constr_viol_tol": 1e3,
                              "acceptable_dual_inf_tol": 1e10, "acceptable_compl_inf_tol": 1e3}
    r = kickocp.solve(cfg)
    assert r.status == "failed"
    assert r.summary["message"] == "Solved_To_Acceptable_Level"


def test_an_explicit_guess_is_refused_by_the_indirect_method():
    cfg = load_config(CONFIGS[0])
    cfg["method"]["name"] = "indirect"
    with pytest.raises(kickocp.ConfigError, match="does not apply to --method indirect"):
        kickocp.solve(cfg, guess=solved(CONFIGS[0], "collocation") and kickocp.kicks.build_problem(cfg).guess)


def test_parameters_are_nlp_parameters_not_constants():
    cfg = load_config(CONFIGS[0])
    solver = kickocp.DirectSolver(cfg, resolvable=False)
    assert solver.problem.parameters.names == ("cost.a", "cost.b", "cost.power_weight", "terminal.soft_weight")
    assert solver.nlp.parameters["problem"].size == 4


@pytest.mark.slow
def test_jit_compiled_solve_gives_the_same_optimum():
    cfg = load_config(CONFIGS[0])
    cfg["method"]["N"] = 20
    cfg["solver"]["jit"] = True
    r = kickocp.solve(cfg)
    assert r.solved
    assert abs(r.cost - solved(CONFIGS[0], "collocation", N=20).cost) < 1e-10


def test_coarse_start_reaches_the_same_optimum_in_fewer_iterations():
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"].update(N=80, refine_from=20)
    refined = kickocp.solve(cfg)
    cfg["method"]["refine_from"] = 0
    plain = kickocp.solve(cfg)
    cfg["method"]["N"] = 20
    coarse_alone = kickocp.solve(cfg)
    assert refined.solved and plain.solved and coarse_alone.solved
    start = refined.summary["coarse_start"]
    # The coarse start is the N = 20 solve itself: its cost and iterations, as solved alone.
    assert start["N"] == 20 and start["status"] == "solved"
    assert start["iterations"] == coarse_alone.summary["iterations"] > 0
    assert abs(start["cost"] - coarse_alone.cost) <= 1e-12 * coarse_alone.cost
    # ... an optimum of another mesh (Radau-3 at N = 20 is 6e-5 below N = 80 here), not the fine one.
    assert 1e-6 < abs(start["cost"] - refined.cost) < 1e-3
    assert refined.summary["solve_time_s"] >= start["solve_time_s"]  # the times include the coarse solve
    assert refined.summary["build_time_s"] >= start["build_time_s"]
    assert refined.summary["N"] == 80 and refined["state"].shape[0] == plain["state"].shape[0]
    assert abs(refined.cost - plain.cost) <= 1e-9 * plain.cost
    assert abs(refined.final_time - plain.final_time) <= 1e-7
    np.testing.assert_allclose(refined["state"], plain["state"], rtol=0, atol=1e-6)
    assert refined.summary["iterations"] < plain.summary["iterations"]  # measured: 8 against 14
    assert "coarse_start" not in plain.summary


def test_no_coarse_start_below_four_times_the_coarse_mesh():
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"].update(N=79, refine_from=20)
    below = kickocp.solve(cfg)
    cfg["method"]["refine_from"] = 0
    plain = kickocp.solve(cfg)
    assert "coarse_start" not in below.summary
    # ... the very solve without a coarse start: the same path from the same guess.
    assert below.summary["iterations"] == plain.summary["iterations"] and below.cost == plain.cost


def test_resolve_with_a_changed_bound_rebuilds_no_solver_and_matches_a_fresh_solve():
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["N"] = 30
    solver = kickocp.DirectSolver(cfg)
    first = solver.solve()
    cold, warm = solver.structure.cold, solver.structure.warm
    tight = solver.solve(bounds={"final_time": [0.1, 2.3]})  # the free optimum is t1 = 2.42
    assert solver.structure.cold is cold and solver.structure.warm is warm
    fresh = kickocp.solve(dict(cfg, bounds=dict(cfg["bounds"], final_time=[0.1, 2.3])))
    assert tight.solved and fresh.solved and first.final_time > 2.4
    assert abs(tight.final_time - 2.3) < 1e-8 and abs(tight.cost - fresh.cost) <= 1e-8 * fresh.cost
    assert tight.config["bounds"]["final_time"] == [0.1, 2.3]
    with pytest.raises(kickocp.ConfigError, match="new DirectSolver"):
        solver.solve(path={"hip_rate": [-5.0, 5.0]})  # adds a path constraint
    with pytest.raises(kickocp.ConfigError):
        solver.solve(bounds={"final_time": [3.0, 1.0]})  # inconsistent: refused like any config


def test_a_refused_resolve_change_changes_nothing():
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["N"] = 20
    solver = kickocp.DirectSolver(cfg)
    before = solver.data.p.copy()
    with pytest.raises(kickocp.ConfigError):
        solver.solve(cost={"a": 2.0}, path={"hip_rate": [-5.0, 5.0]})
    assert np.array_equal(solver.data.p, before) and solver.config["cost"]["a"] == cfg["cost"]["a"]


def test_solve_leaves_a_problem_passed_in_unchanged():
    from kickocp.config import resolve
    from kickocp.kicks import build_problem

    cfg = resolve(kickocp.load_config("configs/planar_front_kick.toml"))
    cfg["method"].update(N=12, refine_from=3)
    # Tiny meshes for speed; their defects (3e-3 at N = 12) are not what this test is about.
    cfg["verify"].update(max_defect=1e-2, start_max_defect=1.0)
    problem = build_problem(cfg)
    guess = problem.guess
    result = kickocp.solve(cfg, problem=problem)
    assert result.solved and result.summary["coarse_start"]["N"] == 3 and problem.guess is guess
