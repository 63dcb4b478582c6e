"""Direct multiple shooting: one RK4 interval map, continuity at the nodes."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..integrators import RK4, lagrange_basis
from ._template import Transcription


class MultipleShooting(Transcription):
    """Piecewise-constant controls, RK4 with ``substeps`` steps per interval."""

    name = "ms"
    integrator = RK4  # the interval map (kickocp.integrators); the group version takes RKMK4
    # RK4 is of order 4 in the state, but a piecewise-constant control approximates the optimal
    # control to first order, and the cost converges at order 2 in N (measured: slope -2.00).
    order = 2

    def __init__(self, N: int, substeps: int = 4):
        super().__init__(N)
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer (got {substeps})")
        self.substeps = int(substeps)

    def interval_map(self, problem) -> ca.Function:
        """``(x_k, u_k, h, p) -> (x_{k+1}, cost)`` over one interval."""
        return self.integrator.interval(problem.dynamics, problem.with_parameters("running_cost"), self.substeps)

    def add_dynamics(self, nlp, problem, X, h, P):
        s_controls = self.control_times()
        U = nlp.variable("control", problem.nu, self.N, problem.control_bounds.lower, problem.control_bounds.upper,
                         problem.guess.control_at(s_controls).T)
        X_next, cost = nlp.stages(self.interval_map(problem), self.N, X[:, :-1], U, h, P)
        nlp.equal("continuity", X[:, 1:], X_next)  # X[k+1] == F(X[k], U[k])
        # A mixed constraint at both ends of each interval, with the interval's (constant) control.
        self.add_mixed_constraints(nlp, problem, self.node_point(problem), self.N, (X[:, :-1], U))
        self.add_mixed_constraints(nlp, problem, self.node_point(problem), self.N, (X[:, 1:], U), suffix="@end")
        return ca.sum2(cost)

    @staticmethod
    def node_point(problem) -> ca.Function:
        x, u = ca.SX.sym("x", problem.nx), ca.SX.sym("u", problem.nu)
        return ca.Function("node_point", [x, u], [x, u])

    def control_basis(self):
        return lagrange_basis([0.0])

    def control_times(self):
        return np.arange(self.N) / self.N

    def describe(self):
        return f"multiple shooting, RK4 x{self.substeps}, N={self.N}"
