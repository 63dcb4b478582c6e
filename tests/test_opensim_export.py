"""The OpenSim export: the coordinate mapping (against scipy and finite differences), and the
exported model and motion checked by OpenSim's own mechanics (skipped without opensim).

OpenSim runs in its own process (kickocp/export/opensim_worker.py says why); the results are
small-N solves of the shipped configs, solved once per session.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kickocp import load_config, solve
from kickocp.config import apply_override
from kickocp.export.coordinates import (GROUND_FROM_WORLD, CoordinateMap, matrix_from_quaternion, matrix_from_xyz,
                                        quaternion_from_matrix, xyz_from_matrix, xyz_rate_matrix)
from kickocp.export.opensim import opensim_importable
from kickocp.kicks import build_model, build_problem

needs_opensim = pytest.mark.skipif(not opensim_importable(),
                                   reason="needs opensim, which does not import here: pip install '.[opensim]' to run the OpenSim checks")


def test_the_opensim_skip_says_how_to_run_the_checks():
    """Under `pip install '.[dev]'` these checks skip; the reason pytest prints names the extra."""
    assert "pip install '.[opensim]'" in needs_opensim.kwargs["reason"]


def _config(name, N):
    cfg = apply_override(load_config(f"configs/{name}.toml"), f"method.N={N}")
    return apply_override(cfg, "method.refine_from=0") if name == "roundhouse_kick" else cfg


@pytest.fixture(scope="module")
def results(shared_solve):
    """Saved and loaded (as kickocp export reads them), once per test run for every pytest-xdist
    worker that runs this module's tests (tests/shared_solves.py); read-only."""
    out = {}
    for name, N in (("planar_front_kick", 30), ("roundhouse_kick", 30), ("planar_front_kick_thesis", 30)):
        out[name] = shared_solve(_config(name, N))
        assert out[name].solved
    return out


def _random_states(model, rng, n=20):
    q = rng.normal(size=(n, model.nq))
    if model.nq == 5:
        q[:, :4] /= np.linalg.norm(q[:, :4], axis=1, keepdims=True)
    return np.hstack([q, rng.normal(size=(n, model.nv))])


# --- the mapping, without OpenSim -----------------------------------------------------------------
def test_xyz_angles_are_scipy_intrinsic_xyz(rng):
    for _ in range(50):
        angles = rng.uniform(-3, 3, 3) * np.array([1, 0.5, 1])
        R = matrix_from_xyz(angles)
        assert np.allclose(R, Rotation.from_euler("XYZ", angles).as_matrix(), atol=1e-14)
        assert np.allclose(matrix_from_xyz(xyz_from_matrix(R)), R, atol=1e-13)


def test_quaternion_matrix_round_trip_against_scipy(rng):
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = matrix_from_quaternion(q)
        assert np.allclose(R, Rotation.from_quat(np.roll(q, -1)).as_matrix(), atol=1e-14)
        assert np.allclose(quaternion_from_matrix(R, near=q), q, atol=1e-14)


def test_rate_matrix_is_the_body_rate_of_the_angles(rng):
    """e = J ċ against Rᵀ Ṙ by central differences."""
    h = 1e-6
    for _ in range(20):
        c, cdot = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        Rdot = (matrix_from_xyz(c + h * cdot) - matrix_from_xyz(c - h * cdot)) / (2 * h)
        W = matrix_from_xyz(c).T @ Rdot
        assert np.allclose([W[2, 1], W[0, 2], W[1, 0]], xyz_rate_matrix(c) @ cdot, atol=1e-8)


def test_ground_is_y_up_and_a_rotation():
    assert np.allclose(GROUND_FROM_WORLD @ GROUND_FROM_WORLD.T, np.eye(3)) and np.isclose(np.linalg.det(GROUND_FROM_WORLD), 1)
    assert np.allclose(GROUND_FROM_WORLD @ [0, 0, 1], [0, 1, 0])  # kickocp's up is OpenSim's Y


