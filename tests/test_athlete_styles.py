"""The roundhouse's kick styles (kickocp/athlete_starts.py ROUNDHOUSE_STYLES): the chamber pose of
a style, the guess through it, the stop rule and the one-line description of each optimum. No
solves here (the default strategy's outcome is pinned by tests/test_athlete_table.py, slow)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kickocp.athlete_starts import ROUNDHOUSE_STYLES, _described, styles_until_no_gain
from kickocp.config import load_config
from kickocp.kicks import build_model
from kickocp.kicks.athlete_guess import athlete_guess, end_pose, thigh_rotor


def _rotation(q):  # scipy's quaternions are scalar-last; kickocp's scalar-first
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


@pytest.mark.parametrize("direction", [(0.0, 0.7, 0.7), (-0.6, 0.8, 0.2), (0.0, 0.0, -1.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)])
@pytest.mark.parametrize("twist", [0.0, 0.8, -1.3])
def test_thigh_rotor_points_the_thigh_and_twists_it_about_itself(direction, twist):
    u = np.asarray(direction) / np.linalg.norm(direction)
    q = thigh_rotor(direction, twist)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    R = _rotation(q)
    assert R.apply([0.0, 0.0, -1.0]) == pytest.approx(u, abs=1e-12)  # body e3 is the thigh's axis, hanging = -e3
    # The twist turns the thigh's cross-section about its own axis: body e1 turned by `twist` about u.
    untwisted = _rotation(thigh_rotor(direction, 0.0))
    e1, e1_twisted = untwisted.apply([1.0, 0.0, 0.0]), R.apply([1.0, 0.0, 0.0])
    angle = math.atan2(np.dot(np.cross(e1, e1_twisted), -u), np.dot(e1, e1_twisted))
    assert angle == pytest.approx(twist, abs=1e-12)


@pytest.fixture(scope="module")
def roundhouse():
    cfg = load_config("configs/athlete_roundhouse_kick.toml")
    model = build_model(cfg)
    return model, cfg, np.asarray(end_pose(model, cfg))


@pytest.mark.parametrize("style", ROUNDHOUSE_STYLES[::2], ids=[s[0] for s in ROUNDHOUSE_STYLES[::2]])
def test_a_styles_guess_passes_its_chamber_pose_and_ends_on_the_target(roundhouse, style):
    model, cfg, pose = roundhouse
    _, _, chamber, t1, via = style
    g = athlete_guess(model, cfg, chamber=chamber, t1=t1, via=via)
    mid = len(g.s) // 2
    assert g.s[mid] == pytest.approx(0.5)
    knee, toe = (np.asarray(p).ravel() for p in model.world_points(g.state[mid, :5]))
    u = np.asarray(via[0]) / np.linalg.norm(via[0])
    assert knee / np.linalg.norm(knee) == pytest.approx(u, abs=1e-9)  # the thigh along the style's direction
    assert np.linalg.norm(g.state[:, :4], axis=1) == pytest.approx(1.0, abs=1e-12)
    assert g.state[0, :5] == pytest.approx([1.0, 0, 0, 0, 0], abs=1e-12)  # from rest, hanging
    _, toe_end = model.world_points(g.state[-1, :5])
    assert np.asarray(toe_end).ravel() == pytest.approx(cfg["kick"]["target"], abs=1e-6)
    assert abs(pose[:4] @ g.state[-1, :4]) == pytest.approx(1.0, abs=1e-12)  # the end pose's rotor (either sign)
    assert g.final_time == t1


class _Run:
    def __init__(self, cost, solved=True):
        self.cost, self.solved = cost, solved


def _ran(costs_by_style, patience, first=-15.0):
    runs, tried = [("guess", _Run(first))], []
    for style in styles_until_no_gain(runs, list(costs_by_style), patience):
        tried.append(style)
        runs.append((style, _Run(*costs_by_style[style])))
    return tried


def test_the_styles_stop_after_patience_styles_in_a_row_without_a_cheaper_optimum():
    styles = {"a": (-15.0,), "b": (-16.0,), "c": (-16.0,), "d": (-15.5,), "e": (-17.0,)}
    assert _ran(styles, 2) == ["a", "b", "c", "d"]  # b gains; c (the same optimum again) and d do not
    assert _ran(styles, 1) == ["a"]
    assert _ran(styles, 3) == list(styles)
    # A failed solve is no gain, whatever its cost.
    assert _ran({"a": (-20.0, False), "b": (-14.0,)}, 2) == ["a", "b"]
    assert _ran({"a": (-20.0, False), "b": (-14.0,), "c": (-30.0,)}, 2) == ["a", "b"]


def test_each_optimum_is_described_by_its_first_start_and_the_toes_impact_velocity():
    entries = [{"start": "guess", "description": "the plain swing", "toe_speed": 15.331, "toe_velocity": [-5.2, -15.3, 0.7]},
               {"start": "side chamber", "description": "thigh to the side", "toe_speed": 16.164,
                "toe_velocity": [3.4, -16.2, -1.8]},
               {"start": "min_time optimum", "description": "the min_time optimum", "toe_speed": 15.331, "toe_velocity": None}]
    optimum = {"cost": -16.16, "starts": ["min_time optimum", "side chamber"]}
    out = _described(optimum, entries)
    assert out["starts"] == ["side chamber", "min_time optimum"]  # in the order they ran
    assert out["description"] == ("side chamber: thigh to the side, toe 16.164 m/s at impact "
                                  "(forward -3.4, to the right -16.2, up -1.8 m/s)")
    assert _described({"starts": ["min_time optimum"]}, entries)["description"] == \
        "min_time optimum: the min_time optimum, toe 15.331 m/s at impact"


def test_torques_of_a_torque_result_become_the_activations_that_give_them():
    """kickocp.kicks.athlete_limits.torque_activations (a torque-formulation result as a start of
    the activation formulation) against the formulation's own torque map activation_torque."""
    from kickocp.config import with_values
    from kickocp.kicks.athlete_limits import activation_torque, joints_of, strength_limits, torque_activations
    from kickocp.problem import InitialGuess

    cfg = with_values(load_config("configs/athlete_roundhouse_kick.toml"), {"strength": {"formulation": "activation"}})
    model = build_model(cfg)
    rng = np.random.default_rng(3)
    n = 12
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    state = np.hstack([q, rng.uniform(-2.0, 0.0, (n, 1)), rng.normal(scale=0.3, size=(n, model.nx - 5))])  # joint speeds within the envelopes
    tau_of = activation_torque(model, joints_of(cfg["problem"]), strength_limits(cfg))
    inside = rng.uniform(-0.95, 0.95, (n, model.nu))
    torques = np.asarray(tau_of.map(n)(state.T, inside.T)).T  # torques inside the envelope at each state
    s = np.linspace(0.0, 1.0, n)
    a = torque_activations(model, cfg, InitialGuess(s, state, s, torques, 0.4)).control
    assert a == pytest.approx(inside, abs=1e-9)
    beyond = torque_activations(model, cfg, InitialGuess(s, state, s, 10 * torques + 1e4, 0.4)).control
    assert np.all(beyond == 1.0)  # above every envelope: the envelope's top
    torque_cfg = with_values(cfg, {"strength": {"formulation": "torque"}})
    assert torque_activations(model, torque_cfg, InitialGuess(s, state, s, torques, 0.4)).control is torques


