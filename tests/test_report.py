"""The printed summaries of every result kind, pinned byte for byte.

The expected texts were printed by the formatting this module replaced (Result.short_summary and
simulate.short_summary before kickocp.report), for the same summaries: the move changed no byte.
"""

from __future__ import annotations

import pytest

from kickocp.report import start_line, summary_text
from kickocp.result import Result

import math  # noqa: E402

BASE = {"problem": "planar_front_kick", "method_description": "radau collocation, degree 3, N=60", "status": "solved",
        "message": "Solve_Succeeded", "cost": 4.023222746123, "final_time": 2.420912345, "boundary_residual": 1.65e-24,
        "max_defect": 3.0912e-07, "iterations": 14, "build_time_s": 0.0512, "solve_time_s": 0.0498}
CASES = {
    "direct": dict(BASE),
    "direct_failed_group": {**BASE, "status": "failed", "message": "Maximum_Iterations_Exceeded", "max_unit_norm_error": 1.08e-13,
                            "problem": "roundhouse_kick"},
    "coarse_solved": {**BASE, "coarse_start": {"N": 15, "status": "solved", "iterations": 19}},
    "coarse_failed": {**BASE, "coarse_start": {"N": 15, "status": "failed", "iterations": 1000}},
    "indirect": {**BASE, "method_description": "indirect single shooting", "shooting_residual": 6.46e-13, "max_hamiltonian": 4.63e-13,
                 "direct_cost": 4.023222747, "newton_iterations": 2, "max_unit_norm_error": 2e-15},
    "multistart": {**BASE, "problem": "roundhouse_kick", "starts": [{}, {}, {}], "best_start": "torus",
                   "local_optima": [{"cost": 3.427613995, "final_time": 2.03887, "final_knee_rate": 0.123456789, "starts": ["torus", "lift"]},
                                    {"cost": 3.5, "final_time": 2.1, "final_knee_rate": -0.0, "starts": ["twist+1"]}]},
    "simulation": {"problem": "planar_front_kick", "method_description": "Gauss–Legendre collocation, 3 stages (order 6)",
                   "status": "simulated", "message": "integrated", "torque_input": "zero torque", "final_time": 100.0,
                   "steps": 20000, "wall_time_s": 0.4412, "energy_error_max": 3.7e-12, "unit_norm_error_max": 0.0},
    "replay_failed": {"problem": "roundhouse_kick", "method_description": "RK4", "status": "failed", "message": "rk4 step failed",
                      "torque_input": "torques of r", "final_time": 2.0, "steps": 10, "wall_time_s": 0.01,
                      "energy_error_max": math.inf, "unit_norm_error_max": 1e-3, "terminal_miss": 2.8e-6},
}

EXPECTED = {
    'direct': 'planar_front_kick by radau collocation, degree 3, N=60: SOLVED\n  cost 4.023222746   final time t1 = 2.42091\n  boundary residual 1.65e-24   max defect 3.09e-07\n  iterations 14   build 0.05 s   solve 0.05 s',
    'direct_failed_group': 'roundhouse_kick by radau collocation, degree 3, N=60: FAILED (Maximum_Iterations_Exceeded)\n  last iterate: cost 4.023222746   final time t1 = 2.42091\n  boundary residual 1.65e-24   max defect 3.09e-07   max unit-norm error 1.08e-13\n  iterations 14   build 0.05 s   solve 0.05 s',
    'coarse_solved': 'planar_front_kick by radau collocation, degree 3, N=60: SOLVED\n  cost 4.023222746   final time t1 = 2.42091\n  boundary residual 1.65e-24   max defect 3.09e-07\n  iterations 14   build 0.05 s   solve 0.05 s\n  started from its N = 15 solution (19 iterations; included in the times)',
    'coarse_failed': 'planar_front_kick by radau collocation, degree 3, N=60: SOLVED\n  cost 4.023222746   final time t1 = 2.42091\n  boundary residual 1.65e-24   max defect 3.09e-07\n  iterations 14   build 0.05 s   solve 0.05 s\n  its N = 15 coarse start failed (1000 iterations, included in the times): solved from the guess',
    'indirect': 'planar_front_kick by indirect single shooting: SOLVED\n  cost 4.023222746   final time t1 = 2.42091\n  boundary residual 1.65e-24   shooting residual 6.46e-13   max |H| 4.63e-13   max unit-norm error 2.00e-15\n  direct cost 4.023222747   Newton iterations 2   solve 0.05 s',
    'multistart': "roundhouse_kick by radau collocation, degree 3, N=60: SOLVED\n  cost 4.023222746   final time t1 = 2.42091\n  boundary residual 1.65e-24   max defect 3.09e-07\n  iterations 14   build 0.05 s   solve 0.05 s\n  3 starts, best 'torus'; distinct optima (cost, t1, final knee rate):\n    3.427613995  2.03887  0.123457  from torus, lift\n    3.5  2.1  -0  from twist+1",
    'simulation': 'planar_front_kick simulated by Gauss–Legendre collocation, 3 stages (order 6): SIMULATED\n  zero torque, t in [0, 100], 20000 steps, 0.44 s\n  max |energy error| 3.70e-12   max ||w| - 1| 0.00e+00',
    'replay_failed': "roundhouse_kick simulated by RK4: FAILED (rk4 step failed)\n  torques of r, t in [0, 2], 10 steps, 0.01 s\n  max |energy error| inf   max ||w| - 1| 1.00e-03\n  terminal miss 2.80e-06   max deviation at the solution's nodes nan",
}