@pytest.mark.parametrize("problem", ["planar_front_kick", "roundhouse_kick"])
@pytest.mark.parametrize("rotor_joint", ["gimbal", "ball"])
def test_states_round_trip_and_power_is_kept(problem, rotor_joint, rng):
    cfg = _config(problem, 10)
    model = build_model(cfg)
    cmap = CoordinateMap(model, rotor_joint=rotor_joint)
    states = _random_states(model, rng)
    coords, speeds = cmap.to_opensim(states)
    back = cmap.from_opensim(coords, speeds, near=states)
    assert np.max(np.abs(back - states)) < 1e-12
    # forces conjugate to the speeds: the same power as kickocp's torques on its body rates
    controls = rng.normal(size=(len(states), model.nu))
    forces = cmap.generalized_forces(states, controls)
    power = np.asarray(model.power.map(len(states))(states.T, controls.T)).ravel()
    assert np.allclose(np.sum(forces * speeds, axis=1), power, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("rotor_joint", ["gimbal", "ball"])
def test_body_forces_invert_the_exported_forces(rotor_joint, rng):
    """checks.body_forces (CasADi, OpenSim's forces back to kickocp's at a state) against the
    export's own numpy map forces_of (F = Pᵀ f): the round trip is the identity, and it keeps the
    power against the speeds of to_opensim."""
    import casadi as ca

    from kickocp.export.checks import body_forces

    model = build_model(_config("roundhouse_kick", 10))
    cmap = CoordinateMap(model, rotor_joint=rotor_joint)
    q, F = ca.SX.sym("q", model.nq), ca.SX.sym("F", model.nv)
    back = ca.Function("back", [q, F], [body_forces(cmap, q, F)])
    states = _random_states(model, rng)
    for x in states:
        forces = rng.normal(size=model.nv)
        f = np.asarray(back(x[: model.nq], forces)).ravel()
        assert np.max(np.abs(cmap.forces_of(x[: model.nq], f) - forces)) < 1e-12
        _, speeds = cmap.to_opensim(x[None, :])
        v = np.asarray(model.velocities(x)).ravel()
        assert abs(forces @ speeds[0] - f @ v) < 1e-12 * (1 + np.abs(forces) @ np.abs(speeds[0]))


# --- OpenSim's own mechanics on the exported files ----------------------------------------------------
def _export(results, problem, tmp_path, **kw):
    from kickocp.export import to_opensim

    return to_opensim(results[problem], tmp_path / problem, **kw)


@needs_opensim
@pytest.mark.parametrize("problem,rotor_joint", [  # the quick tier keeps one OpenSim model check
    ("planar_front_kick", "gimbal"), pytest.param("roundhouse_kick", "gimbal", marks=pytest.mark.slow),
    pytest.param("roundhouse_kick", "ball", marks=pytest.mark.slow)])
def test_opensim_model_matches_kickocp(results, problem, rotor_joint, tmp_path, rng):
    """Positions of knee and toe, total mass, centre of mass, mass matrix, the thigh's rotation and
    angular velocity (the joints' conventions, measured in OpenSim) at the result's nodes and at
    random states, to 1e-12."""
    from kickocp.export.checks import model_agreement

    export = _export(results, problem, tmp_path, rotor_joint=rotor_joint)
    result = results[problem]
    nodes = result["state"].copy()
    if problem == "roundhouse_kick":  # the solved rotors are unit to 1e-13; OpenSim normalises
        nodes[:, :4] /= np.linalg.norm(nodes[:, :4], axis=1, keepdims=True)
    for states in (_random_states(export.model_map.model, rng), nodes):
        got = model_agreement(export, states)
        for key in ("knee", "toe", "total_mass", "com", "mass_matrix", "thigh_rotation", "thigh_angular_velocity",
                    "round_trip"):
            assert got[key] < 1e-12, (key, got[key])
    assert np.max(np.abs(got["markers"]["knee"] - result["knee_position"])) < 1e-12
    assert np.max(np.abs(got["markers"]["toe"] - result["foot_position"])) < 1e-12


@needs_opensim
@pytest.mark.parametrize("problem", ["planar_front_kick", pytest.param("roundhouse_kick", marks=pytest.mark.slow),
                                     pytest.param("planar_front_kick_thesis", marks=pytest.mark.slow)])
def test_opensim_inverse_dynamics_recovers_the_torques(results, problem, tmp_path):
    """The thesis torque convention too: its actuators carry the generalized forces (γ - μ, μ)."""
    from kickocp.export.checks import inverse_dynamics_agreement

    got = inverse_dynamics_agreement(_export(results, problem, tmp_path))
    assert got["relative_rms"] < 0.01, got["rms_error"]


@needs_opensim
@pytest.mark.slow
def test_opensim_inverse_dynamics_misreads_a_ball_joint(results, tmp_path):
    """Why the roundhouse hip is a CustomJoint: on a BallJoint OpenSim's inverse dynamics takes the
    angles' rates for the speeds, and misses the torques by more than their size."""
    from kickocp.export.checks import inverse_dynamics_agreement

    got = inverse_dynamics_agreement(_export(results, "roundhouse_kick", tmp_path, rotor_joint="ball"))
    assert got["relative_rms"] > 0.5


@pytest.mark.slow
@needs_opensim
@pytest.mark.parametrize("problem", ["planar_front_kick", "roundhouse_kick"])
def test_opensim_forward_simulation_reaches_the_final_state(results, problem, tmp_path):
    """Driven by the exported controls (piecewise linear), OpenSim ends where kickocp's motion
    ends, within twice kickocp's own prediction of the interpolation error, which is second order:
    halving the spacing divides the miss by about 4. Exactly where the prediction of what OpenSim
    interpolates says (the forces, not the torques, linear: the athlete test says why), to 1e-3 of
    the miss; measured at 8e-3 and 4e-3: 5.7e-10 and 3.9e-10 of 1.1e-4 and 2.9e-5 (planar),
    1.5e-10 and 2.8e-10 of 3.6e-4 and 1.0e-4 (roundhouse, whose miss is 0.91 of the torques-linear
    prediction at both spacings)."""
    from kickocp.export.checks import forward_agreement, interpolation_error, opensim_interpolation_error

    misses, spacings = [], []
    for step in (8e-3, 4e-3):
        export = _export(results, problem, tmp_path / str(step), max_step=step)
        predicted = interpolation_error(export)["state_error"]
        got = forward_agreement(export, export.motion.state[-1])
        assert got["state_error"] < 2 * predicted, (got["state_error"], predicted)
        forces_linear = opensim_interpolation_error(export)
        assert np.max(np.abs(got["state"] - forces_linear["state"])) < 1e-3 * forces_linear["state_error"]
        misses.append(got["state_error"])
        spacings.append(export.motion.t[1] - export.motion.t[0])
    second_order = (spacings[0] / spacings[1]) ** 2  # about 3.6: the spacings are about 0.0075 and 0.004
    assert 0.8 * second_order < misses[0] / misses[1] < 1.25 * second_order, (misses, spacings)


@needs_opensim
def test_export_cli_writes_the_four_files(results, tmp_path):
    from kickocp.cli import main
    from kickocp.export.files import read_storage

    source = results["roundhouse_kick"].save(tmp_path / "kick")
    assert main(["export", str(source), "--opensim", str(tmp_path / "out")]) == 0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["controls.sto", "kinematics.mot", "leg.osim", "markers.trc"]  # no temporary files left
    labels, data = read_storage(tmp_path / "out" / "kinematics.mot")
    assert labels == ["time", "hip_rx", "hip_ry", "hip_rz", "knee_angle"]
    assert "inDegrees=no" in (tmp_path / "out" / "kinematics.mot").read_text()
    assert np.allclose(np.diff(data[:, 0]), data[1, 0], rtol=1e-9)  # a uniform grid
    assert abs(data[-1, 0] - results["roundhouse_kick"].final_time) < 1e-12
    # the markers are the motion's knee and foot positions (kickocp's outputs), every digit
    from kickocp.config import resolve
    from kickocp.export.trajectory import uniform_motion

    motion = uniform_motion(results["roundhouse_kick"], build_model(resolve(results["roundhouse_kick"].config)))
    trc = np.loadtxt(tmp_path / "out" / "markers.trc", skiprows=6)
    world = trc[:, 2:] @ np.kron(np.eye(2), GROUND_FROM_WORLD)  # ground -> kickocp's world
    assert np.max(np.abs(world[:, :3] - motion.knee)) < 1e-15 and np.max(np.abs(world[:, 3:] - motion.toe)) < 1e-15


def test_export_without_opensim_is_one_line(results, tmp_path, monkeypatch, capsys):
    from kickocp import cli
    from kickocp.export import opensim as export_opensim

    monkeypatch.setattr(export_opensim, "opensim_available", lambda: False)
    source = results["planar_front_kick"].save(tmp_path / "kick")
    assert cli.main(["export", str(source), "--opensim", str(tmp_path / "out")]) == 2
    assert "pip install 'kickocp[opensim]'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@needs_opensim
def test_one_opensim_process_answers_every_request_and_survives_a_failed_one(results, tmp_path, monkeypatch):
    """kickocp.export.opensim's worker serves the requests of a process one after another: a failed
    request is its caller's RuntimeError and the next is answered by the same process, which reads
    the caller's relative paths from the caller's folder."""
    from kickocp.export import opensim as export_opensim
    from kickocp.export.checks import model_agreement

    export = _export(results, "planar_front_kick", tmp_path)
    worker = export_opensim._WORKER
    before = worker.start().pid
    with pytest.raises(RuntimeError, match="OpenSim inspect failed"):
        export_opensim.run_worker("inspect", model=str(tmp_path / "missing.osim"), coordinates=[[0.0, 0.0]])
    monkeypatch.chdir(export.files["model"].parent)
    got = export_opensim.run_worker("inspect", model=export.files["model"].name, coordinates=[[0.1, -0.2]])
    assert worker.proc.pid == before and len(got["total_mass"]) == 1
    states = results["planar_front_kick"]["state"][:3]
    assert model_agreement(export, states)["knee"] < 1e-12 and worker.proc.pid == before


def test_worker_imports_no_casadi():
    """The worker must not load casadi (OpenSim's bundled libcasadi clashes with it)."""
    from kickocp.export.opensim import WORKER

    code = ("import runpy, sys; sys.argv = ['w']; sys.modules['opensim'] = None\n"
            f"runpy.run_path({str(WORKER)!r}, run_name='not_main'); print('casadi' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def _cells(text: str) -> list[str]:
    return [c.strip() for line in text.splitlines() if line.startswith("|") and "---" not in line
            for c in line.strip().strip("|").split("|")]


def _same(doc: str, new: str) -> bool:
    """A doc cell against its regenerated value: the same print, or both at rounding level
    (below 1e-12, where the last bits differ between machines), or within 1 % (3 digits)."""
    if doc == new:
        return True
    try:
        a, b = float(doc.split()[0]), float(new.split()[0])
    except ValueError:
        return False
    return (abs(a) < 1e-12 and abs(b) < 1e-12) or abs(a - b) <= 0.01 * abs(b)


@needs_opensim
@pytest.mark.slow
def test_doc_numbers_are_the_measured_ones(default_solve):
    """docs/opensim.md's tables are what scripts/opensim_agreement.py prints (about 2 minutes)."""
    from pathlib import Path

    from script_module import load_script

    root = Path(__file__).resolve().parents[1]

    script = load_script("opensim_agreement")
    doc = (root / "docs" / "opensim.md").read_text()
    block = doc.split("<!-- opensim-agreement -->")[1].split("<!-- /opensim-agreement -->")[0]
    rows = script.measure(solved=lambda path: default_solve(Path(path).stem))
    doc_cells, new_cells = _cells(block), _cells(script.tables(rows))
    assert len(doc_cells) == len(new_cells)
    mismatched = [(d, n) for d, n in zip(doc_cells, new_cells) if not _same(d, n)]
    assert not mismatched, mismatched
    for r in rows.values():  # what the prose says of the tables
        assert r["id"]["gimbal"]["relative_rms"] < 0.01 and r["id"].get("ball", {"relative_rms": 1})["relative_rms"] > 0.5
        assert all(f["opensim"] < 2 * f["predicted"] for f in r["forward"])


def test_control_ranges_follow_the_torque_bounds():
    """Exact on pins with joint torques; interval sum for the thesis hip γ - μ; the largest norm
    of the generalized hip force over the box on each of a rotor hip's three forces (from the
    geometry a result carries: its torque box and F = A u)."""
    from kickocp.export.opensim import _control_ranges

    for name, convention, expected in (
        ("planar_front_kick", "joint", [(-2.0, 3.0), (-1.0, 0.5)]),
        ("planar_front_kick", "thesis", [(-2.5, 4.0), (-1.0, 0.5)]),
        ("roundhouse_kick", "joint", [(-3 * 3**0.5, 3 * 3**0.5)] * 3 + [(-1.0, 0.5)]),
        ("roundhouse_kick", "thesis", [(-(2 * 9 + 4**2) ** 0.5, (2 * 9 + 4**2) ** 0.5)] * 3 + [(-1.0, 0.5)]),
    ):
        cfg = _config(name, 10)
        for assignment in ("bounds.hip_torque=[-2.0, 3.0]", "bounds.knee_torque=[-1.0, 0.5]",
                           f"model.torque_convention='{convention}'"):
            cfg = apply_override(cfg, assignment)
        from kickocp.config import resolve

        cfg = resolve(cfg)
        ranges = _control_ranges(build_problem(cfg).geometry, CoordinateMap(build_model(cfg)))
        assert np.allclose(ranges, expected), (name, convention, ranges)


@needs_opensim
def test_osim_file_has_the_gravity_bounds_and_bodies(tmp_path):
    """What leg.osim says, read as XML: gravity, the actuators' control ranges, the bodies' masses."""
    import xml.etree.ElementTree as ET

    from kickocp.export import to_opensim

    cfg = _config("planar_front_kick", 15)
    for assignment in ("bounds.hip_torque=[-2.5, 2.5]", "bounds.knee_torque=[-1.0, 1.0]", "model.g=0.5"):
        cfg = apply_override(cfg, assignment)
    result = solve(cfg)
    assert result.solved
    export = to_opensim(result, tmp_path)
    root = ET.parse(tmp_path / "leg.osim").getroot()
    defaults = [(float(c.find("default_value").text), float(c.find("default_speed_value").text))
                for c in root.iter("Coordinate")]
    assert np.allclose(defaults, np.column_stack([export.coordinates[0], export.speeds[0]]), rtol=0, atol=1e-15)
    assert [float(v) for v in root.find(".//gravity").text.split()] == [0.0, -0.5, 0.0]
    actuators = {a.get("name"): (float(a.find("min_control").text), float(a.find("max_control").text))
                 for a in root.iter("CoordinateActuator")}
    assert actuators == {"hip_angle_torque": (-2.5, 2.5), "knee_angle_torque": (-1.0, 1.0)}
    masses = {b.get("name"): float(b.find("mass").text) for b in root.iter("Body")}
    assert masses == {"pelvis": 0.0, "thigh": 1.0, "shank": 1.0}


@needs_opensim
def test_a_simulated_fall_exports_as_it_is(tmp_path):
    """A ``kickocp simulate`` result (the leg falling without torques) is exported on its own
    grid: OpenSim's forward simulation ends where it ends, and OpenSim's inverse dynamics finds
    no torque (to the splines' accuracy)."""
    from kickocp.export import to_opensim
    from kickocp.export.checks import forward_agreement, inverse_dynamics_agreement
    from kickocp.simulate import run

    cfg = apply_override(load_config("configs/uncontrolled_planar.toml"), "simulate.t_end=1.0")
    export = to_opensim(run(cfg), tmp_path)
    assert len(export.motion.t) == 201 and not np.any(export.forces)
    assert forward_agreement(export, export.motion.state[-1])["state_error"] < 1e-9
    assert max(inverse_dynamics_agreement(export)["max_error"]) < 1e-5


def test_export_refuses_bad_spacings(results, tmp_path):
    from kickocp.config import ConfigError, resolve
    from kickocp.export.trajectory import uniform_motion

    model = build_model(resolve(results["planar_front_kick"].config))
    for step in (0.0, -1.0, float("inf"), 1e-9):
        with pytest.raises(ConfigError):
            uniform_motion(results["planar_front_kick"], model, step)


@pytest.mark.slow
@needs_opensim
def test_an_indirect_result_exports_on_its_samples(tmp_path):
    """An indirect result's torques are its samples, piecewise linear: OpenSim's replay of them
    is exact up to OpenSim's integration, and its inverse dynamics recovers them."""
    from kickocp.export import to_opensim
    from kickocp.export.checks import forward_agreement, interpolation_error, inverse_dynamics_agreement

    result = solve(apply_override(_config("planar_front_kick", 30), "method.name='indirect'"))
    assert result.solved
    export = to_opensim(result, tmp_path)
    assert len(export.motion.t) == len(result["t"])  # its samples are finer than the default spacing
    assert interpolation_error(export)["state_error"] < 1e-12
    assert forward_agreement(export, export.motion.state[-1])["state_error"] < 1e-7
    assert inverse_dynamics_agreement(export)["relative_rms"] < 0.01


@needs_opensim
@pytest.mark.slow
@pytest.mark.parametrize("problem", [
    "athlete_front_kick",
    "athlete_roundhouse_kick",
])
def test_athlete_kicks_agree_with_opensim(problem, tmp_path, default_solve):
    """The athlete kicks (general segments, torque limits, piecewise-constant torques) where
    this checkout has them: the model to 1e-12, inverse dynamics below 1 % at the default
    spacing, and OpenSim's forward simulation ending where the prediction of its interpolation
    says (checks.opensim_interpolation_error: the exported generalized forces linear between the
    samples, mapped to kickocp's torques at the current state, integrated by Gauss–Legendre 6).
    That prediction integrates the very dynamics OpenSim integrates, so what is left between the
    two final states is OpenSim's integration error (accuracy 1e-12) and Gauss–Legendre 6's, both
    orders below the interpolation's: measured 5.1e-8 against a miss of 9.9e-3 on the roundhouse
    (t1/1000 spacing, 5e-6 of the miss; 9.3e-9 of 3.6e-2 at 0.96 ms), 4.7e-12 of 3.7e-7 on the
    front kick. The bound, 1e-3 of the miss, leaves 80-200x for OpenSim's error and fails the
    torques interpolated instead (checks.interpolation_error: τ linear, not J(q)ᵀ τ; on the
    side-chamber roundhouse's rotor hip the miss is 2.27x that prediction, whose final state is
    0.56 of the miss off OpenSim's).
    On a pin hip the map is constant, the two interpolants coincide and so must the predictions."""
    from pathlib import Path

    from kickocp.export import to_opensim
    from kickocp.export.checks import (forward_agreement, interpolation_error, inverse_dynamics_agreement, model_agreement,
                                       opensim_interpolation_error)

    config = Path(__file__).resolve().parents[1] / "configs" / f"{problem}.toml"
    if not config.exists():
        pytest.skip(f"{config.name} is not in this checkout (the athlete kicks)")
    result = default_solve(problem)
    assert result.solved
    export = to_opensim(result, tmp_path)
    nodes = np.array(result["state"], float)
    if nodes.shape[1] == 9:
        nodes[:, :4] /= np.linalg.norm(nodes[:, :4], axis=1, keepdims=True)
    got = model_agreement(export, nodes)
    assert max(got[k] for k in ("knee", "toe", "total_mass", "com", "mass_matrix", "thigh_rotation")) < 1e-12, got
    assert inverse_dynamics_agreement(export)["relative_rms"] < 0.01
    predicted, got = opensim_interpolation_error(export), forward_agreement(export, export.motion.state[-1])
    assert np.max(np.abs(got["state"] - predicted["state"])) < 1e-3 * predicted["state_error"], (got["state_error"], predicted)
    if nodes.shape[1] != 9:  # a pin hip: OpenSim's forces are kickocp's torques
        torques = interpolation_error(export)
        assert np.max(np.abs(torques["state"] - predicted["state"])) < 1e-12 * (1 + np.max(np.abs(predicted["state"])))
