"""A result describes itself: summary.json follows the shipped JSON Schema, carries the geometry
the views draw, and is read by plot / animate / export without CasADi; a result of the previous
layout still loads (completed from its config) and a newer one is refused in one line."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from result_schema import WRITTEN, check_folder, errors

import kickocp
from kickocp import lie
from kickocp.result import SCHEMA_FILE, SCHEMA_VERSION, ResultFileError, load

ROOT = Path(__file__).resolve().parents[1]


def test_the_schema_ships_with_the_package():
    assert SCHEMA_FILE.is_file() and SCHEMA_FILE.parent == Path(kickocp.__file__).parent
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["kickocp"]
    assert SCHEMA_FILE.name in data
    assert json.loads(SCHEMA_FILE.read_text())["properties"]["schema_version"] == {"const": SCHEMA_VERSION}


def test_solved_results_follow_the_schema(planar_dir, roundhouse_dir):
    for folder in (planar_dir, roundhouse_dir):
        check_folder(folder)
    assert {Path(planar_dir), Path(roundhouse_dir)} <= set(WRITTEN)  # the session's check saw them written


def test_the_schema_can_fail(planar_dir):
    summary = json.loads((Path(planar_dir) / "summary.json").read_text())
    assert not errors(summary)
    broken = json.loads(json.dumps(summary))
    broken["geometry"]["kind"] = "curved"
    del broken["geometry"]["segments"][0]["length"]
    broken["status"] = "probably fine"
    found = "\n".join(errors(broken))
    assert "geometry/kind" in found and "geometry/segments/0" in found and "status" in found
    assert errors({k: v for k, v in summary.items() if k != "schema_version"})


def test_the_geometry_is_the_planar_kicks(planar_result):
    g = planar_result.geometry
    assert g["kind"] == "planar" and [j["kind"] for j in g["joints"]] == ["angle", "angle"]
    assert [s["name"] for s in g["states"]] == list(map(str, planar_result["state_names"]))
    assert [s["length"] for s in g["segments"]] == [1.0, 1.0]  # l1 = 1, shank 2 l2 = 1 (docs/model.md §3)
    # The strike point is where the hard end puts the foot: hip at pi/2, knee straight, reached.
    np.testing.assert_allclose(g["strike_point"], [-2.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(planar_result["foot_position"][-1], g["strike_point"], atol=1e-6)


def _as_previous_layout(folder: Path, to: Path) -> Path:
    """The folder as an older kickocp wrote it: no schema_version, no geometry, no Eq. 3.1 arrays."""
    shutil.copytree(folder, to)
    summary = json.loads((to / "summary.json").read_text())
    del summary["schema_version"], summary["geometry"]
    (to / "summary.json").write_text(json.dumps(summary))
    with np.load(to / "trajectory.npz") as data:
        arrays = {k: data[k] for k in data.files if not k.startswith("eq3_1_")}
    np.savez(to / "trajectory.npz", **arrays)
    return to


def test_a_result_of_the_previous_layout_is_completed_from_its_config(planar_dir, planar_result, tmp_path):
    folder = _as_previous_layout(Path(planar_dir), tmp_path / "old")
    with pytest.raises(ResultFileError, match="previous layout"):  # below the edge: refused in one line
        load(folder)
    old = kickocp.load(folder)  # the API (and the command line) complete it from its config
    assert old.summary["schema_version"] == SCHEMA_VERSION
    assert old.geometry == planar_result.geometry
    for name in ("eq3_1_knee_position", "eq3_1_foot_position"):
        np.testing.assert_allclose(old[name], planar_result[name], atol=1e-14)


def test_a_newer_layout_is_refused_in_one_line(planar_dir, tmp_path):
    folder = tmp_path / "newer"
    shutil.copytree(planar_dir, folder)
    summary = json.loads((folder / "summary.json").read_text())
    summary["schema_version"] = SCHEMA_VERSION + 1
    (folder / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(ResultFileError, match="schema_version"):
        load(folder)
    proc = subprocess.run([sys.executable, "-m", "kickocp", "plot", str(folder), "--out", str(tmp_path / "f")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "schema_version" in proc.stderr


def test_numpy_quaternions_of_the_views_are_the_lie_layers(rng):
    from kickocp.viz.kinematics import _qmul, rotate

    for _ in range(20):
        p, q, v = rng.normal(size=4), rng.normal(size=4), rng.normal(size=3)
        p /= np.linalg.norm(p)
        np.testing.assert_allclose(_qmul(p, q), np.asarray(lie.qmul(p, q)).ravel(), atol=1e-14)
        np.testing.assert_allclose(rotate(p, v), np.asarray(lie.rotate(p, v)).ravel(), atol=1e-14)


NO_CASADI = """
import sys
from pathlib import Path
import kickocp
folder, out = Path(sys.argv[1]), Path(sys.argv[2])
result = kickocp.load(folder)
assert kickocp.plot(result, out / "figures")
assert kickocp.animate(result, html=out / "kick.html").is_file()
from kickocp.cli import main
assert main(["plot", str(folder), "--out", str(out / "cli")]) == 0
assert main(["animate", str(folder), "--html", str(out / "cli.html")]) == 0
heavy = sorted(m for m in sys.modules if m.split(".")[0] == "casadi" or m in ("kickocp.config", "kickocp.kicks"))
assert not heavy, heavy
print("ok")
"""


@pytest.mark.parametrize("which", ["planar_dir", pytest.param("roundhouse_dir", marks=pytest.mark.slow)])
def test_plot_and_animate_read_the_result_alone(which, request, tmp_path):
    folder = request.getfixturevalue(which)
    proc = subprocess.run([sys.executable, "-c", NO_CASADI, str(folder), str(tmp_path)], capture_output=True, text=True,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]


def test_the_families_geometry_against_independent_formulas():
    """The roundhouse strike point is the target rotation of the straight leg (scipy's Rotation);
    the athlete's limb radii are its de Leva segments' solid cylinders, I3 = m r²/2, and F = A u
    is the torque convention's (docs/model.md §2: thesis γ - μ on the planar hip)."""
    from scipy.spatial.transform import Rotation

    from kickocp.kicks import build_problem
    from kickocp.kicks.athlete_limits import segment_parameters

    rh = kickocp.resolve({"problem": "roundhouse_kick"})
    g = build_problem(rh).geometry
    axis = np.asarray(rh["target"]["hip_axis"], float)
    straight = -sum(s["length"] for s in g["segments"]) * np.array([0.0, 0.0, 1.0])
    expected = Rotation.from_rotvec(axis / np.linalg.norm(axis) * rh["target"]["hip_angle"]).apply(straight)
    np.testing.assert_allclose(g["strike_point"], expected, atol=1e-12)
    assert g["kind"] == "spatial" and [j["size"] for j in g["joints"]] == [4, 1]

    athlete = kickocp.resolve({"problem": "athlete_front_kick"})
    g = build_problem(athlete).geometry
    p = segment_parameters(athlete)
    np.testing.assert_allclose([s["radius"] for s in g["segments"]],
                               [np.sqrt(2 * s.inertia[2] / s.mass) for s in (p.thigh, p.distal)], rtol=1e-14)
    assert g["units"]["torque"] == "N m" and g["foot"]["length"] > 0 and len(g["limits"]) == 2
    np.testing.assert_allclose(g["strike_point"], athlete["kick"]["target"], atol=0)

    thesis = kickocp.resolve({"problem": "planar_front_kick", "model": {"torque_convention": "thesis"}})
    np.testing.assert_array_equal(build_problem(thesis).geometry["control_force"], [[1.0, -1.0], [0.0, 1.0]])


def test_a_warm_re_solve_with_new_torque_bounds_describes_them():
    cfg = kickocp.apply_override(kickocp.load_config(ROOT / "configs" / "planar_front_kick.toml"), "method.N=20")
    solver = kickocp.DirectSolver(cfg)
    first = solver.solve()
    second = solver.solve(bounds={"hip_torque": [-5.0, 5.0]})
    assert first.geometry["control_bounds"]["lower"][0] == -np.inf
    assert second.geometry["control_bounds"] == {"lower": [-5.0, -np.inf], "upper": [5.0, np.inf]}
