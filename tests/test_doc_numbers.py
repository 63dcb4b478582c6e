"""The optima the docs quote are the optima the code computes: the numbers are read from the docs.

Each planar (config, method) pair the docs quote is solved once (each well under a second) and
compared with every quote of it: to 1e-9 relative where a doc prints ten digits or more, and
otherwise to the doc's printed precision (the quote must be the computed value rounded). So an
edit of a number in the docs is checked as much as a change in the code. Iteration counts are not
checked: they are a property of the solver's path, not of the optimum.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from kickocp.config import apply_override, load_config
from shared_solves import shared_solve

ROOT = Path(__file__).resolve().parents[1]
NUMBER = r"[0-9]+\.[0-9]+"

METHODS = {"Radau-3 collocation": "collocation", "MS, RK4×4": "ms", "multiple shooting, RK4×4": "ms"}
README_KICKS = {"planar front kick": "planar_front_kick", "planar, thesis torques": "planar_front_kick_thesis"}


def table_rows(text: str, heading: str) -> list[list[str]]:
    """The cells of the first Markdown table after ``heading``, header and rule dropped."""
    start = text.index(heading)
    lines = text[start:].splitlines()[1:]
    first = next(i for i, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[first:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows[2:]


def quotes() -> list[tuple[str, str, str, str, str]]:
    """``(where, config, method, cost, t1)`` for every quoted planar direct optimum at N = 60."""
    found = []
    direct = (ROOT / "docs" / "direct.md").read_text()
    for config, method, cost, t1, *_ in table_rows(direct, "## Measured (this machine, N = 60)"):
        found.append(("docs/direct.md table", config, METHODS[method], cost, t1))
    m = re.search(rf"reach the same optimum, J = ({NUMBER}), t1 = ({NUMBER})\s+\(N = 60 Radau-3\)", direct)
    assert m, "docs/direct.md no longer quotes the optimum all guesses reach"
    found.append(("docs/direct.md initial guesses", "planar_front_kick", "collocation", m[1], m[2]))

    readme = (ROOT / "README.md").read_text()
    for kick, method, N, cost, t1, *_ in table_rows(readme, "## Results (measured here)"):
        if kick in README_KICKS and method in METHODS:
            assert N == "60", f"README quotes {kick} {method} at N = {N}"
            found.append(("README.md results", README_KICKS[kick], METHODS[method], cost, t1))
    m = re.search(rf"planar_front_kick by radau collocation, degree 3, N=60: SOLVED\n\s+cost ({NUMBER})\s+final time "
                  rf"t1 = ({NUMBER})", readme)
    assert m, "README.md no longer shows the planar solve's summary"
    found.append(("README.md summary", "planar_front_kick", "collocation", m[1], m[2]))
    return found


QUOTES = quotes()


def test_the_docs_quote_the_optima_this_test_expects():
    """The test must not pass vacuously: the three optima the review asked to pin are quoted."""
    pairs = {(c, m) for _, c, m, _, _ in QUOTES}
    assert {("planar_front_kick", "collocation"), ("planar_front_kick", "ms"),
            ("planar_front_kick_thesis", "collocation")} <= pairs
    table = [q for q in QUOTES if q[0] == "docs/direct.md table"]
    assert ("planar_front_kick", "collocation", "4.0232227465", "2.420903") in [q[1:] for q in table]
    assert ("planar_front_kick", "ms", "4.0239427485", "2.421126") in [q[1:] for q in table]
    assert ("planar_front_kick_thesis", "collocation", "3.9701410711", "2.548682") in [q[1:] for q in table]


@pytest.fixture(scope="module")
def optimum():
    solved = {}

    def get(config: str, method: str):
        if (config, method) not in solved:
            cfg = apply_override(load_config(ROOT / "configs" / f"{config}.toml"), f"method.name={method}")
            m = cfg["method"]
            # The labels the docs use must describe what runs.
            assert m["N"] == 60 and (m["scheme"], m["degree"]) == ("radau", 3) and m["substeps"] == 4
            result = shared_solve(cfg)  # once per test run: test_verify's quoted table solves the same configs
            assert result.solved, result.summary["message"]
            solved[config, method] = (result.cost, result.final_time)
        return solved[config, method]

    return get


def agrees(computed: float, quoted: str) -> bool:
    """To 1e-9 relative, or to the quote's last printed digit when it prints fewer than ten."""
    decimals = len(quoted.split(".")[1])
    value = float(quoted)
    tolerance = max(1e-9 * abs(value), 0.5 * 10.0 ** -decimals * (1 + 1e-9))
    return abs(computed - value) <= tolerance


@pytest.mark.parametrize("where, config, method, cost, t1", QUOTES,
                         ids=[f"{q[0]}:{q[1]}:{q[2]}" for q in QUOTES])
def test_quoted_optimum_is_the_computed_one(optimum, where, config, method, cost, t1):
    J, T = optimum(config, method)
    assert agrees(J, cost), f"{where} quotes cost {cost} for {config} ({method}); computed {J:.12g}"
    assert agrees(T, t1), f"{where} quotes t1 {t1} for {config} ({method}); computed {T:.12g}"