@pytest.mark.parametrize("kind", sorted(CASES))
def test_summary_text_is_unchanged(kind):
    assert summary_text(Result(CASES[kind], {})) == EXPECTED[kind]


def test_start_line():
    r = Result({**CASES["direct"], "status": "failed"}, {})
    assert start_line("twist+1", r) == "  start twist+1: failed cost 4.023222746 t1 2.42091"


# --- an athlete kick's summary: units, the degenerate verdict explained, a failure without figures ---
ATHLETE = {**BASE, "problem": "athlete_front_kick", "method_description": "radau collocation, degree 3, N=40",
           "cost": -13.11071434, "final_time": 0.426543,
           "second_order": {"verdict": "degenerate", "min_eigenvalue": 0.0, "negative_directions": 0, "time_s": 0.08},
           "kick": {"toe_speed_at_target": 13.111, "time_of_impact": 0.4265, "peak_toe_speed": 13.25, "peak_hip_speed": 8.71,
                    "peak_knee_extension_speed": 19.81, "knee_extension_at_impact_percent": 69.9,
                    "limit_use": {"hip_flexion": 1.0, "hip_extension": 0.0}},
           "starts": [{"start": "guess", "status": "solved"}, {"start": "min_time optimum", "status": "solved"}],
           "best_start": "min_time optimum",
           "local_optima": [{"cost": -13.11071434, "final_time": 0.426543, "final_knee_rate": 19.8106,
                             "starts": ["min_time optimum"]}]}


def test_athlete_summary_has_units_and_explains_degenerate():
    text = summary_text(Result(ATHLETE, {}))
    assert "final time t1 = 0.426543 s\n" in text
    assert "second order: degenerate (not a saddle, but the cost is flat to second order along some feasible direction" in text
    assert "distinct optima (cost, t1 [s], final knee rate [rad/s]):\n    -13.11071434  0.426543  19.8106" in text
    assert "peak use of the torque limits (1 = on the limit): hip_flexion 1.00  hip_extension 0.00" in text


def test_a_failed_result_prints_no_figures_and_no_verdict():
    failed = {**ATHLETE, "status": "failed", "message": "Infeasible_Problem_Detected",
              "second_order": {"verdict": "strict local minimum", "min_eigenvalue": math.inf, "negative_directions": 0,
                               "time_s": 0.1},
              "starts": [{"start": "guess", "status": "failed"}, {"start": "quick swing", "status": "failed"}],
              "local_optima": []}
    assert summary_text(Result(failed, {})) == (
        "athlete_front_kick by radau collocation, degree 3, N=40: FAILED (Infeasible_Problem_Detected)\n"
        "  last iterate: cost -13.11071434   final time t1 = 0.426543 s\n"
        "  boundary residual 1.65e-24   max defect 3.09e-07\n"
        "  iterations 14   build 0.05 s   solve 0.05 s\n"
        "  2 starts, none solved (guess: failed; quick swing: failed)")


def test_a_verification_failure_keeps_its_certificate_but_no_figures():
    saddle = {**ATHLETE, "status": "failed", "message": "verification failed: second order: saddle",
              "second_order": {"verdict": "saddle", "min_eigenvalue": -0.5, "negative_directions": 1, "time_s": 0.1}}
    text = summary_text(Result(saddle, {}))
    assert "second order: saddle (min reduced-Hessian eigenvalue -0.5, 1 negative directions" in text
    assert "toe" not in text and "distinct optima" not in text


def test_how_a_warm_re_solve_ran_is_one_printed_line():
    """A re-solve Newton finished says so (its iterations are Newton steps); one it handed to
    Ipopt says why (kickocp.nlp_structure.NewtonResolve's reason)."""
    newton = {**BASE, "iterations": 3, "message": "Newton re-solve from the last solution: converged in 3 steps (KKT error 1.1e-12)"}
    assert "\n  Newton re-solve from the last solution: converged in 3 steps (KKT error 1.1e-12); no Ipopt call" in \
        summary_text(Result(newton, {}))
    handed = {**BASE, "iterations": 39, "newton_tried": {"converged": False, "steps": 2, "kkt_error": 0.48,
                                                          "reason": "the KKT error did not halve"}}
    assert ("\n  Newton's method from the warm start stopped after 2 steps (the KKT error did not halve); "
            "Ipopt solved from that start") in summary_text(Result(handed, {}))
    assert "Newton" not in summary_text(Result(dict(BASE), {}))


def test_optima_of_the_first_mesh_say_so_and_a_rounded_zero_has_no_sign():
    levels = {"levels": [{"N": 40}, {"N": 80}], "converged": True, "tolerance": 1e-3}
    sens = {"figure": "toe_speed_at_target", "unit": "m/s per 1 % more", "parameters": [
        {"parameter": "strength.hip_extension_omega_max", "figure_per_percent": -2e-7}]}
    text = summary_text(Result({**ATHLETE, "discretisation_error": levels, "sensitivities": sens}, {}))
    assert "distinct optima on the first mesh, N = 40 (cost, t1 [s]" in text
    assert "strength.hip_extension_omega_max" in text and "+0.00000" in text and "-0.00000" not in text
