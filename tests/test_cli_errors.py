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
    from kickocp.config import resolve
    from kickocp.starts import GuessFailed, torus_guess

    with pytest.raises(GuessFailed) as failure:
        torus_guess(resolve({"problem": "roundhouse_kick", "solver": {"max_iter": 1}}))
    assert failure.value.result.status == "failed" and failure.value.result.summary["problem"] == "planar_front_kick"
