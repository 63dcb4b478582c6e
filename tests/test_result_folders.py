"""Default result folders: named by what ran, never shared by runs that differ, replaced whole."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from kickocp import load
from kickocp.cli import main
from kickocp.config import apply_override, load_config
from kickocp.folders import default_folder, digest, replace_folder, solve_tag

ROOT = Path(__file__).resolve().parents[1]
PLANAR = str(ROOT / "configs" / "planar_front_kick.toml")
UNCONTROLLED = str(ROOT / "configs" / "uncontrolled_planar.toml")
WRITTEN = re.compile(r"^  written to (\S+)/( \((\S+) points to it\))?$", re.M)


# N = 20: at N = 12 the planar mesh misses the dynamics by 3e-3 (> verify.max_defect), exit 1.
def cli(capsys, *argv):
    """Run the CLI in-process; (exit code, the folder it says it wrote, the alias it names)."""
    code = main(list(argv))
    out = capsys.readouterr().out
    m = WRITTEN.search(out)
    assert m, f"no 'written to' line in:\n{out}"
    return code, Path(m[1]), (Path(m[3]) if m[3] else None), out


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_digest_sees_every_value_and_no_order():
    cfg = load_config(PLANAR)
    assert digest(cfg) == digest(load_config(PLANAR))
    assert digest(cfg) == digest(dict(reversed(list(cfg.items()))))  # key order is not identity
    assert digest(cfg) != digest(apply_override(cfg, "cost.a=1.0000000000000002"))  # one ulp is
    assert digest({"x": 1.0}) != digest({"x": "1.0"})


def test_runs_that_differ_write_different_folders_and_the_printed_one_holds_the_result(in_tmp, capsys):
    code_n, out_n, alias_n, text = cli(capsys, "solve", "--config", PLANAR, "--N", "20")
    code_a, out_a, alias_a, _ = cli(capsys, "solve", "--config", PLANAR, "--N", "20", "--set", "cost.a=2.0")
    assert code_n == code_a == 0
    assert out_n != out_a and out_n.parent == out_a.parent == Path("results")
    assert out_n.name.startswith("planar_front_kick-collocation-N20-")
    assert alias_n is None and alias_a is None and not Path("results/planar_front_kick").exists()  # overrides
    first, second = load(out_n), load(out_a)
    assert first.config["cost"]["a"] == 1.0 and second.config["cost"]["a"] == 2.0
    assert first["state"].shape[0] > 20 and second.cost > first.cost  # dearer hip torque, dearer kick
    printed = float(re.search(r"cost (\S+)", text)[1])
    assert printed == pytest.approx(first.cost, rel=1e-9)
    assert out_n == default_folder(PLANAR, first.config, solve_tag(first.config), {})[0]


def test_the_same_run_reuses_its_folder_and_replaces_it_whole(in_tmp, capsys):
    _, out, _, _ = cli(capsys, "solve", "--config", PLANAR, "--N", "20")
    (out / "figures").mkdir()
    (out / "figures" / "fig3_4_kick_diagram.png").write_bytes(b"an older figure")
    (out / "notes.txt").write_text("left by hand")
    _, again, _, _ = cli(capsys, "solve", "--config", PLANAR, "--N", "20")
    assert again == out
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectory.npz"]
    assert not [p for p in Path("results").iterdir() if p.name.startswith(".")]  # no temporary left


def test_the_config_as_written_gets_the_short_name_and_warm_starts_and_replays_read_it(in_tmp, capsys):
    code, plain, alias, _ = cli(capsys, "solve", "--config", PLANAR)
    assert code == 0 and alias == Path("results/planar_front_kick") and alias.resolve() == plain.resolve()
    _, other, other_alias, _ = cli(capsys, "solve", "--config", PLANAR, "--set", "cost.a=2.0")
    assert other_alias is None and alias.resolve() == plain.resolve()  # still the run as written
    _, warm, warm_alias, _ = cli(capsys, "solve", "--config", PLANAR, "--init", "results/planar_front_kick")
    assert warm_alias is None and warm not in (plain, other) and "-init-" in warm.name
    assert load(warm).cost == pytest.approx(load(plain).cost, rel=1e-8)  # from the run as written, same optimum
    assert load(plain).cost == pytest.approx(4.0232227465, rel=1e-9)  # the folder the warm start read is intact

    code, sim, sim_alias, _ = cli(capsys, "simulate", "--config", UNCONTROLLED, "--set", "simulate.t_end=1.0")
    code_r, replay, replay_alias, _ = cli(capsys, "simulate", "--config", UNCONTROLLED,
                                          "--controls", "results/planar_front_kick")
    assert code == code_r == 0 and replay != sim and sim_alias is None and replay_alias is None
    assert "-replay-" in replay.name
    assert load(sim).summary["config"]["simulate"]["t_end"] == 1.0  # not overwritten by the replay
    assert load(replay).final_time == pytest.approx(load(plain).final_time)


def test_out_writes_exactly_there_and_refuses_a_folder_that_is_not_a_result(in_tmp, capsys):
    code, out, alias, _ = cli(capsys, "solve", "--config", PLANAR, "--N", "20", "--out", "mine")
    assert code == 0 and out == Path("mine") and alias is None and load("mine").summary["N"] == 20
    Path("papers").mkdir()
    (Path("papers") / "thesis.pdf").write_text("not a result")
    assert main(["solve", "--config", PLANAR, "--N", "20", "--out", "papers"]) == 2
    assert "is not a kickocp result folder" in capsys.readouterr().err
    assert sorted(p.name for p in Path("papers").iterdir()) == ["thesis.pdf"]


def test_replace_folder_keeps_the_old_folder_when_writing_fails(tmp_path):
    target = tmp_path / "res"
    replace_folder(target, lambda d: (d / "summary.json").write_text("{}"))

    def broken(d):
        (d / "summary.json").write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        replace_folder(target, broken)
    assert (target / "summary.json").read_text() == "{}"
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_the_readme_shows_the_folder_the_planar_solve_writes():
    readme = (ROOT / "README.md").read_text()
    m = re.search(r"written to (results/planar_front_kick-\S+)/ \(results/planar_front_kick points to it\)", readme)
    assert m, "README no longer shows where the planar solve writes"
    cfg = load_config(PLANAR)
    folder = str(default_folder(PLANAR, cfg, solve_tag(cfg), {})[0])
    assert m[1] == folder, f"README.md shows {m[1]}; the planar solve now writes {folder} (its resolved config changed): update README.md"


def test_a_foreign_folder_at_the_short_name_is_left_alone_and_said(in_tmp, capsys):
    Path("results/planar_front_kick").mkdir(parents=True)
    (Path("results/planar_front_kick") / "mine.txt").write_text("keep")
    assert main(["solve", "--config", PLANAR]) == 0
    out = capsys.readouterr().out
    assert "results/planar_front_kick is not a kickocp result or link: left as is" in out
    assert [p.name for p in Path("results/planar_front_kick").iterdir()] == ["mine.txt"]


def test_an_older_real_result_folder_at_the_short_name_becomes_the_link(in_tmp, capsys):
    _, written, _, _ = cli(capsys, "solve", "--config", PLANAR, "--N", "20", "--out", "results/planar_front_kick")
    assert not written.is_symlink()  # what an older kickocp wrote by default
    _, plain, alias, _ = cli(capsys, "solve", "--config", PLANAR)
    assert alias.is_symlink() and load(alias).summary["N"] == 60 and alias.resolve() == plain.resolve()


def test_a_result_whose_files_cannot_be_flushed_to_disk_is_not_written(tmp_path, monkeypatch, planar_result):
    """Result.save flushes its files concurrently (kickocp.result._write_durably): a failing
    flush, in whichever thread, fails the save and leaves the earlier result in place."""
    import os

    target = tmp_path / "res"
    planar_result.save(target)
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    real = os.fsync
    calls = []

    def failing_second(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(5, "Input/output error")
        return real(fd)

    monkeypatch.setattr(os, "fsync", failing_second)
    with pytest.raises(OSError):
        planar_result.save(target)
    monkeypatch.setattr(os, "fsync", real)
    assert len(calls) == 2
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["res"]
    assert load(target).cost == planar_result.cost
