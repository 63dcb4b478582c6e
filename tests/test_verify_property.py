"""Property: over generated configs, every result is "failed" or verified (issue 12, item 7).

Generated: the leg's parameters, cost weights, t1 and torque bounds, the roundhouse target,
the transcription and a small N. Each "solved" result is checked here independently of
kickocp.verify: its intervals re-integrated by scipy (DOP853), its bounds and boundary values
read off the returned arrays, and the cost against its lower bound t1 (the integrand of the
time-plus-effort cost is 1 + a/2 |gamma|^2 + b/2 mu^2 >= 1; no power reward). The defect
threshold is raised to 1e-2 for these small meshes, so that many of them solve; the checks
still apply in full. Deterministic (derandomize); about 30 s of CPU for both kicks.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import kickocp
from kickocp.config import resolve
from kickocp.kicks import build_problem
from kickocp.direct import make_transcription

DEFECT = 1e-2
TOL = 1e-7  # bounds and boundary values, as verify.constraint_tol / boundary_residual allow

positive = st.floats(0.5, 2.0)
torque = st.one_of(st.just(math.inf), st.floats(0.5, 20.0))


@st.composite
def configs(draw, problem):
    t_lo = draw(st.floats(0.1, 1.5))
    cfg = {
        "problem": problem,
        "model": {"l1": draw(positive), "l2": draw(st.floats(0.25, 1.0)), "m1": draw(positive), "m2": draw(positive),
                  "g": draw(st.floats(0.0, 2.0))},
        "cost": {"a": draw(st.floats(0.2, 2.0)), "b": draw(st.floats(0.2, 2.0))},
        "bounds": {"final_time": [t_lo, t_lo + draw(st.floats(0.0, 8.0))],
                   "hip_torque": [-(h := draw(torque)), h], "knee_torque": [-(k := draw(torque)), k]},
        "method": {"name": draw(st.sampled_from(["collocation", "ms"])), "N": draw(st.sampled_from([8, 12])),
                   "refine_from": 0},
        "solver": {"max_iter": 150},
        "verify": {"max_defect": DEFECT, "max_escapes": 1},
    }
    if problem == "roundhouse_kick":
        axis = draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(lambda v: sum(c * c for c in v) > 0.1))
        cfg["target"] = {"hip_axis": axis, "hip_angle": draw(st.floats(0.3, math.pi))}
    return resolve(cfg)


def reintegrated_defect(cfg, r) -> float:
    problem = build_problem(cfg)
    transcription = make_transcription(cfg["method"], problem, cfg["solver"])
    basis = transcription.control_basis()
    coeffs, x, N = r["interval_controls"], r["state"], cfg["method"]["N"]
    h = r.final_time / N
    worst = 0.0
    for k in range(N):
        def rate(t, y, U=coeffs[k]):
            return np.asarray(problem.dynamics(y, U @ np.asarray(basis(t / h)).ravel())).ravel()

        end = solve_ivp(rate, (0.0, h), x[k], method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
        worst = max(worst, float(np.max(np.abs(end - x[k + 1]))))
    return worst


def boundary_miss(cfg, r) -> float:
    x, v = r["state"], r["velocities"]
    if cfg["problem"] == "planar_front_kick":
        start = np.abs(x[0]).max()
        end = max(abs(x[-1, 0] - math.pi / 2), abs(x[-1, 1]), abs(v[-1, 0]))
    else:
        start = max(abs(x[0, 0] - 1), np.abs(x[0, 1:]).max())
        axis = np.asarray(cfg["target"]["hip_axis"]) / np.linalg.norm(cfg["target"]["hip_axis"])
        angle = cfg["target"]["hip_angle"]
        target = np.r_[math.cos(angle / 2), math.sin(angle / 2) * axis]
        rotor = min(np.abs(x[-1, :4] - target).max(), np.abs(x[-1, :4] + target).max())
        end = max(rotor, abs(x[-1, 4]), np.abs(v[-1, :3]).max())
    return max(start, end)


def bound_violation(cfg, r) -> float:
    b = cfg["bounds"]
    knee = r["state"][:, 1 if cfg["problem"] == "planar_front_kick" else 4]
    u = r["control"]
    worst = max(0.0, float(np.max(knee - b["knee_angle"][1])), float(np.max(b["knee_angle"][0] - knee)))
    for cols, (lo, hi) in (((slice(0, -1)), b["hip_torque"]), ((slice(-1, None)), b["knee_torque"])):
        worst = max(worst, float(np.max(u[:, cols] - hi)), float(np.max(lo - u[:, cols])))
    lo, hi = b["final_time"]
    return max(worst, lo - r.final_time, r.final_time - hi)


def failed_or_verified(cfg):
    r = kickocp.solve(cfg)
    assert r.status in ("solved", "failed")
    if not r.solved:
        assert r.summary["message"]  # a reason, in one line
        assert "\n" not in r.summary["message"]
        return
    assert r.summary["verification"]["passed"]
    assert reintegrated_defect(cfg, r) <= DEFECT + 1e-8
    assert bound_violation(cfg, r) <= TOL
    assert boundary_miss(cfg, r) <= 1e-8
    assert r.cost >= r.final_time * (1 - 1e-12)
    assert r.summary["second_order"]["verdict"] != "saddle"


@pytest.mark.slow  # 16 solves, 7 CPU-s: the quick tier keeps the space's own test below
@settings(max_examples=16, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(configs("planar_front_kick"))
def test_every_planar_result_is_failed_or_verified(cfg):
    failed_or_verified(cfg)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(configs("roundhouse_kick"))
def test_every_roundhouse_result_is_failed_or_verified(cfg):
    failed_or_verified(cfg)


def test_the_generated_space_has_verified_solutions():
    """Not vacuous: a config of the generated space (planar, N = 12, Radau) solves and verifies."""
    cfg = resolve({"method": {"N": 12, "refine_from": 0}, "verify": {"max_defect": DEFECT}})
    r = kickocp.solve(cfg)
    assert r.solved
    assert reintegrated_defect(cfg, r) <= DEFECT
    assert r.cost >= r.final_time
