"""The structured certificate's set-up (once per solver: a study worker's first certificate) and
its per-re-solve cost, planar kick, collocation.

    python scripts/bench_certificate_setup.py                 # N = 30, 60, 240, 5 repeats
    python scripts/bench_certificate_setup.py --N 60 --repeat 9

For each N: one cold solve, then ``--repeat`` times a new StructuredCertifier for its NLP (the
CasADi functions, the LDLᵀ orderings) and two certificates of the solution, the first right
after the set-up. CPU times (time.process_time), medians, in ms. The verdict and the smallest
Ritz value are printed too: the set-up changes what is built, never what it proves.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "planar_front_kick.toml"


def measure(N: int, repeat: int) -> dict:
    import kickocp
    from kickocp.config import load_config, with_values
    from kickocp.second_order import LagrangianDerivatives
    from kickocp.structured_certificate import StructuredCertifier, interval_groups

    cfg = with_values(load_config(CONFIG), {"method": {"N": N}, "verify": {"max_defect": 1.0}})
    solver = kickocp.DirectSolver(cfg)
    solver.solve()
    sol, d, settings = solver.solution, solver.data, solver.config["verify"]
    derivatives, groups, bounds = LagrangianDerivatives(solver.nlp), interval_groups(solver.nlp), d.bounds()
    args = (sol.x, d.p, sol.lam_g, sol.lam_x, bounds, settings["active_tol"], settings["curvature_tol"])
    rows: dict[str, list[float]] = {"set-up": [], "first certificate": [], "next certificate": []}
    for _ in range(repeat):
        t = time.process_time()
        certifier = StructuredCertifier(derivatives, groups)
        rows["set-up"].append(time.process_time() - t)
        for name in ("first certificate", "next certificate"):
            t = time.process_time()
            cert = certifier.certificate(*args)
            rows[name].append(time.process_time() - t)
    out = {name: 1e3 * float(np.median(v)) for name, v in rows.items()}
    out.update(verdict=cert.verdict, smallest=cert.min_eigenvalue, proof=cert.proof)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--N", type=int, nargs="+", default=[30, 60, 240])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    print(f"structured certificate, planar kick, collocation: CPU time, median of {args.repeat} (ms)")
    for N in args.N:
        r = measure(N, args.repeat)
        print(f"  N = {N:4d}  set-up {r['set-up']:7.1f}  first certificate {r['first certificate']:6.1f}  "
              f"next {r['next certificate']:6.1f}   {r['verdict']} by the {r['proof']}, smallest Ritz value {r['smallest']:.4e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
