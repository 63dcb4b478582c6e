"""Gragg–Bulirsch–Stoer extrapolation of the modified midpoint rule (order 12).

A fixed-step scheme is a smooth, deterministic map of its inputs, so Newton converges on it to
rounding level instead of stalling on adaptive-step noise: the indirect method's default for the
extremal flow (:class:`.VariationalFlow`). Measured on the planar extremals against SciPy's
DOP853 at rtol 2.3e-14: 2e-12 with 50 steps.
"""

from __future__ import annotations

import casadi as ca

from ._steppers import OneStepMethod

GBS_SEQUENCE = (2, 4, 6, 8, 10, 12)


def gbs_step(rhs, z, H, sequence=GBS_SEQUENCE):
    """One extrapolated step of length ``H`` for ``z' = rhs(z)`` (SX or MX expressions)."""

    def midpoint(n):  # Gragg's modified midpoint rule with the smoothing final step
        h = H / n
        prev, cur = z, z + h * rhs(z)
        for _ in range(1, n):
            prev, cur = cur, prev + 2 * h * rhs(cur)
        return 0.5 * (cur + prev + h * rhs(cur))

    table = []
    for j, n in enumerate(sequence):  # Aitken–Neville in h², order 2(j + 1)
        row = [midpoint(n)]
        for k in range(1, j + 1):
            row.append(row[k - 1] + (row[k - 1] - table[j - 1][k - 1]) / ((n / sequence[j - k]) ** 2 - 1))
        table.append(row)
    return table[-1][-1]


class GBS(OneStepMethod):
    """GBS with the step sequence 2, 4, …, 12: order 12, explicit, not norm-keeping.

    Shoots (``indirect.integrator``; :func:`gbs_step` on the flow) and simulates (time rides
    along as a state, ``t' = 1``, so the non-autonomous right-hand side is extrapolated too).
    """

    name = "gbs"
    order = 2 * len(GBS_SEQUENCE)
    uses = frozenset({"simulate", "indirect"})

    step = staticmethod(gbs_step)

    def step_expression(self, z, t, dt, p, effort=None):
        nz = self.nz

        def rhs(y):
            return ca.vertcat(self.rhs(y[:nz], y[nz], p), 1)

        return gbs_step(rhs, ca.vertcat(z, t), dt)[:nz], ca.MX(0)

    def describe(self):
        return f"Gragg–Bulirsch–Stoer extrapolation, steps {', '.join(map(str, GBS_SEQUENCE))} (order {self.order})"
