"""Checks on a shot extremal that decide its status: "solved" is a claim about what is returned.

Newton's own convergence test is made on the shooting map it iterated on, at a tolerance scaled to
that map's rounding floor (:func:`.shooting.scaled_tolerance`). The returned extremal is then
checked independently of it, against fixed thresholds:

* ``shooting_residual``: the shooting residual re-evaluated with an independent, tighter
  integration (the same order-12 extrapolation on ``3 steps + 1`` macro steps: no step point in
  common with Newton's grid, ~50x smaller truncation error);
* ``boundary_residual``: the terminal (and initial) set at the re-integrated end point;
* ``max_hamiltonian``: max |𝓗(t)| on the fine grid (free t1: 𝓗 ≡ 0 along the extremal);
* ``bound_violation``: the state and control bounds and path constraints on the fine grid of
  states and closed-form controls, inside (0, t1);
* no conjugate point in (0, t1) (:mod:`.conjugate`): one there means not a local minimum.

The thresholds are :data:`THRESHOLDS` (the names of the direct method's verification where they
mean the same thing); ``verify_extremal`` returns the first failed check as a one-line reason.
"""

from __future__ import annotations

import math

import numpy as np

from ..problem import OptimalControlProblem
from ..spec import as_spec
from ..verify import Check
from .shooting import MAX_TOLERANCE, ShootingProblem, extremal_flow

THRESHOLDS = {
    # max |F| re-evaluated independently; F's rows are costate and state mismatches and 𝓗(t1),
    # O(1) quantities. Measured on the shipped kicks (scripts/indirect_trust.py): 4e-13 to 2e-11
    # (hard ends), 2e-10 to 7.1e-9 (soft ends: their rounding floor) -> 1e-7, a margin of 14.
    "shooting_residual": MAX_TOLERANCE,  # 1e-7, also the cap of Newton's scaled tolerance
    "boundary_residual": 1e-8,
    "max_hamiltonian": 1e-8,
    "bound_violation": 1e-8,
}


def independent_residual(cfg, shooting: ShootingProblem, z) -> tuple[float, np.ndarray]:
    """``(max |F(z)|, x(t1))`` with the independent integration (``3 steps + 1`` GBS steps over [0, t1])."""
    steps = 3 * int(as_spec(cfg).indirect.steps) + 1
    flow = extremal_flow(shooting.pmp, "gbs", math.ceil(steps / shooting.layout.segments))
    check = ShootingProblem(shooting.pmp, shooting.x0, shooting.null_basis, shooting.layout.segments, flow)
    F = check.residual(z)
    return float(np.max(np.abs(F))) if F.size else 0.0, check.end_state(z)[: shooting.pmp.nx]


def bound_violation(problem: OptimalControlProblem, t, x, u) -> tuple[float, str]:
    """Largest violation inside (0, t1) of the state/control bounds and path constraints."""
    inside = (t > 1e-9 * t[-1]) & (t < t[-1] * (1 - 1e-9))
    worst, what = 0.0, ""
    for values, box, names in ((x, problem.state_bounds, problem.state_names), (u, problem.control_bounds, problem.control_names)):
        over = np.maximum(values[inside] - box.upper, box.lower - values[inside])
        for i, name in enumerate(names):
            if over[:, i].size and over[:, i].max() > worst:
                worst, what = float(over[:, i].max()), f"the bound on {name}"
    for pc in problem.state_path_constraints:  # (pmp_system refuses mixed ones)
        c = np.asarray(pc.function.map(len(t))(x.T)).T[inside]
        over = np.maximum(c - pc.bounds.upper, pc.bounds.lower - c)
        if over.size and over.max() > worst:
            worst, what = float(over.max()), f"the path constraint on {'+'.join(pc.names)}"
    return worst, what


def verify_extremal(cfg, problem: OptimalControlProblem, shooting: ShootingProblem, z, t, x, u, H,
                    conjugate_time, thresholds=None, conjugate_computed: bool = True) -> tuple[str | None, dict]:
    """``(reason or None, measured values)``: the first check the extremal fails, in one line."""
    checks, values = extremal_checks(cfg, problem, shooting, z, t, x, u, H, conjugate_time, thresholds,
                                     conjugate_computed)
    return next((c.reason for c in checks if not c.passed), None), values


def extremal_checks(cfg, problem: OptimalControlProblem, shooting: ShootingProblem, z, t, x, u, H,
                    conjugate_time, thresholds=None, conjugate_computed: bool = True) -> tuple[list[Check], dict]:
    """``(checks, measured values)``: the extremal's checks for the certify stage
    (:func:`kickocp.verify.certify`), in order, each with its one-line reason.
    ``conjugate_computed=False`` (the Jacobi fields overflowed) fails too: no test, no claim."""
    th = {**THRESHOLDS, **(thresholds or {})}
    try:
        residual, x1 = independent_residual(cfg, shooting, z)
    except RuntimeError:
        residual, x1 = float("nan"), np.full(problem.nx, np.nan)
    # The terminal set must sit in the shot problem's terminal set (with any tangential arrival).
    boundary = max(problem.initial.violation(x[0]), shooting.pmp.problem.terminal.violation(x1))
    violation, what = bound_violation(problem, t, x, u)
    values = {"verified_shooting_residual": residual, "verified_boundary_residual": float(boundary),
              "max_hamiltonian": float(np.max(np.abs(H))), "bound_violation": violation}
    checks = [
        ("shooting_residual", not residual <= th["shooting_residual"],
         f"the shooting residual re-evaluated by an independent integration is {residual:.2g} > {th['shooting_residual']:g}"),
        ("boundary_residual", not boundary <= th["boundary_residual"], f"boundary residual {boundary:.2g} > {th['boundary_residual']:g}"),
        ("max_hamiltonian", not values["max_hamiltonian"] <= th["max_hamiltonian"],
         f"max |H| {values['max_hamiltonian']:.2g} > {th['max_hamiltonian']:g} along the extremal"),
        ("bound_violation", violation > th["bound_violation"], f"the extremal violates {what} by {violation:.2e} inside (0, t1)"),
        ("conjugate_test", not conjugate_computed, "the Jacobi fields cannot be integrated along the extremal (no conjugate-point test)"),
        ("conjugate_point", conjugate_time is not None,
         f"conjugate point at t = {conjugate_time or 0.0:.6g} inside (0, t1): the extremal is not a local minimum"),
    ]
    return [Check(name, not failed, reason if failed else "") for name, failed, reason in checks], values
