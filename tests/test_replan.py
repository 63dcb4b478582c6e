"""kickocp.replan: the re-planning NLP's derivatives, the RTI step against independent QP and NLP
solves, the plant against kickocp's simulation, the target motions, the closed loop, bad input.

Small meshes (offline N = 20, re-planning N = 8), no JIT: every test here runs in seconds.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from kickocp.config import apply_override, load_config
from kickocp.replan import targets
from kickocp.replan.loop import closed_loop, open_loop
from kickocp.replan.episode import run_once
from kickocp.replan.setup import build_setup
from kickocp.schema import ConfigError

NOMINAL = np.array([-1.0, 0.0, 0.1])


def small_config(**replan):
    cfg = load_config("configs/replan_front_jump.toml")
    for key, value in {"N": 8, "jit": False, "period": 0.01, **replan}.items():
        cfg = apply_override(cfg, f"replan.{key}={value!r}".replace("'", '"').replace("True", "true").replace("False", "false"))
    return cfg


@pytest.fixture(scope="module")
def setup():
    return build_setup(small_config())


def test_derivatives_against_finite_differences(setup):
    """The assembled J, gradient and the Hessian blocks (built from mapped stage functions) agree
    with central differences of f and g (and of the Lagrangian's gradient) at a perturbed plan."""
    from kickocp.replan.ocp import ReplanNLP

    nlp = ReplanNLP(setup.problem, setup.nlp.N, 2, "exact", False, setup.period, 0.005)
    rng = np.random.default_rng(3)
    w = setup.w0 * (1 + 0.01 * rng.standard_normal(setup.w0.size))
    lam = rng.standard_normal(nlp.ng)
    Hs, HN, grad, J, g, f = (np.asarray(ca.densify(v)) for v in nlp.linearisation(w, NOMINAL, lam))
    fg = nlp.functions
    h = 1e-6
    J_fd, grad_fd = np.zeros((nlp.ng, w.size)), np.zeros(w.size)
    for i in range(w.size):
        e = np.zeros(w.size)
        e[i] = h * max(1.0, abs(w[i]))
        fp, gp = fg(w + e, NOMINAL)
        fm, gm = fg(w - e, NOMINAL)
        J_fd[:, i] = (np.asarray(gp) - np.asarray(gm)).ravel() / (2 * e[i])
        grad_fd[i] = (float(fp) - float(fm)) / (2 * e[i])
    assert np.allclose(J, J_fd, rtol=1e-5, atol=1e-5 * np.abs(J).max())
    assert np.allclose(grad.ravel(), grad_fd, rtol=1e-5, atol=1e-7)
    # The Hessian of the Lagrangian: differences of its gradient grad f + J' lam, block by block.
    L = nlp.layout
    lag_grad = ca.Function("lg", [nlp.w, nlp.p], [ca.gradient(nlp.f + ca.dot(ca.DM(lam), nlp.g), nlp.w)])
    k = 2  # one interior stage block
    block = Hs[:, k * L.stage:(k + 1) * L.stage]
    cols = range(k * L.stage, (k + 1) * L.stage)
    fd = np.column_stack([(np.asarray(lag_grad(w + _unit(w, i, h), NOMINAL))
                           - np.asarray(lag_grad(w - _unit(w, i, h), NOMINAL))).ravel()
                          / (2 * h * max(1.0, abs(w[i]))) for i in cols])
    assert np.allclose(block, fd[k * L.stage:(k + 1) * L.stage], rtol=1e-4, atol=1e-6 * max(1.0, np.abs(block).max()))


def _unit(w, i, h):
    e = np.zeros(w.size)
    e[i] = h * max(1.0, abs(w[i]))
    return e


def test_rti_qp_against_an_independent_qp_solver(setup):
    """The QP the RTI hands HPIPM (structure-exploiting interior point) has the solution that
    qpOASES (dense active set) finds for the same data."""
    rti, nlp = setup.rti, setup.nlp
    rti.start(setup.w0, setup.lam0)
    x0 = setup.x_start.copy()
    rti.prepare(NOMINAL + [0.0, 0.0, 0.05], setup.window(0.0))
    qp = rti.qp_data()
    qp["lbx"][nlp.layout.x(0)] = qp["ubx"][nlp.layout.x(0)] = x0 - setup.w0[nlp.layout.x(0)]
    hpipm = np.asarray(rti.qp(**qp)["x"]).ravel()
    oracle = ca.conic("oracle", "qpoases", {"h": nlp.hessian_sparsity, "a": nlp.jacobian_sparsity},
                      {"printLevel": "none", "error_on_fail": True})
    reference = np.asarray(oracle(**qp)["x"]).ravel()
    assert np.max(np.abs(hpipm - reference)) <= 1e-5 * max(1.0, np.abs(reference).max())


def test_buffered_feedback_is_the_qp_called_on_dms(setup):
    """The controller's QP evaluated on preallocated buffers (kickocp.nlp.Buffered)
    gives the step that the same conic called on DMs gives, period after period (through
    CasADi's HPIPM interface a second evaluation on stale bindings returned the first solution)."""
    rti, L = setup.rti, setup.nlp.layout
    rti.start(setup.w0, setup.lam0)
    x = setup.x_start.copy()
    target = NOMINAL + [0.0, 0.0, 0.03]
    rti.prepare(target, setup.window(0.0))
    steps = []
    for k in range(3):
        qp = rti.qp_data()
        qp["lbx"][L.x(0)] = qp["ubx"][L.x(0)] = x - rti.w[L.x(0)]
        reference = np.asarray(rti.qp(**qp)["x"]).ravel()
        before = rti.w.copy()
        u = rti.feedback(x, target)
        steps.append(rti.w - before)
        assert np.max(np.abs(steps[-1] - reference)) <= 1e-10 * max(1.0, np.abs(reference).max())
        x = rti.predict(x, u, setup.period)
        rti.advance(setup.period, u, 1e-3)
        rti.prepare(target, setup.window(setup.period * (k + 1)))
    assert np.max(np.abs(steps[1] - steps[0])) > 0  # the periods' QPs differ: the check can fail


def test_rti_step_is_still_at_the_nlp_optimum(setup):
    """At Ipopt's optimum of the NLP (a KKT point), one SQP step of the RTI does not move: the
    same NLP, derivatives and multiplier convention on both sides."""
    target = NOMINAL + [0.0, 0.0, 0.05]
    setup.full.start(setup.w0, setup.lam0, setup.lam_x0)
    assert setup.full.solve(setup.x_start, target, setup.window(0.0))["success"]
    w_star = setup.full.w.copy()
    setup.rti.start(w_star, setup.full.lam)
    setup.rti.step(setup.x_start, target, setup.window(0.0))
    assert np.max(np.abs(setup.rti.w - w_star) / np.maximum(1.0, np.abs(w_star))) < 1e-5
    # and from the nominal plan, the RTI iterates approach the moved target's optimum
    setup.rti.start(setup.w0, setup.lam0)
    gaps = []
    for _ in range(6):
        setup.rti.step(setup.x_start, target, setup.window(0.0))
        states, _, _ = setup.nlp.layout.unpack(setup.rti.w)
        gaps.append(np.linalg.norm(np.asarray(setup.nlp.toe_position(states[-1])).ravel() - target))
    assert gaps[-1] < 1e-6


def test_plant_against_kickocp_simulate(setup):
    """The plant (CVODES) under held torques against kickocp.simulate's Gauss-Legendre order 6."""
    from kickocp.simulate import ReplayedTorque, simulate
    from kickocp.kicks.athlete_limits import build_model

    _, controls, T = setup.nlp.layout.unpack(setup.w0)
    h = T / len(controls)
    x, times, states = setup.x_start.copy(), [], []
    for k, u in enumerate(controls):
        ts, xs = setup.plant.hold(x, k * h, h, u)
        x = xs[-1]
    model = build_model(setup.cfg)
    nodes = h * np.arange(len(controls) + 1)
    s = ca.SX.sym("s")
    constant = ca.Function("constant", [s], [ca.SX(1)])  # a piecewise-constant basis: one coefficient
    torque = ReplayedTorque(nodes, controls[:, :, None], constant)
    sim = simulate(model, setup.x_start, torque, T, 1e-4, "gauss6")
    assert np.allclose(sim.state[-1], x, rtol=1e-7, atol=1e-7)


def test_target_motions():
    path = targets.jump(NOMINAL, [0.0, 0.0, 0.1], 0.2, 0.5)
    assert np.allclose(path(0.1999), NOMINAL) and np.allclose(path(0.2), NOMINAL + [0, 0, 0.1])
    path = targets.constant_velocity(NOMINAL, [0.1, 0.0, -0.2], 0.5)
    assert np.allclose(path(0.3), NOMINAL + 0.3 * np.array([0.1, 0.0, -0.2]))


def test_ornstein_uhlenbeck_statistics_and_seed():
    """Stationary standard deviation σ and autocorrelation exp(-lag/τ), from one long seeded path."""
    sigma, tau = 0.03, 0.05
    path = targets.ornstein_uhlenbeck(NOMINAL, [sigma, 0.0, sigma], tau, 100.0, seed=7, planar=True)
    x = path.positions[:, 0] - NOMINAL[0]
    n = len(x)
    assert abs(x.std() / sigma - 1) < 0.05  # 100 s / 0.05 s: about 2000 correlation times
    lag = int(tau / targets.OU_STEP)
    rho = np.corrcoef(x[: n - lag], x[lag:])[0, 1]
    assert abs(rho - math.exp(-1)) < 0.05
    assert np.all(path.positions[:, 1] == 0.0)  # planar: e2 stays
    again = targets.ornstein_uhlenbeck(NOMINAL, [sigma, 0.0, sigma], tau, 100.0, seed=7, planar=True)
    other = targets.ornstein_uhlenbeck(NOMINAL, [sigma, 0.0, sigma], tau, 100.0, seed=8, planar=True)
    assert np.array_equal(path.positions, again.positions) and not np.array_equal(path.positions, other.positions)


def test_integrated_ornstein_uhlenbeck_statistics_and_seed():
    """The OU-velocity target: its exact step against the closed-form moments of an integrated
    stationary OU velocity (autocovariance σ² e^{-|s|/τ} integrated twice), then one long seeded
    path's stationary velocity variance, velocity autocorrelation and position increment variance."""
    sigma, tau = 0.3, 0.01  # 20 s: 2000 correlation times of 10 samples each
    for dt in (targets.OU_STEP, 0.07):  # any step: V_0 stationary, the increment's moments closed-form
        a, b, cov = targets.integrated_ou_step(tau, dt)
        assert math.isclose(b * b + cov[0, 0], 2 * tau**2 * (dt / tau - 1 + math.exp(-dt / tau)), rel_tol=1e-9)
        assert math.isclose(b * a + cov[0, 1], tau * (1 - math.exp(-dt / tau)), rel_tol=1e-9)  # Cov(X_Δ - X_0, V_Δ)
        assert math.isclose(a * a + cov[1, 1], 1.0, rel_tol=1e-12)  # the velocity stays stationary
    path, v = targets.integrated_ornstein_uhlenbeck(NOMINAL, [sigma, 0.0, sigma], tau, 20.0, seed=7, planar=True)
    assert abs(v[:, 0].std() / sigma - 1) < 0.05 and abs(v[:, 2].std() / sigma - 1) < 0.05
    lag = int(tau / targets.OU_STEP)
    assert abs(np.corrcoef(v[:-lag, 0], v[lag:, 0])[0, 1] - math.exp(-1)) < 0.05
    x = path.positions[:, 0]
    for steps in (3, lag, 4 * lag):  # the position's increments over 3 ms, τ and 4τ
        h = steps * targets.OU_STEP
        expected = 2 * sigma**2 * tau**2 * (h / tau - 1 + math.exp(-h / tau))
        assert abs(np.var(x[steps:] - x[:-steps]) / expected - 1) < 0.1
    # the position is the velocity's integral (differentiable): its difference quotient over Δ is the
    # velocity to within E(V_s - V_0)² = 2σ²(1 - e^{-s/τ}) <= 2σ² s/τ averaged over the step: RMS <= σ √(Δ/τ)
    assert np.sqrt(np.mean((np.diff(x) / targets.OU_STEP - v[:-1, 0]) ** 2)) < sigma * math.sqrt(targets.OU_STEP / tau)
    assert np.all(path.positions[:, 1] == 0.0) and np.all(v[:, 1] == 0.0)
    again, _ = targets.integrated_ornstein_uhlenbeck(NOMINAL, [sigma, 0.0, sigma], tau, 20.0, seed=7, planar=True)
    other, _ = targets.integrated_ornstein_uhlenbeck(NOMINAL, [sigma, 0.0, sigma], tau, 20.0, seed=8, planar=True)
    assert np.array_equal(path.positions, again.positions) and not np.array_equal(path.positions, other.positions)


def test_ou_velocity_mean_prediction_against_euler_paths():
    """predict = "ou_mean" on the OU-velocity target: x + v τ (1 - e^{-T/τ}), the velocity estimated
    from the last two positions; checked against the mean of Euler-Maruyama continuations on a
    fine grid (not the exact sampler) from that position and velocity."""
    sigma, tau, T, dt = 0.3, 0.3, 0.1, 1e-4
    aim = targets.TargetPredictor("ou_mean", NOMINAL, tau, "velocity")
    velocity = np.array([0.4, 0.0, -0.25])
    seen = NOMINAL + [0.02, 0.0, 0.03]
    assert np.array_equal(aim(0.0, seen - 0.005 * velocity, T), seen - 0.005 * velocity)  # no velocity yet: as seen
    predicted = aim(0.005, seen, T)
    rng = np.random.default_rng(3)
    x, v = np.zeros((4000, 3)), np.tile(velocity, (4000, 1))
    for _ in range(int(round(T / dt))):
        x, v = x + v * dt, v - v / tau * dt + sigma * math.sqrt(2 * dt / tau) * rng.standard_normal(v.shape) * [1, 0, 1]
    sampled = seen + x.mean(axis=0)
    a = math.exp(-T / tau)
    stderr = sigma * math.sqrt(2 * tau * (T - 2 * tau * (1 - a) + 0.5 * tau * (1 - a * a)) / len(x))
    assert np.all(np.abs(predicted - sampled) < 4 * stderr + 1e-5)  # 1e-5 m: Euler's O(dt) bias of the mean
    assert np.max(np.abs(seen + velocity * T - sampled)) > 10 * stderr  # the straight-line extrapolation is not it


def test_study_counts_targets_beyond_the_reach_shell():
    """The study's reach figures: a run whose target ends outside the leg's reach shell (the
    law-of-cosines shell of kicks/athlete_reach.py, recomputed here from the config's segments)
    is out of the shell, and the hit rate within the shell counts the others only; with the
    workspace's distances, a target farther than the hit radius from it is out of reach."""
    from kickocp.kicks.athlete_limits import segment_parameters
    from kickocp.replan.study import _reach_figures

    cfg = load_config("configs/replan_front_random.toml")
    legs = segment_parameters(cfg)
    l1, l2 = legs.thigh.length, legs.distal.length
    far = l1 + l2  # knee_range reaches 0 (straight): the farthest toe distance
    near = math.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * math.cos(cfg["athlete"]["knee_range"][0]))
    rows = [{"target_from_hip_m": d} for d in (far + 0.01, far - 0.01, 1.0, near - 0.01)]
    figures = _reach_figures(cfg, rows, [False, True, False, False])
    assert np.allclose(figures["reach_m"], [near, far])
    assert figures["out_of_shell_rate"] == 0.5 and figures["hit_rate_within_shell"] == 0.5
    # with the workspace's distances (kickocp.replan.reach): out of reach beyond the hit radius
    radius = cfg["replan"]["hit_radius"]
    for row, outside, late in zip(rows, (0.0, 2 * radius, 0.5 * radius, 3 * radius), (0.0, 0.0, 0.0, 2 * radius)):
        row.update(target_outside_reach_m=outside, least_outside_reach_late_m=late)
    figures = _reach_figures(cfg, rows, [True, False, True, False])
    assert figures["out_of_reach_rate"] == 0.5 and figures["hit_rate_within_reach"] == 1.0
    assert figures["runs_within_reach"] == 2 and figures["out_of_reach_at_impact_only"] == 1


