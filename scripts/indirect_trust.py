"""Conjugate times and Newton's rounding floor on the shipped kicks (docs/indirect.md, "Trust").

    python scripts/indirect_trust.py                       # the planar kicks, hard and soft ends
    python scripts/indirect_trust.py --roundhouse          # and the roundhouse kick

For each run: `kickocp solve --method indirect` (defaults), its status, cost, first conjugate time
in (0, t1) and, for the extremal continued to 3 t1, the first conjugate time there; the shooting
map's ‖J‖∞ and ‖z‖∞ at the solution, the rounding-floor model u‖J‖∞max(1, ‖z‖∞), the measured
spread of F under ±u perturbations of z (10 seeded samples), their ratio, Newton's scaled
tolerance and history, and the independently re-evaluated residual. tests/test_indirect_doc_numbers.py
pins the docs' numbers to ``measure``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import kickocp
from kickocp.indirect import pmp_system, solve_indirect
from kickocp.indirect.conjugate import first_conjugate_time
from kickocp.indirect.contact import pinned_bounds, with_tangential_arrival
from kickocp.indirect.method import shooting_problem
from kickocp.kicks import build_problem

PLANAR = ["configs/planar_front_kick.toml", "configs/planar_front_kick_thesis.toml"]
ROUNDHOUSE = ["configs/roundhouse_kick.toml"]


def indirect_config(path, mode):
    cfg = kickocp.load_config(path)
    cfg["method"]["name"] = "indirect"
    cfg["terminal"]["mode"] = mode
    return kickocp.resolve(cfg)


def rebuilt_shooting(cfg, result):
    """The shooting problem of the returned extremal (with its tangential-arrival contacts)."""
    problem = build_problem(cfg)
    x1 = np.asarray(result["state"], float)[-1]
    contacts = [c for c in pinned_bounds(problem, x1)
                if any(s.startswith(c.name + " ") for s in result.summary["terminal_contacts"])]
    shot = with_tangential_arrival(problem, contacts) if contacts else problem
    return shooting_problem(cfg, pmp_system(shot), x1)


def rounding_spread(shooting, z, samples=10, seed=0) -> float:
    """max |F(z ⊙ (1 ± u)) - F(z)| over seeded random sign patterns."""
    rng = np.random.default_rng(seed)
    u = np.finfo(float).eps
    F = shooting.residual(z)
    return max(float(np.max(np.abs(shooting.residual(z * (1 + u * rng.choice([-1.0, 1.0], z.size))) - F)))
               for _ in range(samples))


def measure(path, mode, solved=None) -> dict:
    """The table's row of one kick and end; ``solved(config)`` may return ``solve_indirect(config)``
    (the tests pass the solve the suite shares) instead of solving it here."""
    cfg = indirect_config(path, mode)
    result = solved(cfg) if solved else solve_indirect(cfg)
    s = result.summary
    shooting = rebuilt_shooting(cfg, result)
    z = shooting.layout.pack(s["costate_initial"], result.final_time)
    _, J = shooting.jacobian(z)
    J_norm, z_norm = float(np.max(np.sum(np.abs(J), axis=1))), float(np.max(np.abs(z)))
    model = np.finfo(float).eps * J_norm * max(1.0, z_norm)
    spread = rounding_spread(shooting, z)
    x0 = np.asarray(result["state"], float)[0]
    extended = first_conjugate_time(shooting.pmp, x0, s["costate_initial"], 3 * result.final_time, 6000).time
    return {
        "config": path, "mode": mode, "status": s["status"], "message": s["message"], "cost": s["cost"],
        "final_time": result.final_time, "conjugate_time": s["conjugate_time"], "conjugate_time_3t1": extended,
        "J_norm": J_norm, "z_norm": z_norm, "model": model, "spread": spread, "ratio": spread / model,
        "newton_tolerance": s["newton_tolerance"], "newton_history": s["newton_history"],
        "shooting_residual": s["shooting_residual"],
        "verified_shooting_residual": s["verification"]["verified_shooting_residual"],
        "max_hamiltonian": s["max_hamiltonian"],
    }


HEADER = ("| config | end | status | cost | t1 | conjugate in (0, t1) | first conjugate, continued to 3 t1 | ‖J‖∞ |"
          " model u‖J‖∞max(1,‖z‖∞) | measured spread | ratio | Newton τ | Newton max \\|F\\| per step | re-evaluated \\|F\\| |")


def table(rows) -> str:
    """The docs' Markdown table (docs/indirect.md, "Measured on the shipped kicks")."""
    lines = [HEADER, "|" + "---|" * HEADER.count(" | ") + "---|"]
    for r in rows:
        conj = "none" if r["conjugate_time"] is None else f"{r['conjugate_time']:.6f}"
        ext = "none" if r["conjugate_time_3t1"] is None else f"{r['conjugate_time_3t1']:.6f}"
        hist = ", ".join(f"{h:.1e}" for h in r["newton_history"])
        lines.append(f"| {r['config'].split('/')[-1][:-5]} | {r['mode']} | {r['status']} | {r['cost']:.10f} |"
                     f" {r['final_time']:.6f} | {conj} | {ext} | {r['J_norm']:.3g} | {r['model']:.2g} | {r['spread']:.2g} |"
                     f" {r['ratio']:.1f} | {r['newton_tolerance']:.2g} | {hist} | {r['verified_shooting_residual']:.1e} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roundhouse", action="store_true", help="also the roundhouse kick (slower)")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    rows = [measure(p, m) for p in PLANAR + (ROUNDHOUSE if args.roundhouse else []) for m in ("hard", "soft")]
    print(table(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
