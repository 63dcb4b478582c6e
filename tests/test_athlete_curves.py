"""docs/athlete.md's roundhouse curves (scripts/athlete_curves.py --kick roundhouse): six of the
quoted points solved again by the default solve, each quote the computed value rounded to its
printed digits."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))


def table_after(text: str, header: str) -> dict[str, list[str]]:
    lines = text[text.index(header):].splitlines()[2:]
    rows = {}
    for line in lines:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


def rounded_equal(quote: str, value: float) -> bool:
    decimals = len(quote.split(".")[1])
    return abs(float(quote) - value) <= 0.5 * 10.0 ** -decimals + 1e-12


TEXT = (ROOT / "docs" / "athlete.md").read_text()
BUDGETS = table_after(TEXT, "| time budget (s) | J | toe speed along the strike (m/s) | t1 (s) |")
DISTANCES = table_after(TEXT, "| target distance (m) | min_time t1 (s) | toe speed along the strike (m/s) |")


def test_the_tables_quote_the_scripts_grid():
    import athlete_curves

    _, budgets, distances, *_ = athlete_curves.KICKS["roundhouse"]
    assert [float(b) for b in BUDGETS] == list(budgets)
    assert [float(d) for d in DISTANCES] == list(distances)


# Six points of the curves are re-solved here, each by the default strategy (20-70 CPU-s each with
# the kick styles): the tightest and a middle budget, and four distances (0.900 m: a saddle from
# the wind-ups, a strict local minimum from the kick styles).
@pytest.mark.slow
@pytest.mark.parametrize("budget", ["0.30", "0.45"])
def test_roundhouse_max_speed_against_the_budget(budget):
    import athlete_curves

    ((_, toe, t1, status, cost),) = athlete_curves.budget_curve("athlete_roundhouse_kick", (float(budget),))
    quote_cost, quote_toe, quote_t1 = BUDGETS[budget]
    assert status == "solved"
    assert rounded_equal(quote_cost, cost) and rounded_equal(quote_toe, toe) and rounded_equal(quote_t1, t1)


@pytest.mark.slow
@pytest.mark.parametrize("distance", ["0.850", "0.900", "0.950", "1.050"])  # 0.950: a saddle before the active set
# read slack against multiplier
def test_roundhouse_min_time_against_the_distance(distance):
    import athlete_curves

    ((_, t1, toe, status, _),) = athlete_curves.distance_curve("athlete_roundhouse_kick", (float(distance),))
    quote_t1, quote_toe = DISTANCES[distance]
    assert status == "solved" and np.isfinite(t1)
    assert rounded_equal(quote_t1, t1) and rounded_equal(quote_toe, toe)