def test_csv_target(tmp_path):
    f = tmp_path / "target.csv"
    f.write_text("t,x,y,z\n0.0,-1.0,0.0,0.1\n0.2,-1.0,0.0,0.2\n")
    path = targets.from_csv(f)
    assert np.allclose(path(0.1), [-1.0, 0.0, 0.15]) and np.allclose(path(1.0), [-1.0, 0.0, 0.2])
    f.write_text("0.0,-1.0,0.0\n")
    with pytest.raises(ConfigError):
        targets.from_csv(f)
    f.write_text("0.2,-1,0,0.1\n0.1,-1,0,0.1\n")
    with pytest.raises(ConfigError):
        targets.from_csv(f)


def test_closed_loop_hits_where_the_open_loop_misses(setup):
    """The target jumps 10 cm: the re-planned kick still arrives, within the strength limits, and
    runs with the same seed (torque noise on) are identical."""
    runs = run_once(setup, baselines=False)
    assert runs["open_loop"].miss_m > 0.09
    assert runs["rti"].miss_m < 0.01
    assert runs["rti"].limits_honoured and runs["full_resolve" if "full_resolve" in runs else "rti"].limits_honoured
    noisy = build_setup(small_config(torque_noise=0.01, seed=3))
    a, b = run_once(noisy, baselines=False), run_once(noisy, baselines=False)
    assert np.array_equal(a["rti"].state, b["rti"].state) and a["rti"].miss_m == b["rti"].miss_m


