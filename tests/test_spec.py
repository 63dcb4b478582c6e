"""The run spec (kickocp.spec): a resolved config made once at the edge, typed and frozen.

Its dict is the resolved config to the last key, list and float, so saved summaries and result
folder hashes do not move (kickocp.folders.digest)."""

from __future__ import annotations

import dataclasses
import json
import pickle
from pathlib import Path

import pytest

from kickocp.config import build_spec, load_config, load_spec, resolve
from kickocp.folders import digest
from kickocp.schema import ConfigError
from kickocp.spec import RunSpec, as_spec

CONFIGS = sorted((Path(__file__).parent.parent / "configs").glob("*.toml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_the_spec_is_the_resolved_config_to_the_last_digit(path):
    cfg = load_config(path)
    spec = build_spec(cfg)
    assert spec.to_dict() == cfg
    assert json.dumps(spec.to_dict()) == json.dumps(cfg)  # key order, ints and floats as they were
    assert digest(spec) == digest(cfg)
    assert resolve(spec) == cfg
    assert pickle.loads(pickle.dumps(spec)).to_dict() == cfg  # what a worker process receives
    assert load_spec(path)[0] == spec


def test_sections_are_typed_and_frozen():
    spec = build_spec({"method": {"N": 12}, "solver": {"ipopt": {"mu_init": 0.1}}})
    assert spec.problem == "planar_front_kick" and spec.method.N == 12 and isinstance(spec.method.N, int)
    assert spec.bounds.final_time == tuple(resolve({})["bounds"]["final_time"])  # a list becomes a tuple
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.method.N = 13
    with pytest.raises(TypeError):
        spec.solver.ipopt["mu_init"] = 1.0  # a table is read-only
    with pytest.raises(AttributeError, match="no section 'target'"):
        spec.target  # noqa: B018: a roundhouse section
    assert type(build_spec({}).bounds) is not type(build_spec({"problem": "roundhouse_kick"}).bounds)
    import copy

    for section in (spec.method, spec.solver):  # a section alone: pickled and copied as its table
        assert pickle.loads(pickle.dumps(section)) == section and copy.deepcopy(section) == section


def test_a_change_is_a_new_spec_checked_by_the_edge():
    spec = build_spec({})
    changed = spec.with_values({"cost": {"a": 2.0}})
    assert changed.cost.a == 2.0 and spec.cost.a == 1.0
    assert changed.to_dict() == resolve({"cost": {"a": 2.0}})
    with pytest.raises(ConfigError, match="method.N"):
        spec.with_values({"method": {"N": -1}})
    moved = spec.for_problem("roundhouse_kick")
    assert moved.problem == "roundhouse_kick" and moved.to_dict() == resolve({"problem": "roundhouse_kick"})


def test_overrides_apply_the_problem_first_and_the_file_as_written_is_kept():
    path = Path(__file__).parent.parent / "configs" / "planar_front_kick.toml"
    spec, written = load_spec(path, ["target.hip_angle=1.0", "problem=roundhouse_kick", "method.N=20"])
    assert spec.problem == "roundhouse_kick" and spec.target.hip_angle == 1.0 and spec.method.N == 20
    assert written == build_spec(load_config(path))


def test_a_dict_below_the_edge_is_taken_as_resolved():
    cfg = resolve({"method": {"N": 8}})
    spec = as_spec(cfg)
    assert isinstance(spec, RunSpec) and spec.validator is None and spec.to_dict() == cfg
    assert spec["method"]["N"] == 8 and spec["method"] is not spec["method"]  # transitional reads: copies
    with pytest.raises(ConfigError, match="kickocp.resolve"):
        as_spec({"method": {"N": 8}})  # not resolved: the edge's build_spec resolves it


def test_a_solve_resolves_its_config_once(monkeypatch, tmp_path):
    # The file is checked once at the edge; the overrides, the coarse start's spec (method.N) and
    # every later change check only what they change (issue 20: it was 4 full checks, 39 for an
    # athlete kick's mesh levels and starts).
    import kickocp.config as config
    from kickocp.cli import main

    calls = []
    real = config.resolve
    monkeypatch.setattr(config, "resolve", lambda given=None: calls.append(1) or real(given))
    path = Path(__file__).parent.parent / "configs" / "planar_front_kick.toml"
    args = ["solve", "--config", str(path), "--N", "40", "--set", "method.refine_from=10", "--set", "cost.a=1.5",
            "-q", "--out", str(tmp_path / "r")]
    assert main(args) == 0
    assert len(calls) == 1
    from kickocp import load

    saved = load(tmp_path / "r")
    assert saved.summary["coarse_start"]["N"] == 10  # the coarse start's spec was made below the edge
    assert saved.config == real(load_config(path) | {"method": {**load_config(path)["method"], "N": 40, "refine_from": 10},
                                                     "cost": {**load_config(path)["cost"], "a": 1.5}})


def test_a_pickled_spec_keeps_the_edges_checks():
    """A study worker's start (kickocp.starts' torus guess) moves its spec to the planar kick,
    which needs the validator the edge lent it: pickling (Dask) keeps it."""
    import pickle

    from kickocp.config import build_spec
    from kickocp.schema import ConfigError

    spec = pickle.loads(pickle.dumps(build_spec({"problem": "roundhouse_kick", "method": {"N": 20}})))
    assert spec.validator is not None and spec.method.N == 20
    assert spec.for_problem("planar_front_kick", drop_own=True).problem == "planar_front_kick"
    with pytest.raises(ConfigError):
        spec.with_values({"method": {"N": -1}})
