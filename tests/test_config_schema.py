"""The config schema per problem family: shared sections, a family's own, foreign keys refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import kickocp
from kickocp.cli import main
from kickocp.config import SCHEMA, ConfigError, apply_override, for_problem, from_saved, load_config, resolve, schema_for
from kickocp.kicks import PROBLEMS, Family
from kickocp.schema import Key

FAMILIES = sorted(PROBLEMS)


@pytest.mark.parametrize("problem", FAMILIES)
def test_a_resolved_config_resolves_to_itself(problem):
    cfg = resolve({"problem": problem})
    assert resolve(cfg) == cfg
    assert set(cfg) == set(schema_for(problem))
    for section in SCHEMA:  # the shared sections are in every family's config
        assert section in cfg


def test_families_declare_sections_of_keys_and_do_not_redeclare_shared_ones():
    assert kickocp.config.PROBLEMS is PROBLEMS  # one registry
    for name, family in PROBLEMS.items():
        assert isinstance(family, Family) and family.name == name
        assert not set(family.sections) & set(SCHEMA), name
        for section, keys in family.sections.items():
            assert keys and all(isinstance(k, Key) for k in keys.values()), (name, section)


@pytest.mark.parametrize("given, message", [
    ({"target": {"hip_angle": 1.0}}, "config key 'target' does not apply to problem 'planar_front_kick' (only to roundhouse_kick)"),
    ({"problem": "roundhouse_kick", "bounds": {"hip_angle": [0.0, 1.0]}},
     "config key 'bounds.hip_angle' does not apply to problem 'roundhouse_kick' (only to planar_front_kick)"),
    ({"problem": "roundhouse_kick", "path": {"hip_rate": [-1.0, 1.0]}},
     "config key 'path' does not apply to problem 'roundhouse_kick' (only to planar_front_kick)"),
    ({"guess": {"thigh_twist": 0.5}}, "config key 'guess.thigh_twist' does not apply to problem 'planar_front_kick'"),
    ({"model": {"l3": 1.0}}, "unknown config key 'model.l3' (known here: "),
    ({"problem": "pendulum"}, "config key problem = 'pendulum': must be one of 'planar_front_kick', 'roundhouse_kick'"),
])
def test_foreign_and_unknown_keys_are_refused_in_one_line(given, message):
    with pytest.raises(ConfigError) as info:
        resolve(given)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_set_problem_moves_a_config_to_the_other_family():
    rh = load_config("configs/roundhouse_kick.toml")
    planar = apply_override(rh, "problem=planar_front_kick")
    assert planar == resolve({**{k: v for k, v in rh.items() if k not in ("target", "guess", "problem")},
                              "problem": "planar_front_kick",
                              "guess": {k: v for k, v in rh["guess"].items() if k != "thigh_twist"}})
    back = apply_override(planar, "problem=roundhouse_kick")
    assert back["target"] == resolve({"problem": "roundhouse_kick"})["target"]
    assert back["method"] == rh["method"] and back["model"] == rh["model"]
    # A family's own key at a non-default value would silently vanish: refused instead.
    changed = apply_override(rh, "target.hip_angle=1.0")
    with pytest.raises(ConfigError, match=r"\[target\] does not apply to problem 'planar_front_kick'"):
        apply_override(changed, "problem=planar_front_kick")
    assert for_problem(changed, "planar_front_kick", drop_own=True)["problem"] == "planar_front_kick"


def test_cli_applies_a_problem_override_before_the_keys_it_brings(tmp_path):
    # target.* exists only once problem = roundhouse_kick: the order on the command line does not matter
    code = main(["solve", "--config", "configs/planar_front_kick.toml", "--set", "target.hip_angle=3.0",
                 "--set", "problem=roundhouse_kick", "--N", "6", "--set", "method.refine_from=0",
                 "--set", "solver.max_iter=1", "-q", "--out", str(tmp_path / "rh")])
    assert code in (0, 1)
    saved = json.loads((tmp_path / "rh" / "summary.json").read_text())
    assert saved["config"]["problem"] == "roundhouse_kick" and saved["config"]["target"]["hip_angle"] == 3.0


def _old_layout(folder, legacy: dict):
    """Rewrite a result's summary.json as the flat schema of earlier versions wrote it."""
    path = folder / "summary.json"
    summary = json.loads(path.read_text())
    for section, values in legacy.items():
        summary["config"].setdefault(section, {}).update(values)
    for key in ("schema_version", "geometry"):  # neither existed then (kickocp.legacy.upgrade)
        summary.pop(key, None)
    path.write_text(json.dumps(summary))


def test_results_saved_by_the_flat_schema_still_load_and_replay(tmp_path):
    cfg = resolve({"method": {"N": 20}})  # N = 10 misses the dynamics by 5e-3 (> verify.max_defect): not "solved"
    kickocp.solve(cfg).save(tmp_path / "planar")
    _old_layout(tmp_path / "planar", {"target": {"hip_axis": [0.0, 1 / math.sqrt(2), 1 / math.sqrt(2)], "hip_angle": math.pi},
                                      "guess": {"thigh_twist": 0.0}})
    old = kickocp.load(tmp_path / "planar")
    assert resolve(old.config) == cfg
    again = kickocp.solve(cfg, init=old)  # warm start from it
    assert again.solved
    from kickocp.simulate import run
    replay = run(resolve({}), controls=old)
    assert replay.summary["status"] == "simulated"
    # the roundhouse kick's old extra keys: bounds.hip_angle and [path], at their (infinite) defaults
    rh = {"problem": "roundhouse_kick", "bounds": {"hip_angle": [-math.inf, math.inf]}, "path": {"hip_rate": [-math.inf, math.inf]}}
    assert resolve(from_saved(rh)) == resolve({"problem": "roundhouse_kick"})
    # a key no layout ever had is still refused
    with pytest.raises(ConfigError, match="unknown config key 'model.l3'"):
        resolve(from_saved({"model": {"l3": 1.0}}))
    assert np.isfinite(again.summary["cost"])
