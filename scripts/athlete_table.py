"""Regenerate the table of computed athlete-kick figures in docs/athlete.md (SPEC §7).

Solves the four shipped athlete configs by their default (``kickocp solve``) and prints the
Markdown table; ``--write`` replaces the table between the markers in docs/athlete.md.
tests/test_athlete_table.py checks the doc's numbers against fresh solves.

    python scripts/athlete_table.py [--write]
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from kickocp.config import load_config
from kickocp.solve import solve

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("athlete_front_kick", "athlete_front_kick_min_time", "athlete_roundhouse_kick", "athlete_roundhouse_kick_min_time")
BEGIN, END = "<!-- athlete-table: scripts/athlete_table.py -->", "<!-- /athlete-table -->"
HEADER = ("| config | objective | toe speed at target (m/s) | along strike (m/s) | peak toe speed (m/s) | kick time t1 (s) "
          "| peak knee extension speed (rad/s) | knee at impact (% of full extension) |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- |")


def row(name: str) -> str:
    result = solve(load_config(ROOT / "configs" / f"{name}.toml"))
    if not result.solved:
        raise SystemExit(f"{name}: {result.summary['message']}")
    k = result.summary["kick"]
    along = f"{k['toe_speed_along_strike']:.3f}" if "toe_speed_along_strike" in k else "-"
    return (f"| {name} | {result.summary['config']['kick']['objective']} | {k['toe_speed_at_target']:.3f} | {along} "
            f"| {k['peak_toe_speed']:.3f} | {result.final_time:.4f} | {k['peak_knee_extension_speed']:.2f} "
            f"| {k['knee_extension_at_impact_percent']:.1f} |")


def table() -> str:
    return "\n".join([HEADER, *(row(name) for name in CONFIGS)])


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", action="store_true", help="replace the table in docs/athlete.md")
    args = ap.parse_args()
    text = table()
    print(text)
    if args.write:
        doc = ROOT / "docs" / "athlete.md"
        old = doc.read_text()
        new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: f"{BEGIN}\n{text}\n{END}", old, flags=re.S)
        doc.write_text(new)
