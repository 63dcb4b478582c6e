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


def singly_fixed(J: ca.DM, equality) -> np.ndarray:
    """Mask of the variables some equality row of ``J`` (a row with one nonzero) fixes alone."""
    rows, cols = (np.asarray(v, int) for v in J.sparsity().get_triplet())
    values = np.asarray(J.nonzeros(), float)
    nonzero = values != 0.0
    rows, cols = rows[nonzero], cols[nonzero]
    count = np.bincount(rows, minlength=J.size1())
    single = (count == 1) & np.asarray(equality, bool)
    mask = np.zeros(J.size2(), bool)
    mask[cols[single[rows]]] = True
    return mask


def without_implied_bounds(J: ca.DM, bounds: dict, lam_x) -> tuple[dict, np.ndarray]:
    """``bounds`` with the variable bounds of :func:`singly_fixed` variables made infinite, and
    ``lam_x`` with their multipliers zero (the equality row's multiplier carries the whole share)."""
    fixed = singly_fixed(J, np.asarray(bounds["lbg"]) == np.asarray(bounds["ubg"]))
    lam_x = np.array(lam_x, float).ravel()
    if not fixed.any():
        return bounds, lam_x
    lbx, ubx = np.array(bounds["lbx"], float), np.array(bounds["ubx"], float)
    lbx[fixed], ubx[fixed], lam_x[fixed] = -np.inf, np.inf, 0.0
    return {**bounds, "lbx": lbx, "ubx": ubx}, lam_x


def inequality_scale(multipliers, equal) -> float:
    """The scale a multiplier is "strongly active" against: the largest of the inequality rows'
    (``~equal``), at least 1."""
    m = np.abs(np.asarray(multipliers, float))[~np.asarray(equal, bool)]
    return max(1.0, float(np.max(m, initial=0.0)))
