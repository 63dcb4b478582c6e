"""``kickocp export --samples result``: the OpenSim export from the result alone (issue 20).

The coordinate map built from a result's geometry block (its joints and ``control_force``) with
the body velocities the solve saved must be the one built from the model (CasADi's velocities
and generalized forces, rebuilt from the saved config): checked here against it. And the export
must not load CasADi, the config or the families (a fresh process, as plot and animate are
checked in tests/test_result_schema.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from kickocp.export.coordinates import CoordinateMap
from kickocp.export.motion import result_motion
from kickocp.kicks import build_model
from kickocp.spec import as_spec

CASES = {  # small meshes: the maps are compared at whatever states the result has
    "planar_thesis_torques": {"problem": "planar_front_kick", "method": {"N": 12}, "model": {"torque_convention": "thesis"},
                              "verify": {"max_defect": 0.05}},
    "roundhouse": {"problem": "roundhouse_kick", "method": {"N": 12}, "verify": {"max_defect": 0.05}},
}


@pytest.fixture(scope="module", params=sorted(CASES))
def solved(request, shared_solve):
    result = shared_solve(CASES[request.param])
    assert result.solved
    return result


@pytest.mark.parametrize("rotor_joint", ["gimbal", "ball"])
def test_the_geometry_map_is_the_models(solved, rotor_joint):
    model = build_model(as_spec(solved.config))
    by_model = CoordinateMap(model, rotor_joint=rotor_joint)
    by_geometry = CoordinateMap(rotor_joint=rotor_joint, geometry=solved.geometry)
    assert by_geometry.coordinate_names == by_model.coordinate_names and by_geometry.joints == by_model.joints
    states, velocities = solved["state"], solved["velocities"]
    for got, want in zip(by_geometry.to_opensim(states, velocities), by_model.to_opensim(states)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    controls = np.random.default_rng(4).normal(size=(len(states), model.nu))
    np.testing.assert_allclose(by_geometry.generalized_forces(states, controls),
                               by_model.generalized_forces(states, controls), rtol=0, atol=1e-12)
    q = states[3, : model.nq]
    np.testing.assert_allclose(by_geometry.speed_matrix(q), by_model.speed_matrix(q), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="momenta"):
        by_geometry.from_opensim(*by_model.to_opensim(states))


def test_the_result_motion_is_the_results_samples(solved):
    motion = result_motion(solved)
    assert np.array_equal(motion.t, solved["t"]) and np.array_equal(motion.state, solved["state"])
    assert np.array_equal(motion.knee, solved["knee_position"]) and np.array_equal(motion.toe, solved["foot_position"])
    # Radau points end each interval: the torque at node k >= 1 is the sample there, exactly
    t_control, control = solved["t_control"], solved["control"]
    for k in (1, 5, len(motion.t) - 1):
        i = int(np.argmin(np.abs(t_control - motion.t[k])))
        assert abs(t_control[i] - motion.t[k]) < 1e-12
        np.testing.assert_allclose(motion.control[k], control[i], rtol=0, atol=1e-12)


NO_CASADI = """
import sys
from kickocp.cli import main
code = main(["export", sys.argv[1], "--opensim", sys.argv[2], "--samples", "result"])
heavy = sorted(m for m in sys.modules if m.split(".")[0] == "casadi" or m in ("kickocp.config", "kickocp.kicks", "kickocp.simulate"))
assert not heavy, heavy
print("exit", code)
"""


def test_export_of_a_saved_result_never_loads_casadi(solved, tmp_path):
    from kickocp.export.opensim import opensim_available

    folder = solved.save(tmp_path / "kick")
    proc = subprocess.run([sys.executable, "-c", NO_CASADI, str(folder), str(tmp_path / "out")], capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.returncode == 0, proc.stderr[-3000:]
    if opensim_available():  # the four files written, on the result's own samples
        assert proc.stdout.split()[-1] == "0", proc.stderr[-3000:]
        assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["controls.sto", "kinematics.mot", "leg.osim",
                                                                         "markers.trc"]
        assert f"{len(solved['t'])} samples" in proc.stdout
    else:  # refused in one line (exit 2), still without CasADi
        assert proc.stdout.split()[-1] == "2" and "pip install 'kickocp[opensim]'" in proc.stderr


def _with_replay(result):
    """A copy of a loaded (shared) result with the dense replay a solve saves (kickocp.replay)."""
    from kickocp.replay import defer
    from kickocp.result import Result

    return defer(Result(dict(result.summary), dict(result.arrays))).complete()


def test_the_dense_replay_is_the_simulators_step_for_step(solved):
    """Batched into one call, the replay must be kickocp.simulate.simulate's integration bit for
    bit (the same Gauss-6 steps), and the saved velocities and generalized forces the model's."""
    from kickocp.replay import default_spacing, dense_replay
    from kickocp.simulate import ReplayedTorque, simulate

    model = build_model(as_spec(solved.config))
    replay = dense_replay(solved, model)
    t = solved["t"]
    h = t[1] - t[0]
    step = h / max(1, int(np.ceil(h / default_spacing(t[-1]) * (1 - 1e-12))))
    sim = simulate(model, solved["state"][0], ReplayedTorque.from_result(solved), float(t[-1]), step, "gauss6")
    assert np.array_equal(replay["replay_t"], sim.t) and np.array_equal(replay["replay_state"], sim.state)
    assert list(replay["replay_node_indices"]) == list(sim.node_indices)
    by_model = CoordinateMap(model)
    states, controls = replay["replay_state"], replay["replay_control"]
    assert np.array_equal(replay["replay_velocities"], np.asarray(model.velocities.map(len(states))(states.T)).T)
    rows = [0, len(states) // 2, len(states) - 1]
    forces = by_model.generalized_forces(states[rows], controls[rows])
    assert np.array_equal(by_model.opensim_forces(states[rows], replay["replay_generalized_force"][rows]), forces)


NO_CASADI_DEFAULT = """
import sys
from kickocp.cli import main
code = main(["export", sys.argv[1], "--opensim", sys.argv[2]])
heavy = sorted(m for m in sys.modules if m.split(".")[0] == "casadi" or m in ("kickocp.config", "kickocp.kicks", "kickocp.simulate"))
assert not heavy, heavy
print("exit", code)
"""


def test_the_default_export_reads_the_saved_replay_without_casadi(solved, tmp_path):
    """The default export (the replayed torques) of a result saved with its replay never loads
    CasADi, and writes the same files to the last digit as one replayed now on the model (a
    result saved without it: an earlier kickocp's, which still exports)."""
    from kickocp.export.opensim import opensim_available
    from kickocp.result import REPLAY_ARRAYS

    from kickocp.folders import trajectory_digest

    with_replay = _with_replay(solved)
    assert all(name in with_replay.arrays for name in REPLAY_ARRAYS)
    # --init and --controls name their folders by the digest: the replay leaves it as it was
    assert trajectory_digest(with_replay) == trajectory_digest(solved)
    folder = with_replay.save(tmp_path / "kick")
    proc = subprocess.run([sys.executable, "-c", NO_CASADI_DEFAULT, str(folder), str(tmp_path / "out")],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.returncode == 0, proc.stderr[-3000:]
    if not opensim_available():
        assert proc.stdout.split()[-1] == "2" and "pip install 'kickocp[opensim]'" in proc.stderr
        return
    assert proc.stdout.split()[-1] == "0", proc.stderr[-3000:]
    from kickocp.cli import main
    from kickocp.result import load

    old = load(folder)
    old.arrays = {k: v for k, v in old.arrays.items() if k not in REPLAY_ARRAYS}
    old.save(tmp_path / "old")
    assert main(["export", str(tmp_path / "old"), "--opensim", str(tmp_path / "old_out")]) == 0
    for name in ("leg.osim", "kinematics.mot", "controls.sto", "markers.trc"):
        assert (tmp_path / "out" / name).read_bytes() == (tmp_path / "old_out" / name).read_bytes(), name
