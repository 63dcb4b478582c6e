"""docs/athlete.md's "Why the roundhouse swings out first": its numbers are the optimum's
(scripts/roundhouse_windup.py on a fresh default solve of configs/athlete_roundhouse_kick.toml)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from script_module import load_script

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_doc_quotes_the_optimums_wind_up(default_solve):
    result = default_solve("athlete_roundhouse_kick")
    assert result.solved
    w = load_script("roundhouse_windup").windup(result)
    text = (ROOT / "docs" / "athlete.md").read_text()
    para = text[text.index("**Why the roundhouse swings out first.**"):]
    para = para[:para.index("\n\n")]
    quoted = [float(x) for x in re.findall(r"(-?\d+\.\d+) (?:m/s|s|m)\b", para.replace("−", "-"))]
    expected = [w["min_speed_along_strike"], w["time_of_min_speed"], w["max_excursion_against_strike"],
                w["time_of_max_excursion"], w["max_behind_hip"], w["time_behind_hip"],
                w["speed_along_strike_at_target"], w["final_time"]]
    assert w["min_speed_along_strike"] < -5 and w["max_excursion_against_strike"] > 0.5  # the wind-up itself
    assert quoted[:8] == pytest.approx(expected, abs=6e-3)
