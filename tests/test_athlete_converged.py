"""The athlete kicks in the activation formulation and converged (docs/athlete.md "Converged").

Checked against what they were not derived from: the torques re-integrated from trajectory.npz
with scipy, with the exact (kinked) envelope of docs/model.md §7's table; the error bar of a
converged solve against a solve on a mesh twice as fine as its finest.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kickocp import load
from kickocp.config import load_config, with_values
from kickocp.kicks import build_model
from kickocp.methods import solve

M, H, G = 70.0, 1.75, 9.81
TABLE = {"hip_flexion": (0.113, 8.9), "hip_extension": (0.161, 6.5), "knee_extension": (0.163, 20.0),
        "knee_flexion": (0.087, 26.6)}
PLANAR = [(0, "hip_flexion", "hip_extension"), (1, "knee_extension", "knee_flexion")]


def envelope_torque(a, w):
    """docs/model.md §7's envelope, exact min: τ = lo + (a + 1)/2 (hi − lo) per joint."""
    tau = np.zeros(2)
    for i, pos, neg in PLANAR:
        (cp, wp), (cn, wn) = TABLE[pos], TABLE[neg]
        hi = cp * M * G * H * min(1.0, 1 - w[i] / wp)
        lo = -cn * M * G * H * min(1.0, 1 + w[i] / wn)
        tau[i] = lo + (a[i] + 1) / 2 * (hi - lo)
    return tau


def limit_use(tau, w):
    worst = -np.inf
    for i, pos, neg in PLANAR:
        for sign, name in ((1, pos), (-1, neg)):
            c, wmax = TABLE[name]
            T0 = c * M * G * H
            worst = max(worst, sign * tau[i] / T0 + sign * w[i] / wmax, sign * tau[i] / T0)
    return worst


@pytest.fixture(scope="module")
def min_time_80(tmp_path_factory):
    cfg = with_values(load_config("configs/athlete_front_kick_min_time.toml"),
                      {"mesh": {"refine": False}, "method": {"N": 80}, "kick": {"start": "guess"}})
    result = solve(cfg)
    out = tmp_path_factory.mktemp("activation")
    result.save(out)
    return result, out


def test_activation_torques_hold_the_limits_between_the_nodes(min_time_80):
    result, out = min_time_80
    assert result.solved
    saved = load(out)
    model = build_model(saved.summary["config"])
    with np.load(out / "trajectory.npz") as z:
        t, state, a, torque = z["t"], z["state"], z["interval_controls"][:, :, 0], z["torque"]
    worst = -np.inf
    for k in range(len(t) - 1):
        def f(_, x):
            return np.asarray(model.dynamics(x, envelope_torque(a[k], np.asarray(model.velocities(x)).ravel()))).ravel()
        sol = solve_ivp(f, (t[k], t[k + 1]), state[k], rtol=1e-10, atol=1e-10, t_eval=np.linspace(t[k], t[k + 1], 12))
        # kickocp's smoothed envelope is within 0.5 % of T0 of the exact one: the same trajectory to that
        assert np.max(np.abs(sol.y[:, -1] - state[k + 1])) < 0.05 * max(1.0, np.max(np.abs(state[k + 1])))
        for x in sol.y.T:
            w = np.asarray(model.velocities(x)).ravel()
            worst = max(worst, limit_use(envelope_torque(a[k], w), w))
        # the saved torque at the start node: the smoothed envelope, inside the exact one
        w0 = np.asarray(model.velocities(state[k])).ravel()
        assert limit_use(torque[k], w0) <= 1 + 1e-9
        assert np.allclose(torque[k], envelope_torque(a[k], w0), atol=0.006 * 196.0)
    assert 0.999 <= worst <= 1 + 1e-9  # on the limit somewhere, above it nowhere: by construction
    assert result.final_time == pytest.approx(0.4087, abs=2e-4)  # the converged t1 (docs/athlete.md)


@pytest.mark.slow
def test_front_kick_default_is_converged_with_an_error_bar_and_sensitivities(default_solve):
    """The shipped front max_speed: meshes 40, 80, 160, 320 (160 passes the defect threshold only
    by a hair), within mesh.tolerance; its error bar contains the optimum of a mesh twice as fine
    (started from it, docs/athlete.md "The continuous optimum": N = 640 is 13.748892 m/s, 1280
    13.748898); docs/athlete.md's figures."""
    from kickocp.mesh_levels import refined_guess
    from kickocp.direct import solve as solve_direct

    result = default_solve("athlete_front_kick")  # shared with test_athlete_table's row
    e = result.summary["discretisation_error"]
    assert result.solved and e["converged"] and [level["N"] for level in e["levels"]] == [40, 80, 160, 320]
    assert result.summary["max_defect"] < 0.5 * 5e-4  # 3.4e-5 (N = 160: 4.7e-4)
    toe = e["toe_speed_at_target"]
    assert toe["value"] == pytest.approx(13.7467, abs=1e-4) and toe["relative"] <= 1e-3
    # the bar is the cross-check's at N = 160 (a control per collocation point: 13.749577 m/s, twice
    # the difference 7.85e-3), carried to N = 320 (refined on for its defect alone) with the change since
    cross = e["cross_check"]
    assert cross["N"] == 160 and cross["toe_speed_at_target"] == pytest.approx(13.749577, abs=2e-5)
    assert toe["carried_from_N"] == 160 and toe["error"] == pytest.approx(8.85e-3, abs=1e-5)
    assert toe["error"] == pytest.approx(2 * (cross["toe_speed_at_target"] - e["levels"][2]["toe_speed_at_target"])
                                         + abs(toe["value"] - e["levels"][2]["toe_speed_at_target"]), rel=1e-9)
    finer_cfg = with_values(result.summary["config"], {"method": {"N": 640}, "mesh": {"refine": False},
                                                      "solver": {"ipopt": {"bound_relax_factor": 0.0, "mu_strategy": "adaptive",
                                                                           "mu_init": 1e-6, "bound_push": 1e-8, "bound_frac": 1e-8}},
                                                      "verify": {"second_order": False}})
    finer = solve_direct(finer_cfg, guess=refined_guess(result, 2))
    assert finer.solved
    finer_toe = finer.summary["kick"]["toe_speed_at_target"]
    assert finer_toe == pytest.approx(13.748892, abs=2e-5)
    assert abs(finer_toe - toe["value"]) <= toe["error"]  # the bar contains it (|d2| = 2.6e-4 alone did not)
    top = result.summary["sensitivities"]["parameters"][:3]
    assert [r["parameter"] for r in top] == ["strength.knee_extension_omega_max", "strength.hip_flexion_omega_max",
                                             "strength.hip_flexion_c"]
    assert top[0]["figure_per_percent"] == pytest.approx(0.07057, abs=1e-5)
