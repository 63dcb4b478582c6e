"""The numbers of docs/indirect.md's "Trust" section are the ones the code computes.

The table is read from the doc and each row recomputed by scripts/indirect_trust.py's ``measure``:
cost, t1, conjugate times, ‖J‖∞, the rounding model and Newton's τ to the printed digits (the
quote must be the computed value rounded); rounding-level numbers (the measured spread, the ratio,
Newton's residuals after the first step, the re-evaluated |F|) to a factor of 30, as the doc says
(rounding noise: measured on two machines, up to 18x apart).
The prose numbers are checked against the table or recomputed.
"""

from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from shared_solves import shared_solve
from test_doc_numbers import table_rows

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import indirect_trust  # noqa: E402

DOC = (ROOT / "docs" / "indirect.md").read_text()
SECTION = DOC[DOC.index("## Trust: what"):DOC.index("## Config: `[indirect]`")]
TABLE = "### Measured on the shipped kicks"
ROWS = table_rows(DOC, TABLE)
_measured = {}


def measured(config, mode):
    key = (config, mode)
    if key not in _measured:
        # the extremal by solve_indirect, once per test run (other test files shoot the same kicks)
        _measured[key] = indirect_trust.measure(f"configs/{config}.toml", mode, solved=shared_solve)
    return _measured[key]


def printed_digits(text: str) -> float:
    """Half a unit of the last printed digit (of the mantissa for 1.2e-09 forms)."""
    mantissa, _, exponent = text.partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 0.5 * 10.0 ** (-decimals) * 10.0 ** (int(exponent) if exponent else 0)


def assert_rounded(computed: float, quoted: str, what: str):
    assert abs(computed - float(quoted)) <= printed_digits(quoted) * (1 + 1e-9) + 1e-12 * abs(computed), \
        f"{what}: computed {computed!r}, doc says {quoted}"


def assert_factor(computed: float, quoted: str, what: str, factor: float = 30.0):
    assert float(quoted) / factor <= computed <= float(quoted) * factor, f"{what}: computed {computed:.3g}, doc says {quoted}"


def assert_time(computed, quoted, what):
    if quoted == "none":
        assert computed is None, f"{what}: computed {computed}, doc says none"
    else:
        assert computed is not None, f"{what}: computed none, doc says {quoted}"
        assert_rounded(computed, quoted, what)


def test_the_table_lists_every_shipped_kick_with_both_ends():
    assert {(r[0], r[1]) for r in ROWS} == {(c, m) for c in ("planar_front_kick", "planar_front_kick_thesis", "roundhouse_kick")
                                            for m in ("hard", "soft")}
    assert all(r[2] == "solved" for r in ROWS)


@pytest.mark.slow
@pytest.mark.parametrize("row", [pytest.param(r, id=f"{r[0]}-{r[1]}") for r in ROWS])
def test_quoted_row_is_the_computed_one(row):
    config, mode, status, cost, t1, conj, conj3, J, model, spread, ratio, tau, history, reeval = row
    m = measured(config, mode)
    what = f"{config} {mode}"
    assert m["status"] == status, m["message"]
    assert_rounded(m["cost"], cost, what + " cost")
    assert_rounded(m["final_time"], t1, what + " t1")
    assert_time(m["conjugate_time"], conj, what + " conjugate time")
    assert_time(m["conjugate_time_3t1"], conj3, what + " conjugate time continued to 3 t1")
    assert abs(m["J_norm"] - float(J)) <= 0.5 * 10 ** (np.floor(np.log10(float(J))) - 2), what + " ‖J‖∞"
    assert_rounded(m["model"], model, what + " rounding model")
    assert_rounded(m["newton_tolerance"], tau, what + " Newton tolerance")
    assert_factor(m["spread"], spread, what + " spread")
    assert_factor(m["ratio"], ratio, what + " ratio")
    steps = [h.strip() for h in history.split(",")]
    assert len(steps) == len(m["newton_history"]), what + " Newton steps"
    assert_rounded(m["newton_history"][0], steps[0], what + " warm-start residual")
    for k, (h, q) in enumerate(zip(m["newton_history"][1:], steps[1:]), 1):
        assert_factor(h, q, f"{what} Newton residual {k}")
    assert_factor(m["verified_shooting_residual"], reeval, what + " re-evaluated residual")
    # the claims the table backs: verified with a margin, Newton's τ covers the measured floor
    assert m["verified_shooting_residual"] <= 1e-7 / 10
    assert m["spread"] < m["newton_tolerance"]


def column(i):
    return [float(r[i]) for r in ROWS]


