"""The second-order certificate where active rows are dependent (docs/direct.md, "Dependent active
rows"): the structured certificate against the dense method at a result's own point, CPU seconds
in one process (the ratio is what to read on a shared machine).

    PYTHONPATH=. python scripts/bench_certificate_dependent.py RESULT_DIR [--dense]

RESULT_DIR: a result of a collocation solve (e.g. ``kickocp solve --config
configs/athlete_front_kick_min_time.toml --out RESULT_DIR``, its finest level). The point is read
back from its trajectory.npz (values and multipliers of every block), the NLP rebuilt from its
summary's config at its N. ``--dense``: time the dense method too (its memory grows like N²:
more than 7.5 GB at the converged roundhouse's N = 640).
"""

from __future__ import annotations

import argparse
import time

from kickocp.athlete_sensitivity import saved_solution
from kickocp.config import with_values
from kickocp.direct import DirectSolver
from kickocp.result import load
from kickocp.second_order import LagrangianDerivatives, certificate, dynamics_split
from kickocp.structured_certificate import StructuredCertifier, interval_groups
from kickocp.threads import blas_threads

FIELDS = ("verdict", "method", "proof", "tangent_dimension", "dependent_rows", "licq", "min_eigenvalue")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("result")
    parser.add_argument("--dense", action="store_true")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    result = load(args.result)
    N = result.summary["N"]
    solver = DirectSolver(with_values(result.summary["config"], {"method": {"N": N}, "mesh": {"refine": False}}),
                          resolvable=False)
    nlp = solver.nlp
    point = saved_solution(result, nlp)
    bounds, p = solver.data.bounds(), solver.data.p
    derivatives = LagrangianDerivatives(nlp)
    print(f"N = {N}: {point.x.size} variables, {point.lam_g.size} rows")
    with blas_threads():
        t = time.process_time()
        structured = StructuredCertifier(derivatives, interval_groups(nlp))
        print(f"symbolic part: {time.process_time() - t:.2f} CPU s")
        times = []
        for _ in range(args.repeat):
            t = time.process_time()
            try:
                cert = structured.certificate(point.x, p, point.lam_g, point.lam_x, bounds, dense=None)
            except Exception as error:  # undecided: it would hand over to the dense method
                print(f"structured: undecided ({error})")
                cert = None
            times.append(time.process_time() - t)
        print(f"structured: {', '.join(f'{v:.2f}' for v in times)} CPU s (the first builds the block ordering)")
        if cert is not None:
            print("  " + ", ".join(f"{k} {cert.summary()[k]}" for k in FIELDS))
        if args.dense:
            dependent, determining = dynamics_split(nlp)
            t = time.process_time()
            oracle = certificate(derivatives, point.x, p, point.lam_g, point.lam_x, bounds, dependent=dependent,
                                 determining=determining)
            dense_s = time.process_time() - t
            print(f"dense: {dense_s:.2f} CPU s, {dense_s / min(times):.1f}x the structured one's best")
            print("  " + ", ".join(f"{k} {oracle.summary()[k]}" for k in FIELDS))


if __name__ == "__main__":
    main()
