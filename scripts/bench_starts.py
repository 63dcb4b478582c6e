"""The athlete start strategy's cost: its starts on one NLP (kickocp.direct.ColdStarts) against the
peer, a DirectSolver built for every start and every start solved (the strategy before it),
measured in the same process, one after the other (ours first: the one-time costs on it); and whether the two give the same answer bit
for bit (every start's record and the result, timings and the ``repeats`` note aside).

    python scripts/bench_starts.py                                   # the roundhouse max_speed
    python scripts/bench_starts.py --config configs/study_athlete_time_budget.toml --budget 0.25
    python scripts/bench_starts.py --config configs/athlete_roundhouse_kick_min_time.toml --distance 0.9

CPU seconds (process time, one BLAS thread); on a loaded machine read the ratio, not the figures.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import kickocp  # noqa: E402
from kickocp import athlete_starts  # noqa: E402
from kickocp.config import load_config, with_values  # noqa: E402
from kickocp.direct import solve  # noqa: E402
from kickocp.spec import as_spec  # noqa: E402


class BuildPerStart:
    """The peer: ColdStarts' interface, a solver built for every start and every start solved."""

    def __init__(self, config, problem=None, progress=False):
        self.spec, self.problem, self.progress, self.repeats = as_spec(config), problem, progress, None

    def solve(self, guess, label=""):
        return solve(self.spec, problem=self.problem, guess=guess, progress=self.progress)


def _comparable(value):
    if isinstance(value, dict):
        return {k: _comparable(v) for k, v in value.items() if not k.endswith("time_s") and k != "repeats"}
    if isinstance(value, (list, tuple)):
        return [_comparable(v) for v in value]
    return value


def timed(cfg, starts_class):
    athlete_starts.ColdStarts = starts_class
    t = time.process_time()
    result = kickocp.solve(cfg)
    return result, time.process_time() - t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "athlete_roundhouse_kick.toml"))
    ap.add_argument("--budget", type=float, help="the time budget: kick.final_time = [0.05, BUDGET] s")
    ap.add_argument("--distance", type=float, help="the target this far from the hip, in its direction (m)")
    a = ap.parse_args(argv)
    cfg = load_config(a.config)
    cfg.pop("sweep", None)
    if a.budget is not None:
        cfg = with_values(cfg, {"kick": {"final_time": [0.05, a.budget]}})
    if a.distance is not None:
        direction = np.asarray(cfg["kick"]["target"], float)
        cfg = with_values(cfg, {"kick": {"target": list(a.distance * direction / np.linalg.norm(direction))}})
    # Ours first: the process's one-time costs (imports, CasADi's first calls) fall on it, not the peer.
    ours, ours_s = timed(cfg, athlete_starts.ColdStarts)
    peer, peer_s = timed(cfg, BuildPerStart)
    same = (_comparable(peer.summary) == _comparable(ours.summary)
            and all(np.array_equal(peer.arrays[k], ours.arrays[k]) for k in peer.arrays))
    repeated = [e["start"] for e in ours.summary.get("starts", []) if "repeats" in e]
    print(f"{Path(a.config).name}: {ours.status}, cost {ours.cost:.10g}, t1 {ours.final_time:.6g} s")
    print(f"  a solver per start, every start solved: {peer_s:.1f} CPU-s")
    print(f"  the starts on one NLP, repeats not solved again: {ours_s:.1f} CPU-s "
          f"({ours_s / peer_s:.2f}x; not solved again: {', '.join(repeated) or 'none'})")
    print(f"  the same answer bit for bit: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
