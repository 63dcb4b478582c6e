"""The benchmark script (tiny N): the table it writes holds the rows asked for, and its costs and
iteration counts are the ones kickocp computes when asked directly. It checks the script's
numbers, never the speed."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import kickocp

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ["method", "N", "kickocp build", "kickocp solve", "kickocp iter", "rockit build+solve", "rockit iter",
           "ratio (build+solve)", "kickocp cost", "rockit cost", "costs", "kickocp default build+solve (iter)"]


def planar_table(markdown: str) -> list[dict]:
    lines = markdown.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("| method | N | kickocp build"))
    assert [c.strip() for c in lines[head].strip("|").split("|")] == COLUMNS
    rows = []
    for line in lines[head + 2:]:
        if not line.startswith("|"):
            break
        rows.append(dict(zip(COLUMNS, (c.strip() for c in line.strip().strip("|").split("|")))))
    return rows


@pytest.mark.slow
def test_bench_table_has_its_rows_and_the_costs_kickocp_computes(tmp_path):
    out, js = tmp_path / "B.md", tmp_path / "b.json"
    p = subprocess.run([sys.executable, "scripts/bench.py", "--quick", "--out", str(out), "--json", str(js)],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    report = json.loads(js.read_text())
    rows = planar_table(out.read_text())
    assert [(r["method"], r["N"]) for r in rows] == [("collocation", "6"), ("collocation", "12"), ("ms", "6"), ("ms", "12")]
    assert [(r["method"], str(r["N"])) for r in report["rows"]] == [(r["method"], r["N"]) for r in rows]
    for row, data in zip(rows, report["rows"]):
        cfg = kickocp.load_config(ROOT / "configs" / "planar_front_kick.toml")
        cfg["method"].update(name=row["method"], N=int(row["N"]), controls="intervals", refine_from=0)
        cfg["verify"]["max_defect"] = 1.0  # as the script's (tiny N: they miss the dynamics by more than the default)
        direct = kickocp.solve(cfg)  # the row's problem, solved here, not by the script
        assert direct.solved and data["kickocp"]["solved"]
        assert row["kickocp cost"] == f"{direct.cost:.10f}", (row, direct.cost)
        assert int(row["kickocp iter"]) == direct.summary["iterations"] == data["kickocp"]["iterations"]
        assert data["kickocp"]["cost"] == pytest.approx(direct.cost, rel=1e-12)
        assert row["kickocp default build+solve (iter)"] == "same"  # below 4 x refine_from: no coarse start
        if data["rockit"]:  # the peer solves the same NLP: the same optimum
            assert row["costs"] == "agree" and abs(float(row["rockit cost"]) - direct.cost) <= 1e-7 * direct.cost
    # Costs fall toward the N = 60 optimum as the mesh refines, from above for both transcriptions here.
    for method in ("collocation", "ms"):
        coarse, fine = (float(r["kickocp cost"]) for r in rows if r["method"] == method)
        assert coarse > fine > 4.0232227465
    resolve = report["resolve"]
    assert resolve["agree"] and resolve["warm_cost"] == pytest.approx(resolve["fresh_cost"], rel=1e-8)
    assert f"(first: {resolve['warm_cost']:.10f} against {resolve['fresh_cost']:.10f})" in out.read_text()
    roundhouse = report["roundhouse"]["kickocp"]
    # With rockit a table row; without it (CI installs no bench extra) one line for kickocp alone.
    written = (f"| kickocp | {roundhouse['build_time_s']:.2f} |" if report["roundhouse"].get("rockit")
               else f"kickocp: build {roundhouse['build_time_s']:.2f} s")
    assert roundhouse["solved"] and written in out.read_text()
    assert roundhouse["unit_norm_error"] < 1e-12 and roundhouse["threads2_same_cost"]
    # The certificate's time beside Ipopt's, per row, with the method that decided and its verdict.
    text = out.read_text()
    assert "## Second-order certificate" in text
    for data in report["rows"]:
        k = data["kickocp"]
        assert k["certificate_method"] in ("structured", "dense") and k["certificate_s"] > 0
        assert 0 < k["best_certificate_s"] <= k["certificate_s"] and 0 < k["best_solve_time_s"] <= k["solve_time_s"]
        assert f"| {data['method']} | {data['N']} | {k['best_solve_time_s']:.3f} | {k['best_certificate_s']:.3f} |" in text
    assert set(report["certificate_exponent"]) == {"collocation", "ms"}
    loaded = report["loaded"]
    assert loaded["idle_s"] > 0 and set(loaded["busy"]) == {"one core", "every core"}
    for name, b in loaded["busy"].items():
        assert b["loaded_s"] > 0 and f"- {name} (" in text and f"**{b['ratio']:.2f}x**" in text
        # the machine's own ratio beside the same busy process, measured in the same run
        assert b["reference_s"] > 0 and f"the same busy process: {b['machine_ratio']:.2f}x" in text


def test_the_warm_breakdown_times_every_stage_of_a_resolve():
    """scripts/bench_warm.py runs the stages itself: each is timed, and the parts of a re-solve
    add up to no more than the whole (CPU time; the certificate and the between-node check are
    timed again apart, so they are not in the sum)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from bench_warm import breakdown
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    rows = breakdown(8, 2)
    stages = ["update (parameters)", "solver call (Newton re-solve)", "report (Result, CVODES defects)", "certify"]
    assert all(rows[name] >= 0 for name in rows if name != "newton_steps") and rows["solver call (Newton re-solve)"] > 0
    assert sum(rows[name] for name in stages) <= rows["whole re-solve"] * (1 + 1e-9) + 1e-6
