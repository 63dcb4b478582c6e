"""Each figure shows the result's data: read the line data back out of the axes."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from kickocp.viz import figures as F
from kickocp.viz.kinematics import planar_angles, torus_map
from kickocp.viz.torus import torus_point


def _line(ax, label):
    (line,) = [ln for ln in ax.lines if ln.get_label() == label]
    return line


def test_torus_figure_draws_the_angles(planar_result):
    fig = F.torus_figure(planar_result)
    ax = fig.axes[0]
    x, y, z = _line(ax, r"$(\alpha(t), \beta(t))$").get_data_3d()
    alpha, beta = planar_angles(planar_result)
    np.testing.assert_allclose(np.column_stack([x, y, z]), np.column_stack(torus_point(alpha, beta)), atol=1e-12)
    # The curve lies on the drawn torus: distance to the tube centre circle = tube radius.
    from kickocp.viz.torus import MAJOR, MINOR
    np.testing.assert_allclose(np.hypot(np.hypot(x, y) - MAJOR, z), MINOR, atol=1e-12)
    # The reference circles pass through the rest pose (α = β = 0).
    for label in (r"$\beta = 0$", r"$\alpha = 0$"):
        np.testing.assert_allclose(np.array(_line(ax, label).get_data_3d())[:, 0], torus_point(0.0, 0.0), atol=1e-12)


def test_overlay_has_one_curve_per_result(planar_result, tmp_path):
    from kickocp import load_config, solve
    from kickocp.config import apply_override

    cfg = apply_override(apply_override(load_config("configs/planar_front_kick.toml"), "method.N=20"), "cost.a=3.0")
    other = solve(cfg)
    fig = F.overlay_figure([planar_result, other], ["a=1", "a=3"])
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts() if "=" in t.get_text() and "J" in t.get_text()]
    assert len(labels) == 2 and labels[0].startswith("a=1") and labels[1].startswith("a=3")
    for result, label in zip([planar_result, other], labels):
        x, y, z = _line(ax, label).get_data_3d()
        np.testing.assert_allclose(np.column_stack([x, y, z]), np.column_stack(torus_point(*planar_angles(result))), atol=1e-12)


def test_hamiltonian_figure(planar_result):
    ax = F.hamiltonian_figure(planar_result).axes[0]
    t, h = _line(ax, "$H(t)$").get_data()
    np.testing.assert_array_equal(t, planar_result["t"])
    np.testing.assert_array_equal(h, planar_result["hamiltonian"].ravel())
    assert "[J]" in ax.get_ylabel() and "[s]" in F.hamiltonian_figure(planar_result).axes[-1].get_xlabel()


def test_hamiltonian_drift_panel_when_uncontrolled(planar_result):
    from kickocp.result import Result

    arrays = dict(planar_result.arrays, control=np.zeros_like(planar_result["control"]))
    fig = F.hamiltonian_figure(Result(planar_result.summary, arrays))
    assert len(fig.axes) == 2
    _, drift = _line(fig.axes[1], "$H(t) - H(0)$").get_data()
    h = planar_result["hamiltonian"].ravel()
    np.testing.assert_allclose(drift, h - h[0])


@pytest.mark.parametrize("which", ["planar", "roundhouse"])
def test_torques_figure(which, planar_result, roundhouse_result):
    result = planar_result if which == "planar" else roundhouse_result
    ax = F.torques_figure(result).axes[0]
    tc, u = result["t_control"], result["control"]
    for k, name in enumerate(result["control_names"]):
        t, v = _line(ax, str(name).replace("_", " ")).get_data()
        if len(tc) == len(result["t"]) - 1:  # piecewise constant: steps to t1
            np.testing.assert_array_equal(t, np.append(tc, result["t"][-1]))
            np.testing.assert_array_equal(v[:-1], u[:, k])
        else:
            np.testing.assert_array_equal(t, tc)
            np.testing.assert_array_equal(v, u[:, k])
    assert "[N m]" in ax.get_ylabel() and ax.get_legend() is not None


def test_kick_diagram_planar(planar_result):
    fig = F.kick_diagram(planar_result, poses=9)
    (ax,) = [a for a in fig.axes if a.get_title() == "side view"]
    foot = planar_result["foot_position"]
    x, z = _line(ax, "foot path").get_data()
    np.testing.assert_array_equal(x, -foot[:, 0])  # the thesis's horizontal axis is -e1
    np.testing.assert_array_equal(z, foot[:, 2])
    poses = [ln for ln in ax.lines if ln.get_label() != "foot path"]
    t = planar_result["t"]
    indices = F.pose_indices(t, 9)
    assert len(poses) == len(indices) == 9 and indices[0] == 0 and indices[-1] == len(t) - 1
    np.testing.assert_allclose(np.diff(t[indices]), t[-1] / 8, atol=t[1] - t[0])  # even times
    last = poses[-1].get_xydata()  # hip, knee, foot of the final pose
    np.testing.assert_allclose(last, [[0, 0], [1, 0], [2, 0]], atol=1e-9)  # straight, horizontal


def test_kick_diagram_spatial_has_three_views(roundhouse_result):
    fig = F.kick_diagram(roundhouse_result)
    titles = [a.get_title() for a in fig.axes]
    assert titles == ["side view", "front view", "top view"]
    foot = roundhouse_result["foot_position"]
    x, y = _line(fig.axes[2], "foot path").get_data()
    np.testing.assert_array_equal(x, -foot[:, 0])
    np.testing.assert_array_equal(y, -foot[:, 1])


def test_eq_3_1_rotors():
    """Eq. 3.1 at the end of a planar kick is the roundhouse terminal rotor (docs/model.md §3)."""
    from kickocp.config import resolve
    from kickocp.kicks.roundhouse import build_model, torus_configuration

    cfg = resolve({"problem": "roundhouse_kick"})
    model = build_model(cfg)

    def torus_rotors(a, b):
        q = torus_configuration(cfg, a, b)[0]
        return [np.asarray(w).ravel() for w in model.rotors(q)]

    hip, knee = torus_rotors(math.pi / 2, 0.0)
    np.testing.assert_allclose(hip, [0, 0, 1 / math.sqrt(2), 1 / math.sqrt(2)], atol=1e-15)
    np.testing.assert_allclose(knee, [1, 0, 0, 0], atol=1e-15)
    for a, b in [(0.3, -0.7), (2.0, -2.5)]:
        hip, knee = torus_rotors(a, b)
        assert np.linalg.norm(hip) == pytest.approx(1) and np.linalg.norm(knee) == pytest.approx(1)
        # Eq. 3.1 as printed: w_α = cos α - sin α (b3 + b2)/√2, i.e. (cos α, 0, sin α/√2, sin α/√2).
        np.testing.assert_allclose(hip, [math.cos(a), 0, math.sin(a) / math.sqrt(2), math.sin(a) / math.sqrt(2)],
                                   atol=1e-15)
        # w_β is the planar knee rotor exp(-β/2 b2): a rotation by β about e2.
        np.testing.assert_allclose(knee, [math.cos(b / 2), 0, math.sin(b / 2), 0], atol=1e-15)


def test_kick3d_of_mapped_planar(planar_result):
    track = torus_map(planar_result)
    ax = F.kick3d_figure(track).axes[0]
    x, y, z = _line(ax, "foot path").get_data_3d()
    np.testing.assert_array_equal(np.column_stack([x, y, z]), track.foot)
    # Independent check of the map: hip rotor angle 2α about (e2+e3)/√2 (Rodrigues), knee about e2.
    alpha, beta = planar_angles(planar_result)
    axis = np.array([0, 1, 1]) / math.sqrt(2)
    for k in (0, len(alpha) // 3, -1):
        th = 2 * alpha[k]
        r1 = np.array([0, 0, -1.0])
        knee = r1 * math.cos(th) + np.cross(axis, r1) * math.sin(th) + axis * (axis @ r1) * (1 - math.cos(th))
        np.testing.assert_allclose(track.knee[k], knee, atol=1e-12)
    np.testing.assert_allclose(track.foot[-1], [0, -2, 0], atol=1e-9)  # thigh and shank along -e2


def test_kick3d_of_roundhouse(roundhouse_result):
    from kickocp.viz.kinematics import track_from_result

    ax = F.kick3d_figure(track_from_result(roundhouse_result)).axes[0]
    x, y, z = _line(ax, "knee path").get_data_3d()
    np.testing.assert_array_equal(np.column_stack([x, y, z]), roundhouse_result["knee_position"])


@pytest.mark.slow
def test_plot_results_writes_every_figure(planar_result, roundhouse_result, tmp_path):
    written = F.plot_results([planar_result, roundhouse_result], ["front", "round"], tmp_path,
                             formats=("png", "svg"), overlay=True, announce=lambda m: None)
    names = sorted(p.name for p in written)
    for stem in ["front_fig3_1_torus", "front_fig3_2_hamiltonian", "front_fig3_4_kick_diagram",
                 "front_fig3_5_torques", "front_fig3_6_kick3d_eq3_1", "round_fig3_2_hamiltonian",
                 "round_fig3_4_kick_diagram", "round_fig3_5_torques", "round_fig3_6_kick3d", "fig3_3_overlay"]:
        assert f"{stem}.png" in names and f"{stem}.svg" in names
    assert not any("round_fig3_1" in n for n in names)  # no torus for SO(3) x SO(2)
    assert all(p.stat().st_size > 1000 for p in written)


@pytest.mark.slow  # the quick tier's most expensive test (5 CPU-s: a whole CLI process); the API's plot is tested above
def test_plot_cli(planar_dir, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    run = lambda *a: subprocess.run([sys.executable, "-m", "kickocp", *a], capture_output=True, text=True, env=env)
    done = run("plot", str(planar_dir), "--out", str(tmp_path / "f"), "--format", "png,pdf", "--overlay")
    assert done.returncode == 0, done.stderr
    assert len(list((tmp_path / "f").glob("*.pdf"))) == 6 and len(list((tmp_path / "f").glob("*.png"))) == 6
    bad = run("plot", str(planar_dir), "--format", "gif")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
    missing = run("plot", str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "not a kickocp result" in missing.stderr


def test_cli_imports_no_plotting_or_viewer():
    code = ("import sys, kickocp.cli as c; c._parser();"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'meshcat', 'zmq')];"
            "sys.exit(1 if bad else 0)")
    assert subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=os.getcwd())).returncode == 0


def test_solve_plot_shortcut(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    done = subprocess.run([sys.executable, "-m", "kickocp", "solve", "--config", "configs/planar_front_kick.toml",
                           "--N", "20", "--out", str(tmp_path / "r"), "--plot", "-q"], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (tmp_path / "r" / "figures").iterdir()) == sorted(
        f"{s}.png" for s in ["fig3_1_torus", "fig3_2_hamiltonian", "fig3_4_kick_diagram", "fig3_5_torques", "fig3_6_kick3d_eq3_1"])


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("which", ["planar", "roundhouse"])
def test_kick_diagram_legend_covers_no_data_and_no_tick_label(which, planar_result, roundhouse_result):
    """The legend sits outside every panel (it once covered the roundhouse side view's foot path
    and its -2.0 tick label), and no panel is squeezed to a strip beside a wide one."""
    result = planar_result if which == "planar" else roundhouse_result
    fig = F.kick_diagram(result)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) == 1
    box = legends[0].get_window_extent(renderer)
    for ax in fig.axes:
        assert not _overlaps(box, ax.get_tightbbox(renderer)), f"legend overlaps the {ax.get_title()} panel"
        for line in ax.lines:
            xy = ax.transData.transform(line.get_xydata())
            inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
            assert not inside.any()
        # Equal aspect, and the data fill the panel's box in both directions (no squeezed strip).
        assert ax.get_aspect() == 1.0
        extent = ax.get_window_extent(renderer)
        assert extent.width > 0.1 * fig.bbox.width / len(fig.axes) and extent.height > 0.5 * fig.bbox.height
