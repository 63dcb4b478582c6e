"""Strength sensitivities by the envelope theorem (kickocp.athlete_sensitivity) against
finite-difference re-solves: the kick solved again with 1 % more and 1 % less of a strength."""

from __future__ import annotations

import numpy as np
import pytest

from kickocp.athlete_sensitivity import add_sensitivities, lagrangian_derivatives, strength_parameters
from kickocp.config import load_config, with_values
from kickocp.kicks import build_problem
from kickocp.direct import DirectSolver, guess_from_result, solve


def coarse(objective, formulation="activation"):
    # a coarse mesh (its defect allowed: the derivative of this discrete problem is what is tested)
    return with_values(load_config(f"configs/athlete_front_kick{'' if objective == 'max_speed' else '_min_time'}.toml"),
                       {"mesh": {"refine": False}, "method": {"N": 30}, "kick": {"start": "guess"},
                        "strength": {"formulation": formulation}, "verify": {"max_defect": 5e-2, "second_order": False}})


def solved(cfg):
    solver = DirectSolver(cfg, resolvable=False)
    result = solver.solve()
    assert result.solved
    return cfg, result, solver.solution


@pytest.fixture(scope="module")
def min_time():
    return solved(coarse("min_time"))


@pytest.fixture(scope="module")
def min_time_torques():
    """The torque formulation (the roundhouse configs'): the strength is in the torque box (±T0,
    bounds) and in the torque-velocity rows as well as in the effort term."""
    return solved(coarse("min_time", "torque"))


def re_solved_change(cfg, result, key):
    """The cost's change per 1 % more of ``key``: central, from re-solves at ±1 %."""
    value = dict((k, v) for k, _, v in strength_parameters(cfg))[key]
    costs = []
    for sign in (1, -1):
        r = solve(with_values(cfg, {"strength": {key: value * (1 + sign * 0.01)}}), guess=guess_from_result(result))
        assert r.solved
        costs.append(r.cost)
    return (costs[0] - costs[1]) / 2


def test_parameters_are_every_direction_c_and_omega_max(min_time):
    cfg, _, _ = min_time
    keys = [k for k, _, _ in strength_parameters(cfg)]
    assert len(keys) == 8 and "knee_extension_omega_max" in keys and "hip_extension_c" in keys
    assert dict((k, v) for k, _, v in strength_parameters(cfg))["hip_flexion_c"] == 0.113  # docs/model.md §7


@pytest.mark.parametrize("key", ["hip_flexion_omega_max", "hip_flexion_c", "knee_extension_c"])
def test_envelope_theorem_matches_re_solves(min_time, key):
    cfg, result, solution = min_time
    problem = build_problem(cfg)
    rows = {r["parameter"]: r for r in lagrangian_derivatives(cfg, problem, solution)}
    re_solved = re_solved_change(cfg, result, key)
    envelope = rows[f"strength.{key}"]["cost_per_percent"]
    assert abs(re_solved) > 1e-6  # the parameter matters here
    assert envelope == pytest.approx(re_solved, rel=2e-3)  # measured 1e-4 (the 1 % step's own error)


def test_envelope_theorem_with_the_strength_in_bounds_and_rows(min_time_torques, key="hip_flexion_c"):
    """The torque formulation: c moves the torque box (the bound terms: 0.6 % of the derivative
    here, twice the tolerance), the torque-velocity rows and the effort term. From the primal-dual
    point the result stores (the roundhouse default's path). One parameter: the quick tier's budget."""
    from kickocp.athlete_sensitivity import saved_solution

    cfg, result, solution = min_time_torques
    problem = build_problem(cfg)
    saved = saved_solution(result, DirectSolver(cfg, resolvable=False).nlp)
    assert saved is not None and np.array_equal(saved.lam_x, solution.lam_x)
    rows = {r["parameter"]: r for r in lagrangian_derivatives(cfg, problem, saved)}
    re_solved = re_solved_change(cfg, result, key)
    assert abs(re_solved) > 1e-4
    assert rows[f"strength.{key}"]["cost_per_percent"] == pytest.approx(re_solved, rel=2e-3)


def test_summary_ranks_the_headline_figure(min_time):
    cfg, result, solution = min_time
    add_sensitivities(result, solution)
    s = result.summary["sensitivities"]
    assert s["figure"] == "final_time" and s["unit"] == "s per 1 % more"
    values = [abs(r["figure_per_percent"]) for r in s["parameters"]]
    assert values == sorted(values, reverse=True) and len(values) == 8
    assert s["parameters"][0]["figure_per_percent"] < 0  # more strength, sooner


def test_bar_chart_draws_every_sensitivity(min_time):
    from kickocp.viz.athlete import sensitivity_figure

    cfg, result, solution = min_time
    add_sensitivities(result, solution)
    fig = sensitivity_figure(result)
    widths = [bar.get_width() for bar in fig.axes[0].patches]
    assert widths == pytest.approx([r["figure_per_percent"] for r in result.summary["sensitivities"]["parameters"][::-1]])


@pytest.mark.slow  # the shared roundhouse default solve (other slow tests use it too), then two re-solves from it: about 4 s of CPU
def test_roundhouse_sensitivities_match_re_solves(default_solve):
    """The roundhouse default (torque formulation, one N = 40 mesh): every strength parameter of its
    three hip directions and the knee ranked in the summary, the leading one against re-solves at
    +-1 % from the default's optimum (docs/athlete.md "What the kick hinges on")."""
    result = default_solve("athlete_roundhouse_kick")
    s = result.summary["sensitivities"]
    assert s["figure"] == "toe_speed_along_strike" and len(s["parameters"]) == 16
    top = s["parameters"][0]
    cfg = result.summary["config"]
    key = top["parameter"].removeprefix("strength.")
    re_solved = re_solved_change(with_values(cfg, {"kick": {"start": "guess"}}), result, key)
    assert top["cost_per_percent"] == pytest.approx(re_solved, rel=5e-3)
