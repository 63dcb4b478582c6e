"""Small things the CLI says (docs: README "Using it"): a results/<config> link is no --out, a
replaced folder's figures are announced, plurals and paths printed as they are."""

from __future__ import annotations

import shutil
import types
from pathlib import Path

import numpy as np

from kickocp.cli import main

PLANAR = "configs/planar_front_kick.toml"


def test_out_on_a_results_link_is_refused_and_the_link_kept(tmp_path, capsys):
    target = tmp_path / "planar_front_kick-collocation-N60-0123456789"
    target.mkdir()
    link = tmp_path / "planar_front_kick"
    link.symlink_to(target.name)
    assert main(["solve", "--config", PLANAR, "--out", str(link)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "is a link to the latest plain run" in err
    assert link.is_symlink() and link.resolve() == target.resolve()


def test_a_repeated_solve_says_it_removed_the_figures(planar_dir, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(planar_dir, out)
    (out / "figures").mkdir()
    (out / "figures" / "fig1.png").write_bytes(b"png")
    assert main(["solve", "--config", PLANAR, "--N", "30", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"replaced {out}/ whole: the figures/ drawn there for the earlier result are removed" in printed
    assert not (out / "figures").exists()
    assert main(["solve", "--config", PLANAR, "--N", "30", "--out", str(out)]) == 0  # nothing to remove: no line
    assert "figures/ drawn there" not in capsys.readouterr().out


def test_one_figure_file_is_singular(planar_dir, tmp_path, capsys, monkeypatch):
    import kickocp.viz.figures as figures

    monkeypatch.setattr(figures, "plot_results", lambda *a, **k: [tmp_path / "a.png"])
    assert main(["plot", str(planar_dir), "--out", str(tmp_path / "f")]) == 0
    assert capsys.readouterr().out.strip().endswith(f"1 figure file written to {tmp_path / 'f'}/")


def test_the_export_message_has_no_double_slash(planar_dir, tmp_path, capsys, monkeypatch):
    import kickocp.export as export

    motion = types.SimpleNamespace(t=np.linspace(0, 2.4, 1201))
    fake = types.SimpleNamespace(files={"model": Path("leg.osim")}, motion=motion)
    monkeypatch.setattr(export, "to_opensim", lambda *a, **k: fake)
    assert main(["export", str(planar_dir), "--opensim", f"{tmp_path}/out/"]) == 0
    printed = capsys.readouterr().out
    assert f"to {tmp_path}/out/ (" in printed and "//" not in printed
