"""The replay table of docs/simulate.md: solved planar kicks replayed open-loop by gauss6.

Each (transcription, N) solves configs/planar_front_kick.toml, then `kickocp simulate --controls`
(its API, :func:`kickocp.simulate.run`) replays the solved torques with gauss6 at step 0.002 and
reports how far the replay lands from the solution, against the solve's own `max_defect`.

    PYTHONPATH=$PWD python scripts/replay_table.py

Prints the Markdown table (tests/test_doc_tables.py regenerates and compares it).
"""

from __future__ import annotations

from pathlib import Path

import kickocp
from kickocp.config import apply_override, load_config
from kickocp.simulate import run

ROOT = Path(__file__).resolve().parents[1]
CASES = (("collocation", 10), ("collocation", 20), ("collocation", 40), ("ms", 20), ("ms", 40), ("ms", 80))
LABELS = {"collocation": "radau collocation, degree 3", "ms": "multiple shooting, RK4 x4"}
COLUMNS = ("transcription", "N", "max_defect", "terminal_miss", "node_deviation_max", "energy balance error")


def rows(cases=CASES, step=0.002) -> list[dict]:
    replay = apply_override(apply_override(load_config(ROOT / "configs" / "uncontrolled_planar.toml"),
                                           'simulate.integrator="gauss6"'), f"simulate.step={step}")
    out = []
    for method, N in cases:
        cfg = load_config(ROOT / "configs" / "planar_front_kick.toml")
        cfg["method"].update(name=method, N=N)
        solved = kickocp.solve(cfg)
        s = run(replay, solved).summary
        out.append({"method": method, "N": N, "solved": solved.solved, "max_defect": solved.summary["max_defect"],
                    "terminal_miss": s["terminal_miss"], "node_deviation_max": s["node_deviation_max"],
                    "energy_error_max": s["energy_error_max"]})
    return out


def markdown(table) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in table:
        lines.append(f"| {LABELS[r['method']]} | {r['N']} | {r['max_defect']:.1e} | {r['terminal_miss']:.1e} | "
                     f"{r['node_deviation_max']:.1e} | {r['energy_error_max']:.0e} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(rows()))
