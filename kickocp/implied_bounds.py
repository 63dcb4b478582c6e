"""The second-order certificate's active set: bounds an equality row already implies set aside,
and the multiplier scale of "strongly active" read off the inequalities alone.

A variable fixed by an equality row of its own (a row with a single nonzero, ``x_i = c``: the
start state of every transcription) and also at one of its bounds (the athlete kicks' knee,
straight at rest: β(0) = 0 on its range's upper end) is constrained twice. The multipliers of
the pair are not unique, and Ipopt may put a large share on the bound (measured: 1764 on the
front min_time's knee bound at t = 0, against 1e-6 to 1e-2 on every real inequality). The
certificate scales its "strongly active" threshold by the largest multiplier, so that one
arbitrary number made every genuine bound look weakly active (51 of them at N = 40) and the
verdict "degenerate". Without those implied bounds the same point is certified a strict local
minimum (tests/test_implied_bounds.py). Dropping them loses nothing: the equality row keeps the
variable fixed in the tangent space.

The same holds for the constraint rows: the equality rows' multipliers (the discrete costates of
the dynamics, 1e2 to 1e4 on the athlete kicks) say nothing about how strongly an inequality is
active, yet they set the scale; on the torque formulation's front min_time the torque-velocity
rows on the bang-bang arcs (multipliers 1e-6 to 1e-3) were all "weakly active" by it (31 of them,
"degenerate"). :func:`inequality_scale` takes the largest multiplier of the inequalities only.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def singly_fixed(J: ca.DM, equality, triplets=None) -> np.ndarray:
    """Mask of the variables some equality row of ``J`` (a row with one nonzero) fixes alone;
    ``triplets``: J's (rows, cols, values) where the caller has them (the pattern is the NLP's)."""
    if triplets is None:
        rows, cols = (np.asarray(v, int) for v in J.sparsity().get_triplet())
        values = np.asarray(J.nonzeros(), float)
    else:
        rows, cols, values = triplets
    nonzero = values != 0.0
    rows, cols = rows[nonzero], cols[nonzero]
    count = np.bincount(rows, minlength=J.size1())
    single = (count == 1) & np.asarray(equality, bool)
    mask = np.zeros(J.size2(), bool)
    mask[cols[single[rows]]] = True
    return mask


def without_implied_bounds(J: ca.DM, bounds: dict, lam_x, triplets=None) -> tuple[dict, np.ndarray]:
    """``bounds`` with the variable bounds of :func:`singly_fixed` variables made infinite, and
    ``lam_x`` with their multipliers zero (the equality row's multiplier carries the whole share)."""
    fixed = singly_fixed(J, np.asarray(bounds["lbg"]) == np.asarray(bounds["ubg"]), triplets)
    lam_x = np.array(lam_x, float).ravel()
    if not fixed.any():
        return bounds, lam_x
    lbx, ubx = np.array(bounds["lbx"], float), np.array(bounds["ubx"], float)
    lbx[fixed], ubx[fixed], lam_x[fixed] = -np.inf, np.inf, 0.0
    return {**bounds, "lbx": lbx, "ubx": ubx}, lam_x


def active_set(J: ca.DM, g, x, lam_g, lam_x, bounds: dict, active_tol: float, triplets=None):
    """The certificates' one active set (the dense and the structured one read the same):
    ``(rows, weak_g, fixed, weak_x)``, the strongly and weakly active constraint rows and
    variable bounds, after the implied bounds are set aside (:func:`without_implied_bounds`)."""
    bounds, lam_x = without_implied_bounds(J, bounds, lam_x, triplets)
    rows, weak_g = _active(g, bounds["lbg"], bounds["ubg"], lam_g, active_tol)
    fixed, weak_x = _active(x, bounds["lbx"], bounds["ubx"], lam_x, active_tol)
    return rows, weak_g, fixed, weak_x


def _active(values, lower, upper, multipliers, active_tol):
    """Rows at a bound: (strongly active, weakly active) masks; equalities are always active.

    Slacks and multipliers are both measured against the bound's own magnitude, m = max(1, |b|):
    the slack as a fraction of it, the multiplier as the cost's change over it, |λ| m (a torque
    bound of 90 N m with λ = 5e-7 s per N m weighs 4.5e-5 s, as a dimensionless row's 4.5e-5 does;
    unscaled, the variables' units decided which bounds counted). A row is at its bound when its
    slack is within ``active_tol`` or below its weighed multiplier: an interior-point solution has
    slack x multiplier = the final barrier parameter on every inequality, so the active ones are
    those whose slack is the smaller of the two (measured on the roundhouse: bounds with
    multipliers 1e-3 at slacks 1e-6, just outside ``active_tol``, the products all 1.2e-9). Both
    tests are invariant under a scaling of the variables. Strongly active: the weighed multiplier
    above ``active_tol`` times the largest of the inequalities' (docs/direct.md)."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    equal = lower == upper
    magnitude = np.abs(np.asarray(multipliers, float))
    finite_lo, finite_hi = np.isfinite(lower), np.isfinite(upper)
    scale_lo = np.where(finite_lo, np.maximum(1.0, np.abs(np.where(finite_lo, lower, 0.0))), 1.0)
    scale_hi = np.where(finite_hi, np.maximum(1.0, np.abs(np.where(finite_hi, upper, 0.0))), 1.0)
    slack_lo = np.where(finite_lo, (values - np.where(finite_lo, lower, 0.0)) / scale_lo, np.inf)
    slack_hi = np.where(finite_hi, (np.where(finite_hi, upper, 0.0) - values) / scale_hi, np.inf)
    at_lo = finite_lo & ((slack_lo <= active_tol) | (slack_lo < magnitude * scale_lo))
    at_hi = finite_hi & ((slack_hi <= active_tol) | (slack_hi < magnitude * scale_hi))
    at_bound = at_lo | at_hi
    weighed = magnitude * np.where(at_hi & ~at_lo, scale_hi, np.where(at_lo, scale_lo, 1.0))
    scale_m = inequality_scale(weighed, equal)  # equalities set no scale
    strong = weighed > active_tol * scale_m
    return equal | (at_bound & strong), at_bound & ~strong & ~equal


def inequality_scale(multipliers, equal) -> float:
    """The scale a multiplier is "strongly active" against: the largest of the inequality rows'
    (``~equal``), at least 1."""
    m = np.abs(np.asarray(multipliers, float))[~np.asarray(equal, bool)]
    return max(1.0, float(np.max(m, initial=0.0)))
