"""Where a warm re-solve's time goes, stage by stage (the direct method's stages, kickocp.solve).

    python scripts/bench_warm.py            # planar kick, collocation, N = 60, 10 re-solves
    python scripts/bench_warm.py --N 120 --repeat 20

Each re-solve changes the effort weight a by 10 % (as scripts/bench.py's warm row) and runs the
stages one by one: ``update`` (the data: parameters), the solver call (the Newton re-solve,
kickocp.nlp_structure.NewtonResolve; beside it Ipopt's warm call from the same start and data,
its peer, timed but not used), ``report``
(the Result, with the CVODES integration of the returned motion and the defect check) and
``certify`` (the second-order certificate and the verification of the returned trajectory, the
between-node check reading that same integration); the NLP evaluations inside the solver call (Ipopt's
own CPU record), the certificate and the between-node check are timed again on their own. CPU
times (time.process_time: less sensitive to other processes than wall time), medians, in ms;
the cold in-process solve of the same problem (the first 5 changes, each right after its warm
re-solve) is the peer the ratio is against.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "planar_front_kick.toml"


def _cpu(fn):
    t = time.process_time()
    out = fn()
    return out, time.process_time() - t


def breakdown(N: int, repeat: int) -> dict:
    import kickocp
    from kickocp.config import load_config, with_values

    cfg = with_values(load_config(CONFIG), {"method": {"N": N}, "verify": {"max_defect": 1.0}})
    solver = kickocp.DirectSolver(cfg)
    solver.solve()
    a = cfg["cost"]["a"]
    rows: dict[str, list[float]] = {}
    colds, steps = [], []
    for k in range(1, repeat + 1):
        t0 = time.process_time()
        _, dt_update = _cpu(lambda: solver.update(cost={"a": a * 1.1**k}))
        rows.setdefault("update (parameters)", []).append(dt_update)
        start = {"x0": solver.solution.x, "lam_x0": solver.solution.lam_x, "lam_g0": solver.solution.lam_g}
        (solution, wall), dt_solver = _cpu(lambda: solver.structure.run(solver.data, start, warm=True))
        # Newton's steps, or "Ipopt" where it refused (its time then in the solver call too)
        steps.append(solution.stats["newton"]["steps"] if "newton" in solution.stats else "Ipopt")
        rows.setdefault("solver call (Newton re-solve)", []).append(dt_solver)
        solver.solution = solution  # the next re-solve starts here
        result, dt_report = _cpu(lambda: solver.report(solution, 0.0, wall))
        rows.setdefault("report (Result, CVODES defects)", []).append(dt_report)
        result, dt_certify = _cpu(lambda: solver.certify(result, solution))
        rows.setdefault("certify", []).append(dt_certify)
        rows.setdefault("whole re-solve", []).append(time.process_time() - t0)
        # the same start and data solved by Ipopt alone: the peer of the Newton re-solve
        (ipopt, _), dt = _cpu(lambda: solver.structure.run(solver.data, start, warm=True, newton=False))
        rows.setdefault("  peer: Ipopt's warm call from the same start", []).append(dt)
        rows.setdefault("  the whole re-solve with Ipopt's call instead", []).append(dt_update + dt + dt_report + dt_certify)
        assert result.solved, result.summary["message"]
        assert abs(result.cost - ipopt.objective) <= 1e-8 * abs(ipopt.objective)
        certifier, d = solver._certifier, solver.data
        _, dt = _cpu(lambda: certifier.certificate(solution, d.p, d.bounds(), solver.config["verify"]))
        rows.setdefault("  of it: second-order certificate", []).append(dt)
        traj = solver.transcription.trajectory(solution)
        verifier = certifier.verifier
        _, dt = _cpu(lambda: verifier.between_nodes(traj, solver.problem))
        rows.setdefault("  of it: path between nodes (report's motion)", []).append(dt)
        verifier._motion_of = None  # integrated again, as a new trajectory is: the CVODES run alone
        _, dt = _cpu(lambda: verifier.motion(traj))
        rows.setdefault("  of report: CVODES motion (defects, between nodes)", []).append(dt)
        if k <= 5:  # the peer, interleaved with the re-solves (the machine's load drifts)
            _, dt = _cpu(lambda: kickocp.solve(with_values(cfg, {"cost": {"a": a * 1.1**k}})))
            colds.append(dt)
    out = {name: float(np.median(v)) for name, v in rows.items()}
    out["cold in-process solve (kickocp.solve)"] = float(np.median(colds))
    out["newton_steps"] = steps
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--N", type=int, default=60)
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args(argv)
    rows = breakdown(args.N, args.repeat)
    steps = rows.pop("newton_steps")
    print(f"warm re-solve, planar kick, collocation N = {args.N}: CPU time, median of {args.repeat} (ms); "
          f"Newton steps {', '.join(map(str, steps))}")
    for name, value in rows.items():
        print(f"  {name:52s} {1e3 * value:8.2f}")
    cold, whole = rows["cold in-process solve (kickocp.solve)"], rows["whole re-solve"]
    with_ipopt = rows["  the whole re-solve with Ipopt's call instead"]
    print(f"  cold / warm: {cold / whole:.1f}x (with Ipopt's call instead: {cold / with_ipopt:.1f}x)")
    # Bounds on what any further work could reach, from the same run: the ratio if everything
    # but the solver call took no time, and if everything but the solver call, the certificate
    # and the CVODES integration (the checks every returned result gets) took none.
    print(f"  ceiling, cold / the solver call alone: {cold / rows['solver call (Newton re-solve)']:.1f}x")
    checks = (rows["solver call (Newton re-solve)"] + rows["  of it: second-order certificate"]
              + rows["  of report: CVODES motion (defects, between nodes)"])
    print(f"  ceiling, cold / (solver call + certificate + CVODES): {cold / checks:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
