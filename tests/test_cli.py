"""The command line: solving, overrides, and one-line errors with exit code 2 for bad input."""

import json
import subprocess
import sys

import pytest

from kickocp.config import ConfigError, apply_override, load_config, resolve


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "kickocp", *args], capture_output=True, text=True, cwd=cwd)


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_solve_writes_the_result_and_prints_a_summary(tmp_path):
    out = tmp_path / "res"
    p = run("solve", "--config", "configs/planar_front_kick.toml", "--out", str(out), "--N", "30", "--set", "cost.a=2.0")
    assert p.returncode == 0, p.stderr
    assert "SOLVED" in p.stdout and "cost" in p.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "solved" and summary["N"] == 30
    assert summary["config"]["cost"]["a"] == 2.0
    assert (out / "trajectory.npz").is_file()


def test_solver_failure_exits_1_and_writes_a_failed_summary(tmp_path):
    out = tmp_path / "res"
    p = run("solve", "--config", "configs/planar_front_kick.toml", "--out", str(out), "--set", "solver.max_iter=2")
    assert p.returncode == 1
    assert "FAILED" in p.stdout
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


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
