"""The benchmark script runs (tiny N): it checks the script, never the speed."""

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_bench_script_runs_on_tiny_N(tmp_path):
    out, js = tmp_path / "B.md", tmp_path / "b.json"
    p = subprocess.run([sys.executable, "scripts/bench.py", "--quick", "--out", str(out), "--json", str(js)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    report = json.loads(js.read_text())
    assert {row["method"] for row in report["rows"]} == {"collocation", "ms"}
    assert all(row["kickocp"]["solved"] for row in report["rows"])
    assert report["resolve"]["agree"]
    assert "# Benchmarks" in out.read_text()
