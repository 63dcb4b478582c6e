"""An athlete target out of the leg's reach is refused before any solve (kicks/athlete_reach.py),
and the limit use of a direction never pushed toward is 0 (kicks/athlete_limits.limit_use)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kickocp.kicks.athlete_reach import reach_shell


@pytest.mark.parametrize("knee_range", [(-2.4, 0.0), (-2.4, -0.5), (-3.5, -1.0), (-0.3, 0.4), (0.5, 1.0)])
def test_reach_shell_against_sampled_knee_angles(knee_range):
    l1, l2 = 0.42438, 0.69568
    beta = np.linspace(*knee_range, 200001)
    # the toe from the hip, by the planar forward kinematics (thigh down the axis, the shank turned by beta)
    toe = np.stack([l1 + l2 * np.cos(beta), l2 * np.sin(beta)])
    r = np.linalg.norm(toe, axis=0)
    lo, hi = reach_shell(l1, l2, knee_range)
    assert lo == pytest.approx(r.min(), abs=1e-9) and hi == pytest.approx(r.max(), abs=1e-9)


def _run(argv, capsys):
    from kickocp.cli import main

    code = main(argv)
    return code, capsys.readouterr()


@pytest.mark.parametrize("config, target", [("athlete_front_kick", "[-3.0, 0.0, 0.1]"),
                                            ("athlete_roundhouse_kick", "[-0.1, 0.0, 0.1]")])
def test_a_target_out_of_reach_is_one_line_and_exit_2(config, target, capsys, tmp_path):
    code, out = _run(["solve", "--config", f"configs/{config}.toml", "--set", f"kick.target={target}",
                      "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and out.out == "" and len(out.err.strip().splitlines()) == 1
    assert "out of the leg's reach" in out.err and "the toe reaches 0.478 to 1.120 m from the hip" in out.err
    assert not (tmp_path / "r").exists()  # refused before any solve: nothing written


def test_the_reference_targets_are_within_reach():
    from kickocp.config import load_config
    from kickocp.kicks.athlete_reach import check_reach

    for name in ("athlete_front_kick", "athlete_roundhouse_kick", "study_athlete_time_budget"):
        check_reach(load_config(f"configs/{name}.toml"))


def test_limit_use_of_a_direction_never_pushed_toward_is_zero():
    from kickocp.kicks.athlete_limits import PLANAR_JOINTS, limit_use
    from kickocp.models.anthropometry import JointLimit

    limits = {name: JointLimit(100.0, 10.0) for name in ("hip_flexion", "hip_extension", "knee_extension", "knee_flexion")}
    # hip: flexing torque and flexing rate throughout; knee: an extension torque at speed
    control = np.array([[50.0, 20.0], [80.0, 40.0]])
    rates = np.array([[1.0, 2.0], [3.0, 1.0]])
    use = limit_use(PLANAR_JOINTS, limits, control, control, rates)
    assert use["hip_flexion"] == pytest.approx(max(0.8 + 0.3, 0.5 + 0.1))
    assert use["hip_extension"] == 0.0  # the rows alone: max(-0.5 - 0.1, -0.8 - 0.3) < 0
    assert use["knee_extension"] == pytest.approx(0.4 + 0.1) and use["knee_flexion"] == 0.0
    assert all(math.isfinite(v) and v >= 0 for v in use.values())
