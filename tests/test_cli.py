"""The command line: solving, overrides, and one-line errors with exit code 2 for bad input."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from kickocp import load, solve
from kickocp.config import ConfigError, apply_override, load_config, resolve


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "kickocp", *args], capture_output=True, text=True, cwd=cwd)


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


SUMMARY_LINE = re.compile(r"cost (\S+)\s+final time t1 = (\S+)")


def test_solve_prints_and_writes_what_the_api_computes(tmp_path):
    out = tmp_path / "res"
    p = run("solve", "--config", "configs/planar_front_kick.toml", "--out", str(out), "--N", "30", "--set", "cost.a=2.0")
    assert p.returncode == 0, p.stderr
    cfg = apply_override(apply_override(load_config("configs/planar_front_kick.toml"), "cost.a=2.0"), "method.N=30")
    api = solve(cfg)
    assert api.solved
    cost, t1 = SUMMARY_LINE.search(p.stdout).groups()
    assert float(cost) == pytest.approx(api.cost, rel=1e-9)  # printed to 10 digits
    assert float(t1) == pytest.approx(api.final_time, rel=1e-5)  # printed to 6
    assert p.stdout.splitlines()[0] == "planar_front_kick by radau collocation, degree 3, N=30: SOLVED"
    assert p.stdout.rstrip().endswith(f"written to {out}/")
    saved = load(out)
    assert saved.status == "solved" and saved.summary["N"] == 30 and saved.config == api.config
    assert saved.cost == pytest.approx(api.cost, rel=1e-12) and saved.summary["iterations"] == api.summary["iterations"]
    np.testing.assert_allclose(saved["state"], api["state"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(saved["control"], api["control"], rtol=0, atol=1e-9)
    # What was written is the kick: at rest hanging at t = 0, thigh horizontal and still, knee straight at t1.
    assert [str(n) for n in saved["state_names"]] == ["hip_angle", "knee_angle", "hip_momentum", "knee_momentum"]
    assert saved["state"].shape == (31, 4) and saved["t"][0] == 0
    assert saved["t"][-1] == pytest.approx(api.final_time, rel=1e-12)
    np.testing.assert_allclose(saved["state"][0], 0.0, atol=1e-12)
    np.testing.assert_allclose(saved["state"][-1][:2], [math.pi / 2, 0.0], atol=1e-9)
    assert abs(saved["velocities"][-1][0]) < 1e-9 and saved.summary["boundary_residual"] < 1e-9


def test_solver_failure_exits_1_and_writes_a_failed_summary(tmp_path):
    out = tmp_path / "res"
    p = run("solve", "--config", "configs/planar_front_kick.toml", "--out", str(out), "--set", "solver.max_iter=2")
    assert p.returncode == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["iterations"] == 2
    assert summary["message"] == "Maximum_Iterations_Exceeded"
    assert p.stdout.splitlines()[0].endswith("FAILED (Maximum_Iterations_Exceeded)")
    cost, _ = SUMMARY_LINE.search(p.stdout).groups()
    assert float(cost) == pytest.approx(summary["cost"], rel=1e-9)  # the last iterate, kept and labelled
    assert load(out)["state"].shape == (61, 4)


BAD = {
    "unknown key": ("[model]\nmass = 1.0\n", "unknown config key 'model.mass'"),
    "unknown section": ("[modle]\nl1 = 1.0\n", "unknown config key 'modle'"),
    "wrong type": ("[model]\nl1 = 'long'\n", "model.l1: expected a number"),
    "negative mass": ("[model]\nm1 = -1.0\n", "model.m1 = -1.0: must be positive"),
    "inverted bounds": ("[bounds]\nknee_angle = [0.5, -0.5]\n", "lower bound 0.5 is above upper bound -0.5"),
    "collapsing horizon": ("[bounds]\nfinal_time = [0.0, 5.0]\n", "lower bound must be positive"),
    "bad choice": ("[method]\nname = 'shooting'\n", "method.name = 'shooting': must be one of"),
    "not toml": ("[model\n", "is not valid TOML"),
    "integer expected": ("[method]\nN = 60.5\n", "method.N: expected an integer"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_is_one_line_and_exit_2(tmp_path, case):
    text, message = BAD[case]
    p = run("solve", "--config", write(tmp_path, text))
    assert p.returncode == 2
    assert message in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr


@pytest.mark.parametrize("args,message", [
    (["solve", "--config", "no/such/file.toml"], "config file not found"),
    (["solve", "--config", "configs/planar_front_kick.toml", "--set", "model.m2=-3"], "model.m2 = -3.0: must be positive"),
    (["solve", "--config", "configs/planar_front_kick.toml", "--set", "nonsense"], "--set expects section.key=VALUE"),
    (["solve", "--config", "configs/planar_front_kick.toml", "--init", "/nonexistent"], "cannot use --init"),
    (["solve", "--config", "configs/planar_front_kick.toml", "--set", "solver.ipopt={no_such_option=1}"], "Ipopt rejected"),
    (["solve"], "the following arguments are required: --config"),
])
def test_bad_flags_are_one_line_and_exit_2(args, message):
    p = run(*args)
    assert p.returncode == 2, p.stderr
    assert message in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_shipped_configs_are_valid():
    for name in ("planar_front_kick", "planar_front_kick_thesis", "planar_front_kick_region"):
        cfg = load_config(f"configs/{name}.toml")
        assert cfg == resolve(cfg)
    assert load_config("configs/planar_front_kick_thesis.toml")["model"]["torque_convention"] == "thesis"


def test_overrides_take_toml_values():
    cfg = resolve({})
    assert apply_override(cfg, "bounds.knee_angle=[-1.0, 0]")["bounds"]["knee_angle"] == [-1.0, 0.0]
    assert apply_override(cfg, "method.name=ms")["method"]["name"] == "ms"
    assert apply_override(cfg, "method.N=12")["method"]["N"] == 12
    with pytest.raises(ConfigError, match="unknown config key 'cost.c'"):
        apply_override(cfg, "cost.c=1")