def test_the_prose_quotes_the_table():
    assert re.search(r"spread of F .* is 2\.8 to 10\.7 times the model", SECTION, re.S)
    assert (min(column(10)), max(column(10))) == (2.8, 10.7)
    assert "margin of about 2" in SECTION and round(20 / max(column(10))) == 2
    worst = max(column(13))
    assert f"{worst:.1e}" == "6.6e-09" and "6.6e-09 (roundhouse, soft end), 15 times" in SECTION
    assert round(1e-7 / worst) == 15
    J = {(r[0], r[1]): r[7] for r in ROWS}
    assert (f"({J['planar_front_kick', 'soft']} planar, {J['roundhouse_kick', 'soft']} roundhouse, against "
            f"{J['planar_front_kick', 'hard']} and\n{J['roundhouse_kick', 'hard']} with the hard end)") in SECTION
    conj3 = {(r[0], r[1]): r[6] for r in ROWS}
    t1 = {(r[0], r[1]): float(r[4]) for r in ROWS}
    for key, ratio in ((("planar_front_kick", "hard"), "1.99"), (("planar_front_kick_thesis", "hard"), "1.78")):
        assert f"{conj3[key]} ({ratio} t1)" in SECTION
        assert f"{float(conj3[key]) / t1[key]:.2f}" == ratio
    assert f"the thesis soft end at\n{conj3['planar_front_kick_thesis', 'soft']}" in SECTION
    assert all(conj3[k] == "none" for k in (("planar_front_kick", "soft"), ("roundhouse_kick", "hard"), ("roundhouse_kick", "soft")))
    assert all(r[5] == "none" for r in ROWS) and "no conjugate point in (0, t1) on any shipped kick" in SECTION
    assert all(len(r[12].split(",")) == 3 for r in ROWS if r[1] == "soft") and "converges in 2 Newton steps" in SECTION


def _without_scaling(monkeypatch, config):
    shooting = importlib.import_module("kickocp.indirect.shooting")
    monkeypatch.setattr(shooting, "ROUNDING_SAFETY", 0.0)  # τ = indirect.tolerance: the old, fixed 1e-11
    from kickocp.indirect import solve_indirect
    return solve_indirect(indirect_trust.indirect_config(config, "soft"))


@pytest.mark.slow
def test_the_fixed_tolerance_stalled_on_the_planar_soft_end(monkeypatch):
    r = _without_scaling(monkeypatch, "configs/planar_front_kick.toml")
    assert r.status == "failed" and "no convergence in 30 Newton steps" in r.summary["message"]
    assert "stalled at 1.85e-10\n(30 steps, FAILED)" in SECTION
    assert 1e-11 < r.summary["shooting_residual"] < 3 * 1.85e-10


@pytest.mark.slow
def test_the_fixed_tolerance_stalled_on_the_roundhouse_soft_end(monkeypatch):
    r = _without_scaling(monkeypatch, "configs/roundhouse_kick.toml")
    assert r.status == "failed" and "line search failed" in r.summary["message"] and r.summary["newton_iterations"] == 7
    assert "the roundhouse soft end at 3.2e-9 (a failed line search after 7 steps)" in SECTION
    assert 3.2e-9 / 3 < r.summary["shooting_residual"] < 3 * 3.2e-9


def test_the_region_config_has_an_arc_not_a_touch_point():
    """The measured activity quoted in "Touch points and constrained arcs"."""
    import kickocp
    from kickocp.methods import solve

    cfg = kickocp.resolve(kickocp.load_config("configs/planar_front_kick_region.toml"))
    r = solve(cfg)
    a, t = r.arrays, np.asarray(r["t"])
    assert f"{r.cost:.9f}" == "4.957170587" and "4.957170587 at N = 60" in SECTION
    hip = np.asarray(a["bound_multiplier:state"])[0]
    k = int(np.argmax(np.abs(hip[:-1])))  # the interior touch (t1 excluded: the end contact)
    assert f"{t[k]:.2f}" == "1.82" and f"{hip[k]:.2f}" == "0.72"
    coll = np.asarray(a["bound_multiplier:collocation_state"])[0]
    assert f"{np.max(np.abs(coll[:-3])):.2f}" == "1.64"
    m = np.ravel(a["multiplier:path:hip_rate"])
    inside = (t > 1e-9 * t[-1]) & (t < t[-1] * (1 - 1e-9))
    active = inside & (np.abs(m) > 1e-6)
    assert f"[{t[active].min():.2f}, {t[active].max():.2f}]" == "[1.86, 2.27]"
    assert np.all(np.diff(np.flatnonzero(active)) == 1)  # every node in between: an arc
    assert f"{np.abs(m[active]).max():.1e}" == "4.0e-02"
    dip = np.pi / 2 - np.asarray(r["state"])[k:, 0].min()
    assert f"{dip:.1e}" == "1.8e-04"
    for quote in ("t = 1.82 (bound multiplier 0.72", "1.64 at the next collocation point", "t ∈ [1.86, 2.27] (multipliers up to 4.0e-2)",
                  "fall 1.8e-4 below π/2"):
        assert quote in SECTION


def test_a_knee_flexion_limit_gives_arcs_not_touch_points():
    """The doc's claim in "Touch points and constrained arcs": consecutive active nodes, twice."""
    import kickocp
    from kickocp.methods import solve

    assert "`--set 'bounds.knee_angle=[-1.3,0.0]'`" in SECTION and "an arc around t ≈ 1.6" in SECTION
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["bounds"]["knee_angle"] = [-1.3, 0.0]
    r = solve(kickocp.resolve(cfg))
    assert r.solved
    t, mult = np.asarray(r["t"]), np.asarray(r.arrays["bound_multiplier:state"])[1]
    inside = (t > 0) & (t < t[-1])
    lower = np.flatnonzero(inside & (mult < -1e-6))  # the flexion limit (β ≥ -1.3)
    upper = np.flatnonzero(inside & (mult > 1e-6))  # straight (β ≤ 0)
    assert len(lower) >= 3 and np.all(np.diff(lower) == 1) and f"{t[lower].mean():.1f}" == "1.6"
    assert len(upper) >= 2 and upper[0] == 1 and np.all(np.diff(upper) <= 2)
