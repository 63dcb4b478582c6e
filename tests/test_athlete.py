"""The athlete kicks (docs/model.md §7): config checks, conventions, the default solve, limits on the saved
trajectory at a fine sampling, and agreement of collocation and multiple shooting."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kickocp.config import ConfigError, load_config, resolve, with_values
from kickocp.kicks import build_model, build_problem
from kickocp.result import load
from kickocp import solve
from shared_solves import shared_solve

CONFIGS = ["athlete_front_kick", "athlete_front_kick_min_time", "athlete_roundhouse_kick", "athlete_roundhouse_kick_min_time"]
M, H, G = 70.0, 1.75, 9.81
#: docs/model.md §7's table, written out here: c (male), ω_max per direction.
SPEC_LIMITS = {"hip_flexion": (0.113, 8.9), "hip_extension": (0.161, 6.5), "knee_extension": (0.163, 20.0),
               "knee_flexion": (0.087, 26.6), "hip_abduction": (0.075, 8.9), "hip_adduction": (0.075, 8.9),
               "hip_internal_rotation": (0.042, 8.9), "hip_external_rotation": (0.042, 8.9)}
#: (control = velocity index, positive direction, negative direction)
PLANAR = [(0, "hip_flexion", "hip_extension"), (1, "knee_extension", "knee_flexion")]
ROUNDHOUSE = [(0, "hip_abduction", "hip_adduction"), (1, "hip_flexion", "hip_extension"),
              (2, "hip_internal_rotation", "hip_external_rotation"), (3, "knee_extension", "knee_flexion")]


def cfg_of(name, **changes):
    """A shipped config in the torque formulation on its coarse mesh (the tests of the torques as
    controls, the limits as constraints); ``activation_cfg`` for the shipped formulation."""
    base = {"strength": {"formulation": "torque"}, "mesh": {"refine": False}}
    for section, values in changes.items():
        base[section] = {**base.get(section, {}), **values}
    return with_values(load_config(f"configs/{name}.toml"), base)


def torque_solve(name):
    """``kickocp.solve`` of ``cfg_of(name)`` (the torque formulation on one mesh), once per test run:
    for the roundhouse kicks the shipped config as it is (the session's default solve), for the
    front kicks (shipped in the activation formulation, refined) a solve of its own."""
    return shared_solve(cfg_of(name))


def activation_cfg(name, **changes):
    return with_values(load_config(f"configs/{name}.toml"), changes)


def test_every_shipped_athlete_config_builds_with_the_reference_athlete():
    for name in CONFIGS:
        cfg = cfg_of(name)
        assert (cfg["athlete"]["mass"], cfg["athlete"]["stature"], cfg["athlete"]["sex"]) == (M, H, "male")
        problem = build_problem(cfg)
        assert problem.mixed_path_constraints, name
        hip_flexion_T0 = problem.control_bounds.upper[0 if "front" in name else 1]
        assert hip_flexion_T0 == pytest.approx(0.113 * M * G * H, rel=1e-12)


@pytest.mark.parametrize("changes,match", [
    ({"kick": {"target": [-1.0, 0.2, 0.1]}}, "e2 = 0"),
    ({"athlete": {"sex": "other"}}, "sex"),
    ({"athlete": {"mass": 5.0}}, "mass"),
    ({"athlete": {"hip_range": [0.1, 2.6]}}, "hanging start"),
    ({"kick": {"objective": "fastest"}}, "objective"),
    ({"strength": {"knee_flexion_omega_max": 0.0}}, "omega_max"),
    ({"athlete": {"thigh_radii": [0.1, 0.1, 0.5]}}, "triangle"),
])
def test_bad_athlete_input_is_one_line(changes, match):
    with pytest.raises(ConfigError, match=match):
        build_problem(cfg_of("athlete_front_kick", **changes))


def _knee_after(cfg, torque_index, sign=1.0, dt=1e-3):
    """Knee displacement from rest after a short push of one hip torque component (explicit
    Euler; the knee, not the toe: the shank lags behind a pushed thigh)."""
    model, problem = build_model(cfg), build_problem(cfg)
    x = -np.asarray(problem.initial.residual(np.zeros(model.nx))).ravel()  # the start state
    u = np.zeros(model.nu)
    u[torque_index] = sign * 50.0
    knee = lambda x: np.asarray(model.world_points(x[: model.nq])[0]).ravel()  # noqa: E731
    p0 = knee(x)
    for _ in range(50):
        x = x + dt * np.asarray(model.dynamics(x, u)).ravel()
    return knee(x) - p0


def test_torque_signs_follow_spec_7():
    planar = cfg_of("athlete_front_kick")
    assert _knee_after(planar, 0)[0] < 0  # hip flexion: the knee goes forward (-e1)
    round_ = cfg_of("athlete_roundhouse_kick")
    assert _knee_after(round_, 1)[0] < 0  # about e2: flexion, forward
    assert _knee_after(round_, 0)[1] > 0  # about e1: abduction, to the right (lateral for the right leg)
    # Knee extension from a flexed knee swings the toe forward: push a flexed leg.
    model, problem = build_model(planar), build_problem(planar)
    x = np.array([0.0, -1.0, 0.0, 0.0])
    v = np.asarray(model.dynamics(x, [0.0, 50.0])).ravel()
    assert v[3] > np.asarray(model.dynamics(x, [0.0, 0.0])).ravel()[3]  # positive μ drives β̇ up: extension


def test_positive_hip_torque_about_the_thigh_axis_is_internal_rotation():
    """docs/athlete.md: about the thigh's e3, + is internal rotation. Physically, for a right leg
    hanging with the knee flexed (the foot behind the knee), an internal rotation of the hip turns
    the thigh's front toward the midline (-e2), so the foot, behind the knee, swings out laterally
    (+e2): seen from above, the knee-to-foot direction turns counterclockwise about +e3 (up)."""
    model = build_model(cfg_of("athlete_roundhouse_kick"))
    x0 = np.zeros(model.nx)
    x0[0], x0[4] = 1.0, -1.2  # thigh hanging (identity), knee flexed 1.2 rad, at rest
    points = lambda x: [np.asarray(p).ravel() for p in model.world_points(x[: model.nq])]  # noqa: E731
    knee0, foot0 = points(x0)
    assert foot0[0] > 0.5  # the flexed shank puts the foot behind the knee (+e1: forward is -e1)
    for sign in (1.0, -1.0):
        x, u = x0.copy(), np.zeros(model.nu)
        u[2] = sign * 20.0
        for _ in range(50):  # explicit Euler, 50 ms
            x = x + 1e-3 * np.asarray(model.dynamics(x, u)).ravel()
        knee, foot = points(x)
        before, after = (foot0 - knee0)[:2], (foot - knee)[:2]
        turn = before[0] * after[1] - before[1] * after[0]  # (before x after) . e3
        assert sign * turn > 0  # internal (+): counterclockwise seen from above
        assert sign * (foot - foot0)[1] > 0.02  # the foot swings out laterally (+e2) by centimetres
        assert abs((foot - foot0)[1]) > 3 * abs((foot - foot0)[0])  # sideways, not forward or back
        assert sign * np.asarray(model.velocities(x)).ravel()[2] > 0  # and the thigh spins about its e3


def _reintegrated_limit_use(directory, joints, samples=30):
    """max over a fine re-integration of τ_s/T0 + ω_s/ω_max and τ_s/T0, from trajectory.npz alone
    (with scipy, the controls piecewise constant as saved, T0 from docs/model.md §7's c M g H)."""
    result = load(directory)
    cfg = result.summary["config"]
    model = build_model(cfg)
    with np.load(Path(directory) / "trajectory.npz") as a:
        t, state, u = a["t"], a["state"], a["interval_controls"][:, :, 0]
    joints = PLANAR if model.nq == 2 else ROUNDHOUSE
    worst = -np.inf
    for k in range(len(t) - 1):
        f = lambda _, x: np.asarray(model.dynamics(x, u[k])).ravel()  # noqa: E731
        sol = solve_ivp(f, (t[k], t[k + 1]), state[k], rtol=1e-10, atol=1e-10, t_eval=np.linspace(t[k], t[k + 1], samples))
        for x in sol.y.T:
            w = np.asarray(model.velocities(x)).ravel()
            for i, pos, neg in joints:
                for sign, name in ((1, pos), (-1, neg)):
                    c, omega_max = SPEC_LIMITS[name]
                    T0 = c * M * G * H
                    worst = max(worst, sign * u[k, i] / T0 + sign * w[i] / omega_max, sign * u[k, i] / T0)
    return worst


@pytest.fixture(scope="module")
def front_kick(tmp_path_factory):
    out = tmp_path_factory.mktemp("front")
    result = torque_solve("athlete_front_kick")
    result.save(out)
    return result, out


def test_default_front_kick_solves_with_the_summary_keys(front_kick):
    result, _ = front_kick
    assert result.solved
    k = result.summary["kick"]
    for key in ("toe_speed_at_target", "peak_toe_speed", "time_of_impact", "peak_hip_speed", "peak_knee_extension_speed",
                "knee_extension_at_impact_percent", "limit_use"):
        assert key in k
    assert set(k["limit_use"]) == {"hip_flexion", "hip_extension", "knee_extension", "knee_flexion"}
    assert k["time_of_impact"] == pytest.approx(result.final_time)
    assert result.summary["best_start"] and len(result.summary["local_optima"]) >= 1
    # the toe on the target, from the saved positions
    toe = np.asarray(result.arrays["toe_position"])[-1]
    assert np.allclose(toe, [-1.0, 0.0, 0.1], atol=1e-8)
    assert 10 < k["toe_speed_at_target"] < 20


def test_torque_limits_hold_on_the_saved_front_kick_at_a_fine_sampling(front_kick):
    _, out = front_kick
    worst = _reintegrated_limit_use(out, PLANAR)
    # The limits are enforced at both ends and the collocation points of every interval; in
    # between the joint speed is smooth, so the excess is O(h²): measured 1.8e-4 at N = 40.
    assert 0.999 <= worst <= 1 + 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("name", CONFIGS)
def test_collocation_and_multiple_shooting_agree_on_each_optimum(name, tmp_path):
    col = torque_solve(name)
    ms = solve(cfg_of(name, method={"name": "ms"}), init=col)  # the same optimum, by the other transcription
    assert col.solved and ms.solved
    assert ms.cost == pytest.approx(col.cost, rel=1e-3)
    assert ms.final_time == pytest.approx(col.final_time, rel=1e-3)
    ms.save(tmp_path)
    assert _reintegrated_limit_use(tmp_path, None) <= 1 + 1e-2  # ms holds them at the nodes only


def test_athlete_figures_plot_the_kick_inside_its_envelope(front_kick):
    from kickocp.viz.athlete import envelope_figure, toe_speed_figure

    result, _ = front_kick
    fig = toe_speed_figure(result)
    speed = fig.axes[0].lines[0].get_ydata()
    assert np.allclose(speed, np.linalg.norm(result.arrays["toe_velocity"], axis=1))
    fig = envelope_figure(result)
    for ax, (i, pos, neg) in zip(fig.axes, PLANAR):
        upper, lower, kick = ax.lines[:3]
        w, tau = kick.get_xdata(), kick.get_ydata()
        cp, wp = SPEC_LIMITS[pos]
        cn, wn = SPEC_LIMITS[neg]
        T0p, T0n = cp * M * G * H, cn * M * G * H
        # at the torque samples (the nodes, piecewise-constant torques) the limits hold to the solver's tolerance
        assert np.all(tau <= T0p * np.minimum(1, 1 - w / wp) + 1e-6 * T0p)
        assert np.all(tau >= -T0n * np.minimum(1, 1 + w / wn) - 1e-6 * T0n)
        assert np.max(tau - T0p * np.minimum(1, 1 - w / wp)) > -1e-3 * T0p  # on the limit somewhere


def test_time_effort_objective_is_t1_plus_the_normalised_effort():
    result = solve(cfg_of("athlete_front_kick", kick={"objective": "time_effort", "start": "guess"}))
    assert result.solved
    t, u = np.asarray(result.arrays["t"]), np.asarray(result.arrays["interval_controls"])[:, :, 0]
    T0 = np.array([SPEC_LIMITS["hip_flexion"][0], SPEC_LIMITS["knee_extension"][0]]) * M * G * H
    effort = 0.5 * np.sum(np.diff(t)[:, None] * (u / T0) ** 2)  # piecewise-constant torques
    assert result.cost == pytest.approx(result.final_time + effort, rel=1e-9)
    assert np.allclose(result.arrays["toe_position"][-1], [-1.0, 0.0, 0.1], atol=1e-8)


def test_gravity_does_not_change_the_measured_strength():
    a = build_problem(cfg_of("athlete_front_kick")).control_bounds.upper
    b = build_problem(cfg_of("athlete_front_kick", athlete={"g": 1.62})).control_bounds.upper
    assert np.array_equal(a, b)


def test_report_of_an_iterate_cvodes_cannot_integrate_falls_back_to_the_nodes(front_kick, monkeypatch):
    import kickocp.transcriptions._sampling as sampling

    result, _ = front_kick
    problem = build_problem(result.summary["config"])

    def diverged(*args, **kwargs):
        raise RuntimeError("CVODES: too much work")

    monkeypatch.setattr(sampling, "dense_trajectory", diverged)
    k = problem.report(result.arrays)
    assert k["samples_per_interval"] == 0
    assert k["toe_speed_at_target"] == pytest.approx(result.summary["kick"]["toe_speed_at_target"], rel=1e-12)


def test_the_pointed_foot_is_drawn_at_the_distal_end(front_kick):
    """The stick figure and the meshcat scene draw the foot: de Leva's foot length back from the
    toe along the distal segment, in the scene a box in the shank's group ending at the toe."""
    from kickocp.viz.figures import kick_diagram
    from kickocp.viz.kinematics import track_from_result
    from kickocp.viz.scene import _quat_matrix, kick_commands
    from kickocp.viz.kinematics import limb_orientations

    result, _ = front_kick
    track = track_from_result(result)
    length, side = track.foot_box
    assert length == pytest.approx(0.2581 * H / 1.741, rel=1e-12)  # de Leva's male foot
    assert 0.05 < side < 0.12 and length < track.shank_length
    # the ankle is on the distal segment, the foot's length from the toe
    np.testing.assert_allclose(np.linalg.norm(track.foot - track.ankle, axis=1), length, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(track.ankle - track.knee, axis=1), track.shank_length - length,
                               rtol=0, atol=1e-6)
    fig = kick_diagram(result)
    assert "pointed foot" in [line.get_label() for line in fig.axes[0].get_lines()]
    commands = kick_commands(track)
    box = next(c for c in commands if c.get("path", "") == "/meshcat/kick/shank/pointed_foot")
    (geometry,) = box["object"]["geometries"]
    assert (geometry["width"], geometry["height"], geometry["depth"]) == pytest.approx((side, side, length))
    shank_cylinder = next(c for c in commands if c.get("path", "") == "/meshcat/kick/shank")
    assert shank_cylinder["object"]["geometries"][0]["height"] == pytest.approx(track.shank_length - length)  # to the ankle
    # the box's far end, placed by the shank's final pose, is the toe
    shank = _quat_matrix(limb_orientations(track.knee, track.foot)[-1])
    shank[:3, 3] = track.knee[-1]
    offset = np.array(box["object"]["object"]["matrix"]).reshape(4, 4).T
    far_end = shank @ offset @ np.array([0.0, 0.0, -length / 2, 1.0])
    np.testing.assert_allclose(far_end[:3], track.foot[-1], rtol=0, atol=1e-6)


def test_kickocp_plot_draws_every_figure_of_an_athlete_front_kick(front_kick, tmp_path):
    """The Eq. 3.1 lift is of the thesis's leg: an athlete's front kick (no [model]) skips it
    instead of stopping the whole plot with a KeyError."""
    from kickocp.viz.figures import plot_results

    result, _ = front_kick
    written = plot_results([result], ["front"], tmp_path, announce=lambda *a: None)
    stems = {p.stem for p in written}
    assert {"fig3_4_kick_diagram", "toe_speed", "torque_envelopes"} <= stems
    assert "fig3_6_kick3d_eq3_1" not in stems and all(p.stat().st_size > 0 for p in written)


def test_animation_limbs_have_the_athletes_proportions(front_kick):
    from kickocp.viz.kinematics import track_from_result
    from kickocp.viz.scene import kick_commands

    result, _ = front_kick
    track = track_from_result(result)
    # de Leva's longitudinal radii: I3 = m (0.149 L)² for the thigh, a solid cylinder has m r²/2
    L = 0.4222 * H / 1.741
    assert track.radii[0] == pytest.approx(np.sqrt(2) * 0.149 * L, rel=1e-12)
    assert track.thigh_length == pytest.approx(L, rel=1e-9)
    assert (round(100 * track.radii[0], 1), round(100 * track.radii[1], 1)) == (8.9, 6.0)  # docs/athlete.md
    thigh = next(c for c in kick_commands(track) if c.get("path", "").endswith("/thigh") and "target" not in c["path"])
    (geometry,) = thigh["object"]["geometries"]
    assert geometry["radiusTop"] == pytest.approx(track.radii[0]) and geometry["height"] == pytest.approx(L, rel=1e-9)


def test_roundhouse_guess_local_coordinates_are_lie_log_row_by_row():
    """The roundhouse transcription's guess in local coordinates (RotorChart.local, numpy, all points
    at once: what makes the strength sensitivities' 24 transcriptions cheap) is kickocp.lie's
    qconj/qmul/log in CasADi, point by point, bit for bit; small angles and q_w < 0 included."""
    from kickocp import lie
    from kickocp.integrators._group import RotorChart

    problem = build_problem(load_config("configs/athlete_roundhouse_kick.toml"))
    chart = RotorChart(problem)
    rng = np.random.default_rng(7)
    bases, states = rng.normal(size=(40, problem.nx)), rng.normal(size=(40, problem.nx))
    states[::3, :4] = bases[::3, :4] + 1e-7 * rng.normal(size=(14, 4))  # near the base: the small-angle branch
    states[1, :4] = bases[1, :4]  # the identity
    for x in (bases, states):
        x[:, :4] /= np.linalg.norm(x[:, :4], axis=1, keepdims=True)
    expected = np.zeros((40, chart.nz))
    for r in range(40):
        expected[r, :3] = np.asarray(lie.log(lie.qmul(lie.qconj(bases[r, :4]), states[r, :4]))).ravel()
        expected[r, 3:] = states[r, chart.other_index]
    assert np.array_equal(chart.local(bases, states), expected)
    assert np.array_equal(chart.local(bases[0], states[:1]), expected[:1])  # one base for every row
