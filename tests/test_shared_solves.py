"""tests/shared_solves.py, the run's store of shared solves: a result offered by another test (a
command-line solve) is what the next test of the same config loads, without solving again."""

from __future__ import annotations

import fcntl

import numpy as np
import pytest

import shared_solves
from kickocp import load_config, resolve, solve
from kickocp.config import with_values
from kickocp.folders import digest


@pytest.fixture
def store(tmp_path, monkeypatch):
    folder = tmp_path / "store"
    folder.mkdir()
    monkeypatch.setenv(shared_solves.FOLDER, str(folder))
    monkeypatch.setattr(shared_solves, "_loaded", {})
    return folder


def _config():
    return with_values(load_config("configs/planar_front_kick.toml"), {"method": {"N": 8}, "verify": {"max_defect": 1.0}})


def test_an_offered_result_is_loaded_not_solved_again(store, tmp_path, monkeypatch):
    cfg = _config()
    saved = solve(cfg).save(tmp_path / "cli")
    with open(store / f"{digest(resolve(cfg))}.lock", "w") as lock:  # another worker solving it: no wait
        fcntl.flock(lock, fcntl.LOCK_EX)
        assert not shared_solves.offer(saved)
    assert shared_solves.offer(saved)
    assert not shared_solves.offer(saved)  # there already
    monkeypatch.setattr(shared_solves, "solve", lambda cfg: pytest.fail("solved again"))
    shared = shared_solves.shared_solve(cfg)
    assert shared.cost == solve(cfg).cost
    np.testing.assert_array_equal(shared["state"], solve(cfg)["state"])


def test_a_config_not_offered_is_solved_once(store, monkeypatch):
    calls = []
    real = shared_solves.solve
    monkeypatch.setattr(shared_solves, "solve", lambda cfg: calls.append(1) or real(cfg))
    first = shared_solves.shared_solve(_config())
    monkeypatch.setattr(shared_solves, "_loaded", {})  # another worker: loads the saved one
    again = shared_solves.shared_solve(_config())
    assert len(calls) == 1 and again.cost == first.cost
