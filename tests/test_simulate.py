"""Forward simulation: energy, unit rotors, replays of solved kicks, the CLI."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import kickocp
from kickocp import lie
from kickocp.cli import main
from kickocp.models import PlanarFrontKick
from kickocp.result import load
from kickocp.simulate import ConstantTorque, configuration_blocks, initial_state, run, simulate
from shared_solves import shared_solve
from standin_models import HeavySymmetricTop, SpatialLeg

ROOT = Path(__file__).resolve().parent.parent
CHAOTIC_START = np.array([math.pi / 2, 0.0, 0.0, 0.0])


def windows(t, values, parts=5):
    """max |value| over each of ``parts`` equal windows of the horizon."""
    edges = np.linspace(t[0], t[-1], parts + 1)
    return [np.max(np.abs(values[(t >= a) & (t <= b)])) for a, b in zip(edges[:-1], edges[1:])]


# --- configuration layout ------------------------------------------------------------------------
def test_blocks_of_the_planar_and_spatial_models():
    assert [b.kind for b in configuration_blocks(PlanarFrontKick())] == ["angle", "angle"]
    blocks = configuration_blocks(SpatialLeg())
    assert [(b.kind, b.start, b.size) for b in blocks] == [("rotor", 0, 4), ("angle", 4, 1)]


def test_blocks_reject_coordinates_that_are_not_the_rotor():
    class Conjugated(SpatialLeg):
        def rotors(self, q):
            return [lie.qconj(q[0:4]), lie.planar_rotor(q[4])]

    with pytest.raises(ValueError, match="not its rotor quaternion"):
        configuration_blocks(Conjugated())


# --- energy -----------------------------------------------------------------------------------------
def test_gauss6_conserves_energy_on_the_chaotic_planar_case_short():
    sim = simulate(PlanarFrontKick(), CHAOTIC_START, ConstantTorque([0.0, 0.0]), 10.0, 0.01, "gauss6")
    assert sim.failure is None
    assert np.max(np.abs(sim.energy_error)) < 1e-10
    assert np.max(np.abs(sim.work)) == 0.0  # no torque, no work
    assert np.ptp(sim.state[:, 0]) > 1.0  # the leg really fell and swung


@pytest.mark.slow
def test_issue_criterion_chaotic_planar_over_100():
    """Gauss6 at step 0.005 keeps |ΔH| < 1e-10 on [0, 100]; RK4 at the same step drifts."""
    model, zero = PlanarFrontKick(), ConstantTorque([0.0, 0.0])
    gauss = simulate(model, CHAOTIC_START, zero, 100.0, 0.005, "gauss6")
    rk4 = simulate(model, CHAOTIC_START, zero, 100.0, 0.005, "rk4")
    gauss_max, rk4_windows = np.max(np.abs(gauss.energy_error)), windows(rk4.t, rk4.energy_error)
    assert gauss_max < 1e-10
    assert max(rk4_windows) > 1000 * gauss_max
    assert rk4_windows[-1] > 3 * rk4_windows[0]  # secular drift, not a bounded oscillation
    assert abs(rk4.energy_error[-1]) > 1000 * abs(gauss.energy_error[-1])


@pytest.mark.parametrize("convention", ["joint", "thesis"])
def test_energy_balance_under_a_constant_torque(convention):
    """H(t) - H(0) equals the integrated power of the torques (the work), to 1e-10."""
    model = PlanarFrontKick(torque_convention=convention)
    sim = simulate(model, np.zeros(4), ConstantTorque([0.4, -0.3]), 10.0, 0.01, "gauss6")
    H = sim.energy_error + sim.work  # H(x) - H(x0)
    assert np.ptp(H) > 0.1 and np.ptp(sim.work) > 0.1
    assert np.max(np.abs(sim.energy_error)) < 1e-10


# --- the quaternion path ------------------------------------------------------------------------------
def roundhouse_start():
    """The initial state of configs/uncontrolled_roundhouse.toml (read as TOML, no model needed)."""
    raw = tomllib.loads((ROOT / "configs" / "uncontrolled_roundhouse.toml").read_text())["simulate"]
    return np.array(raw["initial_configuration"] + raw["initial_momentum"]), raw


def test_unit_norm_kept_without_projection_on_the_spatial_leg():
    x0, _ = roundhouse_start()
    zero = ConstantTorque(np.zeros(4))
    gauss = simulate(SpatialLeg(), x0, zero, 10.0, 0.01, "gauss6")
    rk4 = simulate(SpatialLeg(), x0, zero, 10.0, 0.01, "rk4")
    assert gauss.failure is None
    assert np.max(gauss.unit_norm_error) < 1e-13
    assert np.max(rk4.unit_norm_error) > 1e-11  # the check can fail: RK4 does not keep |q|
    assert np.max(np.abs(gauss.energy_error)) < 1e-10
    # Genuinely 3-D: the thigh leaves its initial vertical plane y = 0.
    thigh = np.array([np.asarray(lie.rotate(x[:4], [0.0, 0.0, -1.0])).ravel() for x in gauss.state])
    assert np.ptp(thigh[:, 1]) > 0.5


@pytest.mark.slow
def test_unit_norm_on_the_spatial_leg_over_100():
    x0, raw = roundhouse_start()
    sim = simulate(SpatialLeg(), x0, ConstantTorque(np.zeros(4)), raw["t_end"], raw["step"], raw["integrator"])
    assert sim.failure is None
    assert np.max(sim.unit_norm_error) < 1e-13


def test_heavy_top_invariants():
    """Independent checks of the quaternion path: the symmetric top's three invariants."""
    top = HeavySymmetricTop()
    x0 = np.concatenate([np.asarray(lie.exp([0.3, 0.2, 0.0])).ravel(), [0.1, 0.0, 2.0]])
    sim = simulate(top, x0, ConstantTorque(np.zeros(3)), 20.0, 0.01, "gauss6")
    vertical = [float(lie.rotate(x[:4], x[4:])[2]) for x in sim.state]  # e3 · (R π)
    assert np.max(np.abs(sim.energy_error)) < 1e-12
    assert np.max(np.abs(sim.state[:, 6] - x0[6])) < 1e-13  # π3: a linear invariant
    assert np.ptp(vertical) < 1e-10
    assert np.max(sim.unit_norm_error) < 1e-13
    assert np.ptp(sim.state[:, 1]) > 0.1  # it precesses and nutates