@pytest.mark.parametrize("args, words", [
    (["--set", "replan.period=-1"], "replan.period"),
    (["--set", "replan.target_motion=\"spiral\""], "replan.target_motion"),
    (["--set", "replan.target_motion=\"csv\""], "replan.target_csv"),
    (["--set", "replan.target_motion=\"csv\"", "--set", "replan.target_csv=\"/nonexistent.csv\""], "cannot read"),
    (["--set", "replan.sensing_delay=0.0037"], "multiple of replan.period"),
    (["--runs", "-1"], "--runs"),
    pytest.param(["--set", "replan.hpipm={no_such_option=1}", "--set", "replan.jit=false", "--set", "method.N=10"], "replan.hpipm",
                 marks=pytest.mark.slow),  # found only once the set-up is built (3.6 CPU-s)
])
def test_bad_input_is_one_line_and_exit_2(args, words, capsys, tmp_path):
    from kickocp.cli import main

    code = main(["replan", "--config", "configs/replan_front_jump.toml", "--out", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1


def test_replan_refuses_a_thesis_kick(capsys, tmp_path):
    from kickocp.cli import main

    assert main(["replan", "--config", "configs/planar_front_kick.toml", "--out", str(tmp_path / "o")]) == 2
    assert "athlete kick" in capsys.readouterr().err


@pytest.mark.parametrize("replan", [{"sensing_delay": 0.02}, {"target_motion": "constant_velocity", "velocity": [0.0, 0.0, 0.2]}])
def test_delay_carried_forward_and_a_moving_target(replan):
    """A state two periods old, carried forward by the model under the commanded torques, still
    hits; so does a target moving at 0.2 m/s that the open loop misses by several cm."""
    runs = run_once(build_setup(small_config(**replan)), baselines=False)
    assert runs["rti"].miss_m < 0.01 < runs["open_loop"].miss_m


def test_envelope_projection_against_the_plant(setup):
    """Torques beyond the torque-velocity envelope, sent from moving states: the projected torque
    keeps every strength row at the plant's own states (CVODES, sampled every 0.25 ms, not the
    projection's RK4 samples) within the limit, is on it for the component it clipped (no more
    than needed), and a torque well inside is sent unchanged."""
    from kickocp.replan.envelope import EnvelopeProjection

    env = EnvelopeProjection(setup.problem)
    pc = setup.problem.mixed_path_constraints[0]
    box = setup.problem.control_bounds
    states, controls, _ = setup.nlp.layout.unpack(setup.w0)
    checked = 0
    for k in (3, 5, 7):  # mid-kick states of the offline plan, joints moving fast
        x = states[k]
        for push in ((1.3, 1.0), (1.0, 1.4), (-1.2, -1.2)):
            u = np.clip(controls[k] * np.array(push) + 40 * np.sign(push), box.lower * 1.5, box.upper * 1.5)
            sent, moved = env.project(x, u, 0.005)
            plant = type(setup.plant)(setup.problem, "cvodes", 0.00025)
            _, xs = plant.hold(x, 0.0, 0.005, sent)
            rows = np.asarray(pc.function.map(len(xs))(xs.T, np.repeat(sent[:, None], len(xs), axis=1))).T
            assert np.max(rows - pc.bounds.upper) <= 1e-6
            assert np.all(sent <= box.upper + 1e-9) and np.all(sent >= box.lower - 1e-9)
            if moved:
                checked += 1
                rows_u = np.asarray(pc.function.map(len(xs))(xs.T, np.repeat(u[:, None], len(xs), axis=1))).T
                assert np.max(rows_u - pc.bounds.upper) > 0 or np.any(u > box.upper) or np.any(u < box.lower)
                # tight: some row, or the box, within twice the margin of the limit
                on_row = np.max(rows - pc.bounds.upper) > -3 * env.margin
                on_box = np.any(np.isclose(sent, box.upper)) or np.any(np.isclose(sent, box.lower))
                assert on_row or on_box
    assert checked >= 5
    inside = 0.5 * controls[3]
    sent, moved = env.project(states[3], inside, 0.005)
    assert not moved and np.array_equal(sent, inside)


def test_limit_check_measures_the_applied_torque(setup):
    """The loop's check is not trivially true: a torque 1 % of T0 past the isometric limit, or past
    the torque-velocity row, reads as that excess."""
    from kickocp.replan.loop import limit_excess

    states, controls, _ = setup.nlp.layout.unpack(setup.w0)
    box = setup.problem.control_bounds
    u = controls.copy()
    u[0, 0] = box.upper[0] * 1.01  # at rest: the row is the box there
    assert limit_excess(setup, states[:-1], u) == pytest.approx(0.01, rel=1e-9)
    assert limit_excess(setup, states[:-1], controls) <= 1e-6


def test_ou_mean_prediction_against_sampled_paths():
    """The controller's aim under replan.predict = "ou_mean" is the OU process's conditional mean:
    checked against the average of many sampled continuations (targets.ornstein_uhlenbeck's own
    exact sampler) from one seen offset."""
    sigma, tau, T = 0.03, 0.1, 0.06
    aim = targets.TargetPredictor("ou_mean", NOMINAL, tau)
    seen = NOMINAL + [0.04, 0.0, -0.025]
    a = math.exp(-targets.OU_STEP / tau)
    rng = np.random.default_rng(11)
    x = np.tile(seen - NOMINAL, (4000, 1))
    for _ in range(int(round(T / targets.OU_STEP))):
        x = a * x + sigma * math.sqrt(1 - a * a) * rng.standard_normal(x.shape) * [1, 0, 1]
    sampled = NOMINAL + x.mean(axis=0)
    stderr = sigma / math.sqrt(len(x))
    assert np.all(np.abs(aim(0.0, seen, T) - sampled) < 4 * stderr)
    assert np.array_equal(targets.TargetPredictor("none", NOMINAL, tau)(0.0, seen, T), seen)
    velocity = targets.TargetPredictor("velocity", NOMINAL, tau)
    velocity(0.0, NOMINAL, T)
    assert np.allclose(velocity(0.01, NOMINAL + [0.0, 0.0, 0.002], 0.05), NOMINAL + [0.0, 0.0, 0.012])


def test_softened_terminal_set(setup):
    """The softened QP (an unsolvable step re-solved with the miss penalised) is the equality QP's
    cost plus W |r + J_e dz_N|², checked on random steps against the residual and Jacobian rows
    computed here; at a reachable target HPIPM's solution of it is qpOASES's and it is the equality
    step up to the penalty's O(1/W) miss; at a target out of reach (2 m away) the equality QP is
    infeasible for qpOASES while the softened one solves (HPIPM's miss within 5 % of qpOASES's),
    the toe's linearised end closer to the target."""
    rti, nlp, L = setup.rti, setup.nlp, setup.nlp.layout
    rows, tail = nlp.end_rows, slice(L.N * L.stage, L.nw)
    oracle = ca.conic("oracle_soft", "qpoases", {"h": nlp.hessian_sparsity, "a": nlp.jacobian_sparsity},
                      {"printLevel": "none", "error_on_fail": False})
    rng = np.random.default_rng(5)
    for offset, reachable in (([0.0, 0.0, 0.05], True), ([-2.0, 0.0, 0.5], False)):
        rti.start(setup.w0, setup.lam0)
        rti.prepare(NOMINAL + offset, setup.window(0.0))
        qp = rti.qp_data()
        qp["lbx"][L.x(0)] = qp["ubx"][L.x(0)] = 0.0
        soft = rti._softened(qp)
        J = np.asarray(ca.densify(qp["a"]))
        r = -qp["lba"][rows]
        H, Hs = np.asarray(ca.densify(qp["h"])), np.asarray(ca.densify(soft["h"]))
        g, gs = np.asarray(qp["g"]).ravel(), np.asarray(soft["g"]).ravel()
        for _ in range(3):
            d = rng.standard_normal(L.nw)
            added = 0.5 * d @ (Hs - H) @ d + (gs - g) @ d
            W = rti.miss_weight
            assert added == pytest.approx(W * np.sum((r + J[rows] @ d) ** 2) - W * np.sum(r ** 2), rel=1e-8)
        assert np.all(J[rows][:, :tail.start] == 0)  # the terminal rows see z_N only
        x_soft = np.asarray(rti.qp(**soft)["x"]).ravel()
        status = str(rti.qp.stats()["return_status"])
        reference = np.asarray(oracle(**soft)["x"]).ravel()
        assert oracle.stats()["success"]
        end_miss = np.linalg.norm(r + J[rows] @ x_soft)
        if reachable:
            assert status == "0"
            assert np.max(np.abs(x_soft - reference)) <= 1e-4 * max(1.0, np.abs(reference).max())
            x_eq = np.asarray(rti.qp(**qp)["x"]).ravel()
            assert rti.qp.stats()["success"] and end_miss < 1e-4
            assert np.linalg.norm(x_soft - x_eq) < 1e-2 * np.linalg.norm(x_eq)
        else:  # HPIPM (speed mode) may stop at its iteration limit (status 1, used as it is): near the oracle's miss
            assert status in ("0", "1")
            assert end_miss <= 1.05 * np.linalg.norm(r + J[rows] @ reference) + 1e-4
            assert end_miss < 0.9 * np.linalg.norm(r)
            oracle(**qp)
            assert not oracle.stats()["success"]


def test_replan_animation_draws_the_moving_target(setup, tmp_path):
    """DIR/replan.html (written offline, no server): the leg's foot keys are the plant's toe at
    every sample, the target's keys its path as the loop saw it (the 10 cm jump included), and
    the page holds the target's whole track."""
    from kickocp.replan.run import animate
    from kickocp.viz.html import read_commands

    runs = run_once(setup, baselines=False)
    rti = runs["rti"]
    path = animate(tmp_path / "replan.html", setup, runs, {})
    assert path.exists()
    commands = read_commands(path)
    objects = {c["path"].rsplit("/", 1)[-1]: c for c in commands if c["type"] == "set_object"}
    assert "moving_target" in objects and "target_track" in objects
    attributes = objects["target_track"]["object"]["geometries"][0]["data"]["attributes"]
    track = np.frombuffer(attributes["position"]["array"].data, dtype=np.float32).reshape(-1, 3)
    assert np.allclose(track, rti.target, atol=1e-6)
    clips = {a["path"].rsplit("/", 1)[-1]: a["clip"]["tracks"] for c in commands if c["type"] == "set_animation"
             for a in c["animations"]}
    target_keys = np.array([k["value"] for k in clips["moving_target"][0]["keys"]])[: len(rti.t)]
    assert np.allclose(target_keys, rti.target)
    assert np.ptp(target_keys[:, 2]) == pytest.approx(0.1, abs=1e-9)  # the jump is drawn
    toe = np.asarray(setup.nlp.toe_position.map(len(rti.t))(rti.state.T)).T
    foot_keys = np.array([k["value"] for k in clips["foot"][0]["keys"]])[: len(rti.t)]
    assert np.allclose(foot_keys, toe, atol=1e-9)


def test_doc_tables_are_the_scripts_rendering():
    """docs/replan.md's measured block is scripts/replan_tables.py's rendering of the figures kept
    in docs/replan_figures.json (copied from the runs' replan.json files): no number typed by hand."""
    import json
    from pathlib import Path

    from script_module import load_script

    script = load_script("replan_tables")
    figures = json.loads(script.FIGURES.read_text())
    assert {"front_jump", "roundhouse_jump", "front_random", "front_random_position"} <= set(figures)
    assert script.render(figures) in Path(script.DOC).read_text()
