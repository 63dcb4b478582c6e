"""The control polynomials of an interval, shared by transcriptions, the reference and replays."""

from __future__ import annotations

import casadi as ca


def lagrange_basis(nodes) -> ca.Function:
    """``s -> (ℓ_j(s))``: the Lagrange polynomials through ``nodes`` (a constant for one node)."""
    s = ca.SX.sym("s")
    nodes = list(nodes)
    values = []
    for j, sj in enumerate(nodes):
        ell = 1
        for r, sr in enumerate(nodes):
            if r != j:
                ell = ell * (s - sr) / (sj - sr)
        values.append(ell + 0 * s)
    return ca.Function("control_basis", [s], [ca.vertcat(*values)], ["s"], ["basis"])