@pytest.mark.slow
def test_uncontrolled_roundhouse_config(tmp_path):
    code = main(["simulate", "--config", str(ROOT / "configs" / "uncontrolled_roundhouse.toml"), "--out", str(tmp_path), "-q"])
    assert code == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["unit_norm_error_max"] < 1e-13
    assert summary["energy_error_max"] < 1e-9


# --- replays of solved kicks --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def planar_solutions():
    cfg = kickocp.load_config(ROOT / "configs" / "planar_front_kick.toml")
    out = {}
    for method, N in [("collocation", 20), ("collocation", 40), ("ms", 20)]:
        c = kickocp.apply_override(kickocp.apply_override(cfg, f"method.name={method}"), f"method.N={N}")
        out[method, N] = shared_solve(c)
        assert out[method, N].solved
    return out


@pytest.mark.parametrize("key", [("collocation", 20), ("collocation", 40), ("ms", 20)])
def test_replay_reaches_the_end_set_within_the_transcription_accuracy(planar_solutions, key):
    solved = planar_solutions[key]
    sim_cfg = kickocp.apply_override(solved.config, "simulate.step=0.002")
    replay = run(sim_cfg, solved).summary
    N, defect = solved.summary["N"], solved.summary["max_defect"]
    # The transcription's accuracy: its per-interval defect against CVODES, summed over the intervals.
    assert replay["terminal_miss"] <= N * defect
    assert replay["node_deviation_max"] <= N * defect
    assert replay["energy_error_max"] < 1e-10  # energy balance with the replayed torques' work


def test_replay_miss_shrinks_at_the_collocation_order(planar_solutions):
    misses = [run(kickocp.apply_override(planar_solutions["collocation", N].config, "simulate.step=0.002"),
                  planar_solutions["collocation", N]).summary["terminal_miss"] for N in (20, 40)]
    assert misses[1] < misses[0] / 2**4  # Radau degree 3: order 5 in the cost, at least 4 here


