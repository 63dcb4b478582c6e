"""The simulation tables docs/simulate.md prints are the ones the code computes now.

Each table is regenerated (the planar energy table by ``scripts/energy_table.py`` itself) and every
entry compared with the doc to its printed precision, so a stale number fails here. The runs are
fixed-step (or CVODES at a fixed tolerance) and deterministic on a platform. Entries at the level
of rounding (below 1e-12: the accumulated round-off of 20 000 steps, which a different libm or
compiler may change) are only required to be at that level in both; observed orders computed
from such entries are not compared. Wall times are not in the docs: they vary with the load.

The planar energy table is the exception: its case is chaotic and the Gauss methods solve their
stage equations to a Newton tolerance, so the last bits differ between platforms (another libm,
FMA or not) and grow by the flow's Lyapunov exponent. Measured on two machines: the maxima
agree to 4 %, the orders to 0.06, while the value at t = 100, one sample of a bounded
oscillation, differs by up to 50x. So there the maxima are compared to ``CHAOTIC_SPREAD``
(relative), the orders to ``ORDER_SPREAD`` and the value at t = 100 only as a sample of the
oscillation: at most the maximum.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from script_module import load_script
from test_doc_numbers import table_rows

from kickocp.config import apply_override, load_config
from kickocp.simulate import run

ROOT = Path(__file__).resolve().parents[1]
SIMULATE_MD = (ROOT / "docs" / "simulate.md").read_text()
ROUNDING = 1e-12
CHAOTIC_SPREAD = 0.1
ORDER_SPREAD = 0.1


def table_after(heading: str) -> list[list[str]]:
    """Cells of the first Markdown table of docs/simulate.md after ``heading`` (header and rule dropped)."""
    return table_rows(SIMULATE_MD, heading)


def same_to_print(computed: float, printed: str) -> bool:
    """``printed`` is ``computed`` rounded as printed (an e-format or fixed-point number)."""
    if abs(computed) < ROUNDING and abs(float(printed)) < ROUNDING:
        return True
    mantissa = printed.lower().split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    fmt = f"{{:.{decimals}e}}" if "e" in printed.lower() else f"{{:.{decimals}f}}"
    return fmt.format(computed) == printed


def close_to_print(computed: float, printed: str) -> bool:
    """``printed`` within CHAOTIC_SPREAD of ``computed`` (or both at rounding level)."""
    if abs(computed) < ROUNDING and abs(float(printed)) < ROUNDING:
        return True
    return abs(computed - float(printed)) <= CHAOTIC_SPREAD * abs(computed)


@pytest.mark.slow
def test_the_planar_energy_table_is_what_scripts_energy_table_prints():
    doc = table_after("Energy error against step")
    assert len(doc) == 22, "docs/simulate.md's energy table lost rows"
    computed = load_script("energy_table").rows()
    assert [(r["integrator"], "adaptive" if r["step"] is None else f"{r['step']:g}") for r in computed] == \
        [(row[0], row[1]) for row in doc]
    stale = []
    previous = None
    for r, (name, step, max_error, final_error, order) in zip(computed, doc):
        assert "failure" not in r, r
        if not close_to_print(r["max_error"], max_error) or r["final_error"] > r["max_error"]:
            stale.append(f"{name} {step}: doc {max_error}, {final_error}; computed {r['max_error']:.2e}, "
                         f"{r['final_error']:.2e}")
        assert bool(order) == (r["order"] is not None), (name, step, order)
        meaningful = previous is not None and min(previous["max_error"], r["max_error"]) >= ROUNDING
        if order and meaningful and abs(r["order"] - float(order)) > ORDER_SPREAD:  # between rounding errors: meaningless
            stale.append(f"{name} {step}: doc order {order}, computed {r['order']:.2f}")
        previous = r if r["step"] is not None else None
    assert not stale, "docs/simulate.md's energy table is stale (python scripts/energy_table.py):\n" + "\n".join(stale)
    # The prose quotes the gauss6 and rk4 runs at 0.005 and gauss6's error at t = 100.
    by = {(r["integrator"], r["step"]): r for r in computed}
    prose = " ".join(SIMULATE_MD.split())
    quoted = (("max |H error| ", by['gauss6', 0.005]['max_error']), ("RK4 at the same step: ", by['rk4', 0.005]['max_error']),
              ("it ends at ", by['rk4', 0.005]['final_error']))
    for text, value in quoted:
        match = re.search(re.escape(text) + r"([0-9.]+e-[0-9]+)", prose)
        assert match and close_to_print(value, match.group(1)), f"docs/simulate.md should say {text}{value:.2e}"


@pytest.mark.slow
def test_the_spatial_energy_table_is_what_the_simulator_computes():
    doc = table_after("### The 3-D analogue")
    assert [row[:2] for row in doc] == [["gauss6", "0.01"], ["gauss6", "0.005"], ["rk4", "0.01"]]
    base = load_config(ROOT / "configs" / "uncontrolled_roundhouse.toml")
    for integrator, step, energy, unit_norm in doc:
        cfg = apply_override(apply_override(base, f'simulate.integrator="{integrator}"'), f"simulate.step={step}")
        s = run(cfg).summary
        assert s["status"] == "simulated", s["message"]
        # The Gauss rows' Newton-solved stages differ in their last bits between machines (7.0e-11 and
        # 8.1e-11 measured at step 0.01): held to 25 %, RK4 to its printed digits.
        close = same_to_print if integrator == "rk4" else lambda c, p: abs(c - float(p)) <= 0.25 * abs(c)
        assert close(s["energy_error_max"], energy), (integrator, step, s["energy_error_max"], energy)
        assert same_to_print(s["unit_norm_error_max"], unit_norm), (integrator, step, s["unit_norm_error_max"], unit_norm)


def test_the_replay_table_is_what_scripts_replay_table_prints():
    module = load_script("replay_table")
    doc = table_after("## Replaying a solved kick")
    computed = module.rows()
    assert [(module.LABELS[r["method"]], str(r["N"])) for r in computed] == [tuple(row[:2]) for row in doc]
    for r, (_, _, defect, miss, deviation, energy) in zip(computed, doc):
        assert r["solved"]
        for key, printed in (("max_defect", defect), ("terminal_miss", miss), ("node_deviation_max", deviation),
                             ("energy_error_max", energy)):
            assert same_to_print(r[key], printed), f"docs/simulate.md replay table, {r['method']} N={r['N']}: " \
                f"{key} {printed}, computed {r[key]:.2e} (python scripts/replay_table.py)"


def test_the_chaos_the_doc_quotes_is_measured():
    """docs/simulate.md: two gauss6 runs 1e-9 apart in the hip angle, max abs state difference."""
    import math

    import numpy as np

    from kickocp.models import PlanarFrontKick
    from kickocp.simulate import ConstantTorque, simulate

    model, zero = PlanarFrontKick(), ConstantTorque([0.0, 0.0])
    runs = [simulate(model, np.array([math.pi / 2 + d, 0.0, 0.0, 0.0]), zero, 40.0, 0.005, "gauss6") for d in (0, 1e-9)]
    t = runs[0].t
    gaps = [np.max(np.abs(runs[0].state[np.argmin(abs(t - T))] - runs[1].state[np.argmin(abs(t - T))])) for T in (20, 30, 40)]
    quote = (f"differ by {gaps[0]:.0e} at t = 20, {gaps[1]:.0e} at t = 30 and {gaps[2]:.0e} at t = 40"
             .replace("e-0", "e-"))
    assert quote in " ".join(SIMULATE_MD.split()), f"docs/simulate.md should say {quote!r}"
