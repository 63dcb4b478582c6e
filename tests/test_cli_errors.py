"""Bad input on every subcommand: one line on stderr, exit 2. Anything else is not bad input.

The CLI maps only ConfigError (PMPRefused is one) and its own argument checks to exit 2; a
ValueError from inside kickocp is a bug and must not be reported as "bad input".
"""

from __future__ import annotations

import pytest

from kickocp import cli
from kickocp.cli import main
from kickocp.result import Result

PLANAR = "configs/planar_front_kick.toml"
ROUNDHOUSE = "configs/roundhouse_kick.toml"


def one_line_exit_2(argv, capsys, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("kickocp: error: ") and message in err, err
    return err


@pytest.mark.parametrize("override, message", [
    # The transcriptions check these in their constructors too; the schema refuses them first.
    ("method.N=0", "method.N = 0: must be positive"),
    ("method.N=10000000", "method.N = 10000000: must be at most 100000"),  # was std::bad_alloc
    ("method.degree=7", "method.degree = 7: must be from 1 to 5"),
    ("method.substeps=0", "method.substeps = 0: must be positive"),
    ("method.scheme=gauss", "method.scheme = 'gauss': must be one of"),
    ("method.controls=nodes", "method.controls = 'nodes': must be one of"),
    ("indirect.integrator=euler", "indirect.integrator = 'euler': must be one of"),
])
def test_transcription_and_method_settings(capsys, override, message):
    one_line_exit_2(["solve", "--config", PLANAR, "--set", override, "-q"], capsys, message)


def test_init_from_a_result_of_another_problem(capsys, planar_dir, roundhouse_dir):
    one_line_exit_2(["solve", "--config", PLANAR, "--init", str(roundhouse_dir), "-q"], capsys,
                    "it is a roundhouse_kick result, the config solves planar_front_kick")
    one_line_exit_2(["solve", "--config", ROUNDHOUSE, "--init", str(planar_dir), "-q"], capsys, "--init torus")


def test_unwritable_out_folder(capsys, tmp_path):
    (tmp_path / "file").write_text("")
    one_line_exit_2(["solve", "--config", PLANAR, "--N", "8", "--out", str(tmp_path / "file" / "r"), "-q"], capsys,
                    "cannot write the result to")
    one_line_exit_2(["simulate", "--config", "configs/uncontrolled_planar.toml", "--set", "simulate.t_end=0.1",
                     "--out", str(tmp_path / "file" / "s"), "-q"], capsys, "cannot write the result to")


def test_replayed_result_that_does_not_fit(capsys, tmp_path, planar_result):
    arrays = dict(planar_result.arrays, interval_controls=planar_result["interval_controls"][:-1])
    Result(planar_result.summary, arrays).save(tmp_path / "cut")
    one_line_exit_2(["simulate", "--config", "configs/uncontrolled_planar.toml", "--controls", str(tmp_path / "cut"),
                     "--out", str(tmp_path / "o"), "-q"], capsys, "cannot replay")


def test_plot_and_animate(capsys, tmp_path, planar_dir):
    one_line_exit_2(["plot", str(planar_dir), "--dpi", "0"], capsys, "--dpi must be positive")
    (tmp_path / "file").write_text("")
    one_line_exit_2(["plot", str(planar_dir), "--out", str(tmp_path / "file" / "f")], capsys, "cannot write figures")
    one_line_exit_2(["animate", str(planar_dir), "--html", str(tmp_path / "file" / "k.html")], capsys, "cannot write")
    one_line_exit_2(["animate", str(tmp_path / "nothing"), "--html", str(tmp_path / "k.html")], capsys,
                    "not a kickocp result")


def test_a_value_error_from_inside_is_not_bad_input(monkeypatch):
    """A genuine bug keeps its traceback instead of passing for a one-line config complaint."""
    def broken(args):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(cli, "_solve", broken)
    with pytest.raises(ValueError, match="broadcast"):
        main(["solve", "--config", PLANAR])


def test_indirect_refusal_is_a_config_error():
    from kickocp.config import ConfigError
    from kickocp.indirect import PMPRefused

    assert issubclass(PMPRefused, ConfigError) and issubclass(PMPRefused, ValueError)


@pytest.mark.parametrize("guess", [["--init", "torus"], ["--starts", "2"]])
def test_failed_planar_solve_behind_the_torus_guess_is_one_line_exit_1(capsys, tmp_path, guess):
    out = tmp_path / "r"
    code = main(["solve", "--config", ROUNDHOUSE, *guess, "--set", "solver.max_iter=1", "--out", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and err.startswith("kickocp: failed: the planar kick behind the torus guess did not solve"), err
    assert "Maximum_Iterations_Exceeded" in err and not out.exists()


def test_torus_guess_failure_carries_the_failed_planar_solve():
    from kickocp.config import build_spec
    from kickocp.starts import GuessFailed, torus_guess

    with pytest.raises(GuessFailed) as failure:
        torus_guess(build_spec({"problem": "roundhouse_kick", "solver": {"max_iter": 1}}))
    assert failure.value.result.status == "failed" and failure.value.result.summary["problem"] == "planar_front_kick"


# --- Found by probing the CLI and the API as a first-time user (each failed before its fix). ---

@pytest.mark.parametrize("overrides, message", [
    # An infinite physical parameter or tolerance is not a number to solve with: CVODES crashed
    # on m1 = inf, and tol = inf "solved" at Ipopt's looser secondary tolerances.
    (["model.m1=inf"], "model.m1 = inf: must be finite"),
    (["model.g=inf"], "model.g = inf: must be finite"),
    (["cost.a=inf"], "cost.a = inf: must be finite"),
    # A leg so large or light that its inertias overflow (an OverflowError traceback) or vanish.
    (["model.l1=1e200"], "model.l1 = 1e+200: must be from 1e-06 to 1e+06"),
    (["model.radius=1e300"], "model.radius = 1e+300: must be from 1e-06 to 1e+06"),
    (["model.m1=1e-300", "model.m2=1e-300"], "model.m1 = 1e-300: must be from 1e-06 to 1e+06"),
    (["solver.tol=inf"], "solver.tol = inf: must be finite"),
    # A bound pair can be infinite on its own side only (CasADi asserted on [inf, inf]).
    (["bounds.knee_angle=[inf, inf]"], "bounds.knee_angle = [inf, inf]: the lower bound cannot be +inf"),
    (["bounds.knee_torque=[-inf, -inf]"], "bounds.knee_torque = [-inf, -inf]: the upper bound cannot be -inf"),
    # Bounds that exclude the rest start or the hard end: infeasible whatever the solver does.
    (["bounds.knee_angle=[0.5, 1.0]"], "bounds.knee_angle = [0.5, 1] excludes the start knee_angle = 0"),
    (["bounds.hip_angle=[0.5, 2.0]"], "bounds.hip_angle = [0.5, 2] excludes the start hip_angle = 0"),
    (["bounds.hip_angle=[-1.0, 1.0]"], "bounds.hip_angle = [-1, 1] excludes the end hip_angle = 1.5708"),
    (["terminal.mode=soft", "bounds.knee_angle=[-3.0, -0.5]"], "excludes the start knee_angle = 0"),
])
def test_values_that_cannot_be_solved_are_refused(capsys, tmp_path, overrides, message):
    sets = [arg for o in overrides for arg in ("--set", o)]
    one_line_exit_2(["solve", "--config", PLANAR, "--N", "8", *sets, "--out", str(tmp_path / "r"), "-q"], capsys, message)
    assert not (tmp_path / "r").exists()


def test_roundhouse_knee_bounds_must_hold_the_straight_knee(capsys, tmp_path):
    one_line_exit_2(["solve", "--config", ROUNDHOUSE, "--N", "6", "--set", "bounds.knee_angle=[-3.0, -0.5]",
                     "--out", str(tmp_path / "r"), "-q"], capsys, "excludes the start knee_angle = 0")


def test_a_soft_end_may_lie_outside_the_bounds():
    """Only a hard end is a point the trajectory must reach; a soft end cost may pull anywhere."""
    from kickocp.config import resolve
    from kickocp.kicks import build_problem

    build_problem(resolve({"terminal": {"mode": "soft"}, "bounds": {"hip_angle": [-1.0, 1.0]}}))


def test_config_file_that_is_not_text(capsys, tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00garbage")
    one_line_exit_2(["solve", "--config", str(path), "-q"], capsys, "is not UTF-8 text")


def _corrupt(tmp_path, planar_dir, name, summary=None, arrays=None, npz_bytes=None):
    """A copy of the planar result with one part spoiled."""
    import json
    import shutil

    import numpy as np

    out = tmp_path / name
    shutil.copytree(planar_dir, out)
    if summary is not None:
        (out / "summary.json").write_text(summary(json.loads((out / "summary.json").read_text())))
    if arrays is not None:
        with np.load(out / "trajectory.npz") as data:
            a = {k: data[k] for k in data.files}
        np.savez(out / "trajectory.npz", **arrays(a))
    if npz_bytes is not None:
        (out / "trajectory.npz").write_bytes(npz_bytes((out / "trajectory.npz").read_bytes()))
    return out


def _nan_state(a):
    a["state"] = a["state"].copy()
    a["state"][2, 1] = float("nan")
    return a


CORRUPT = {  # name -> (how it is spoiled, what the one line says)
    "truncated trajectory": (dict(npz_bytes=lambda b: b[:500]), "trajectory.npz is not a readable .npz"),
    "summary not an object": (dict(summary=lambda s: "[1, 2]\n"), "summary.json is not a JSON object"),
    "summary without problem": (dict(summary=lambda s: __import__("json").dumps({k: v for k, v in s.items() if k != "problem"})),
                                "summary.json lacks problem"),
    "state shorter than t": (dict(arrays=lambda a: dict(a, state=a["state"][:3])), "state has 3 rows, t has 31"),
    "summary without config": (dict(summary=lambda s: __import__("json").dumps({k: v for k, v in s.items() if k != "config"})),
                               "summary.json lacks config"),
    "final time not a number": (dict(summary=lambda s: __import__("json").dumps(dict(s, final_time="long"))),
                                "final_time is str 'long'"),
    "state of strings": (dict(arrays=lambda a: dict(a, state=a["state"].astype(str))), "state is <U"),
    "state of one column": (dict(arrays=lambda a: dict(a, state=a["state"][:, 0])), "not 2-dimensional numbers"),
}


@pytest.mark.parametrize("case", sorted(CORRUPT))
def test_corrupt_result_folders(capsys, tmp_path, planar_dir, case):
    spoil, message = CORRUPT[case]
    bad = str(_corrupt(tmp_path, planar_dir, "bad", **spoil))
    one_line_exit_2(["solve", "--config", PLANAR, "--N", "8", "--init", bad, "--out", str(tmp_path / "o"), "-q"], capsys, message)
    one_line_exit_2(["plot", bad, "--out", str(tmp_path / "f")], capsys, message)
    one_line_exit_2(["animate", bad, "--html", str(tmp_path / "a.html")], capsys, message)
    one_line_exit_2(["simulate", "--config", "configs/uncontrolled_planar.toml", "--controls", bad,
                     "--out", str(tmp_path / "s"), "-q"], capsys, message)


def test_result_with_non_finite_values(capsys, tmp_path, planar_dir):
    bad = str(_corrupt(tmp_path, planar_dir, "nan", arrays=_nan_state))
    one_line_exit_2(["solve", "--config", PLANAR, "--N", "8", "--init", bad, "--out", str(tmp_path / "o"), "-q"], capsys,
                    "non-finite values in its state")
    one_line_exit_2(["plot", bad, "--out", str(tmp_path / "f")], capsys, "non-finite values in state")


@pytest.mark.parametrize("argv, message", [
    (["--dpi", "inf"], "--dpi must be positive and at most 1200 (got inf)"),
    (["--dpi", "1e6"], "--dpi must be positive and at most 1200 (got 1000000.0)"),
])
def test_plot_resolution_out_of_range(capsys, tmp_path, planar_dir, argv, message):
    one_line_exit_2(["plot", str(planar_dir), *argv, "--out", str(tmp_path / "f")], capsys, message)
    assert not (tmp_path / "f").exists()


def test_infinite_playback_speed(capsys, tmp_path, planar_dir):
    one_line_exit_2(["animate", str(planar_dir), "--speed", "inf", "--html", str(tmp_path / "k.html")], capsys,
                    "--speed must be positive and finite (got inf)")


def test_python_api_bad_arguments_are_config_errors(planar_result):
    import numpy as np

    import kickocp
    from kickocp.simulate import run

    cases = [
        (lambda: kickocp.solve("configs/planar_front_kick.toml"), "a config is a dict of sections"),
        (lambda: kickocp.resolve([1, 2]), "a config is a dict of sections"),
        (lambda: kickocp.apply_override(kickocp.resolve({}), 5), "--set expects section.key=VALUE"),
        (lambda: kickocp.solve({"method": {"N": 8}}, init="results/front"), "init must be a kickocp.Result"),
        (lambda: kickocp.DirectSolver({"method": {"N": 8}}, init={"t": []}), "init must be a kickocp.Result"),
        (lambda: run({}, controls="results/front"), "controls must be a kickocp.Result"),
    ]
    for call, message in cases:
        with pytest.raises(kickocp.ConfigError, match=message) as error:
            call()
        assert "\n" not in str(error.value)
    # numpy integers are integers (a config built with numpy is valid)
    assert kickocp.resolve({"method": {"N": np.int64(8)}})["method"]["N"] == 8


def test_re_solve_with_a_section_that_is_not_a_table():
    import kickocp

    solver = kickocp.DirectSolver({"method": {"N": 6}}, resolvable=False)
    with pytest.raises(kickocp.ConfigError, match="config key cost: expected a table, got float 2.0"):
        solver.solve(cost=2.0)


def test_a_diverged_solve_is_kept_and_labelled_failed(capsys, tmp_path):
    """An absurd guess drives Ipopt to Invalid_Number_Detected at momenta near 1e300; the CVODES
    defect check of that iterate failed too, and its traceback lost the failed result."""
    import json
    import math

    out = tmp_path / "r"
    assert main(["solve", "--config", PLANAR, "--N", "8", "--set", "guess.knee_flexion=1e300", "--out", str(out), "-q"]) == 1
    assert "kickocp: error" not in capsys.readouterr().err  # (CasADi's own NaN warnings are there)
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["message"] == "Invalid_Number_Detected" and s["max_defect"] == "nan"
    assert (out / "trajectory.npz").is_file()

    import kickocp

    result = kickocp.solve({"method": {"N": 8}, "guess": {"knee_flexion": 1e300}})
    assert result.status == "failed" and math.isnan(result.summary["max_defect"])


@pytest.mark.parametrize("override", ["simulate.t_end=1e9", "simulate.step=1e-300"])
def test_a_simulation_that_would_never_end(capsys, tmp_path, override):
    """Both ran for more than 5 minutes before (1e11 and 1e300 steps)."""
    one_line_exit_2(["simulate", "--config", "configs/uncontrolled_planar.toml", "--set", override,
                     "--out", str(tmp_path / "s"), "-q"], capsys, "steps, more than 1e+07")


@pytest.mark.parametrize("argv, message", [
    (["--config", PLANAR, "--workers", "0"], "--workers 0: give at least 1 worker process"),
    (["--config", PLANAR, "--workers", "2"], "--workers: planar_front_kick as configured is one solve from one start"),
    (["--config", PLANAR, "--scheduler", "tcp://127.0.0.1:1"], "--scheduler: planar_front_kick as configured is one solve"),
    (["--config", "configs/athlete_front_kick.toml", "--workers", "2", "--method", "indirect"],
     "the start strategy runs with the direct methods"),
    (["--config", "configs/athlete_front_kick.toml", "--workers", "2", "--starts", "3"], "does not combine with --init"),
])
def test_workers_only_where_a_start_strategy_runs(capsys, argv, message):
    one_line_exit_2(["solve", *argv, "-q"], capsys, message)