def test_styles_in_batches_run_what_the_sequential_rule_runs():
    """``width`` styles solved at once (the Dask workers'), the stop rule on their results in order:
    the styles kept are the sequential strategy's, a style past the stop solved and dropped."""
    from kickocp.athlete_starts import styles_in_batches

    costs = {"a": (-15.0,), "b": (-16.0,), "c": (-16.0,), "d": (-15.5,), "e": (-17.0,)}
    for width in (1, 2, 3, 5):
        runs, batches, kept = [("guess", _Run(-15.0))], [], []
        for style, result in styles_in_batches(runs, list(costs), 2, width,
                                               lambda styles: batches.append(styles) or [_Run(*costs[s]) for s in styles]):
            kept.append(style)
            runs.append((style, result))
        assert kept == _ran(costs, 2) == ["a", "b", "c", "d"]
        assert [s for b in batches for s in b] == list(costs)[:len([s for b in batches for s in b])]  # in order, each once
        assert len(batches) == -(-4 // width)  # ceil(4 / width) batches reach the stop at d


@pytest.mark.slow  # a local Dask cluster of 2 workers (its start-up about 10 s of CPU) and the front kick's N = 40 strategy twice
def test_the_strategy_on_dask_workers_is_the_sequential_one():
    from kickocp.config import load_config, with_values
    from kickocp.methods import solve
    from kickocp.studies.parallel_starts import solve_on_workers

    cfg = with_values(load_config("configs/athlete_front_kick.toml"), {"mesh": {"refine": False}})
    sequential, parallel = solve(cfg), solve_on_workers(cfg, workers=2)
    assert parallel.solved and parallel.cost == pytest.approx(sequential.cost, abs=1e-12)
    assert [e["start"] for e in parallel.summary["starts"]] == [e["start"] for e in sequential.summary["starts"]]
    assert [e["cost"] for e in parallel.summary["starts"]] == pytest.approx([e["cost"] for e in sequential.summary["starts"]],
                                                                             abs=1e-12)
    assert parallel.summary["sensitivities"]["parameters"][0]["parameter"] == \
        sequential.summary["sensitivities"]["parameters"][0]["parameter"]