@pytest.mark.slow
def test_replay_of_an_indirect_result_is_piecewise_linear_between_its_samples():
    """An indirect result has no transcription: its torques are samples of the extremal's
    closed-form control, replayed linearly in between. The miss is then second order in the
    sample spacing: halving the samples multiplies it by about 4 (measured 2.8e-6 with all 2001)."""
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["name"] = "indirect"
    extremal = shared_solve(cfg)
    assert extremal.solved and "interval_controls" not in extremal.arrays
    step = f"simulate.step={extremal.final_time / 2000!r}"
    misses = []
    for every in (1, 2):
        arrays = dict(extremal.arrays, t_control=extremal["t_control"][::every], control=extremal["control"][::every])
        replay = run(kickocp.apply_override(extremal.config, step), kickocp.Result(extremal.summary, arrays)).summary
        assert replay["energy_error_max"] < 1e-10 and "piecewise linear" in replay["torque_input"]
        misses.append(replay["terminal_miss"])
    assert misses[0] < 1e-5
    assert 3 < misses[1] / misses[0] < 5


# --- the CLI --------------------------------------------------------------------------------------------
def write_config(tmp_path, text):
    path = tmp_path / "sim.toml"
    path.write_text(text)
    return str(path)


def test_cli_simulate_writes_a_result(tmp_path):
    cfg = write_config(tmp_path, '[simulate]\nt_end = 2.0\nstep = 0.01\ninitial_configuration = [1.5707963267948966, 0.0]\n')
    assert main(["simulate", "--config", cfg, "--out", str(tmp_path / "out"), "-q", "--set", "simulate.integrator=rk4"]) == 0
    result = load(tmp_path / "out")
    s = result.summary
    assert s["status"] == "simulated" and s["integrator"] == "rk4" and s["steps"] == 200
    assert s["energy_error_max"] == pytest.approx(np.max(np.abs(result["energy_error"])))
    assert s["unit_norm_error_max"] == 0.0  # no quaternion in the planar model
    assert "terminal_miss" not in s
    assert result["state"].shape == (201, 4) and result["hamiltonian"].shape[0] == 201
    assert result["knee_position"].shape == (201, 3)


def test_cli_replay_reports_the_miss(tmp_path, planar_solutions):
    planar_solutions["ms", 20].save(tmp_path / "solved")
    cfg = write_config(tmp_path, "[simulate]\nstep = 0.005\n")
    assert main(["simulate", "--config", cfg, "--out", str(tmp_path / "replay"), "--controls", str(tmp_path / "solved"), "-q"]) == 0
    s = load(tmp_path / "replay").summary
    assert s["terminal_miss"] <= 20 * s["replayed_max_defect"]
    assert s["final_time"] == pytest.approx(planar_solutions["ms", 20].final_time)


@pytest.mark.parametrize("text, message", [
    ("[simulate]\ninitial_configuration = [1.0]\n", "expected 2 numbers"),
    ("[simulate]\nconstant_torque = [1.0, 2.0, 3.0]\n", "expected 2 numbers"),
    ("[simulate]\nintegrator = 'euler'\n", "must be one of"),
    ("[simulate]\ninitial_momentum = 'fast'\n", "a list of numbers"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    assert main(["simulate", "--config", write_config(tmp_path, text), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_cli_missing_controls_folder_is_bad_input(tmp_path, capsys):
    cfg = write_config(tmp_path, "[simulate]\n")
    assert main(["simulate", "--config", cfg, "--controls", str(tmp_path / "nothing")]) == 2
    assert "cannot use --controls" in capsys.readouterr().err


def test_initial_quaternion_is_normalised():
    sim_cfg = kickocp.resolve({})["simulate"] | {"initial_configuration": [2.0, 0.0, 0.0, 0.0, 0.1]}
    x0 = initial_state(SpatialLeg(), sim_cfg)
    assert np.allclose(x0[:5], [1.0, 0.0, 0.0, 0.0, 0.1]) and np.all(x0[5:] == 0)
