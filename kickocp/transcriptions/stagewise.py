"""Multiple shooting in the stage-wise layout that fatrop's structure detection needs.

fatrop (a Riccati-based interior-point solver, shipped with CasADi) reads the NLP as an optimal
control problem: decision variables stage by stage (x0, u0, x1, u1, ..., xN), constraints stage
by stage, each stage's gap-closing rows first and written exactly ``x_{k+1} - F(x_k, u_k)`` (the
Jacobian block of ``x_{k+1}`` must be the identity: CasADi 3.8's fatrop runtime checks that its
entries are +1), then that stage's other constraints, which may involve ``x_k, u_k`` only; the
Lagrangian's Hessian must be block diagonal by stage.

A free final time does not fit as one variable shared by every interval (its column would couple
all stages). It becomes a state: ``t1`` at every node, the variable block ``final_time`` of shape
``(1, N + 1)``, with the extra gap-closing rows ``final_time_continuity``:
``t1_{k+1} - t1_k = 0``. Interval k then only uses ``(x_k, t1_k, u_k)``. The stage-k state of the
NLP is ``(x_k, t1_k)`` and its control ``u_k``.

Every other block keeps the name and shape of :class:`MultipleShooting` (``state``, ``control``,
``continuity``, ``initial``, ``terminal``, ``path:...``, ``terminal:...``), so trajectories,
results, multipliers and diagnostics read it unchanged; ``final_time`` is read at node 0. The
discrete problem is the same as MultipleShooting's: Ipopt reaches the same optimum on both
(tests/test_fatrop.py).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..nlp import NLP
from ..problem import OptimalControlProblem
from .lie_group import LieMultipleShooting, _GroupPreserving
from .multiple_shooting import MultipleShooting


class StagewiseMultipleShooting(MultipleShooting):
    """MultipleShooting's discrete problem, laid out stage by stage, the final time a state."""

    def transcribe(self, problem: OptimalControlProblem) -> NLP:
        nlp = NLP(stagewise=True)
        N, guess = self.N, problem.guess
        nodes, intervals = range(N + 1), range(N)
        # Declaration order is the order within a stage: x_k, then t1_k (the stage's state), then u_k.
        X = nlp.variable("state", problem.nx, N + 1, problem.state_bounds.lower, problem.state_bounds.upper,
                         guess.state_at(np.linspace(0.0, 1.0, N + 1)).T, stages=nodes)
        # t1 is bounded at node 0 only: the gap rows carry it to the others, and N + 1 copies of the
        # bound would add N + 1 barrier terms for one constraint.
        lower, upper = np.full((1, N + 1), -np.inf), np.full((1, N + 1), np.inf)
        lower[0, 0], upper[0, 0] = problem.final_time.lower[0], problem.final_time.upper[0]
        T = nlp.variable("final_time", 1, N + 1, lower, upper, guess.final_time, stages=nodes)
        U = nlp.variable("control", problem.nu, N, problem.control_bounds.lower, problem.control_bounds.upper,
                         guess.control_at(self.control_times()).T, stages=intervals)
        P = nlp.parameter("problem", problem.parameters.values)
        X_next, cost = nlp.stages(self.interval_map(problem), N, X[:, :-1], U, T[:, :-1] / N, P)
        # Gap-closing rows of stage k, in the order of the stage's state (x, then t1): +1 on x_{k+1}.
        nlp.equal("continuity", X[:, 1:], X_next, stages=intervals)
        nlp.equal("final_time_continuity", T[:, 1:], T[:, :-1], stages=intervals)
        # Mixed constraints of stage k may see (x_k, u_k) only. At the interval's start they take
        # x_k; at its end they take the integrator's end state F(x_k, u_k) instead of the variable
        # x_{k+1} (equal at a solution, and a function of stage k alone, staged like the intervals):
        # the same 2N points as MultipleShooting. At the start alone, the end of each interval went unconstrained and
        # the limit was exceeded between nodes by O(h) (0.12 at N = 20, 0.04 at N = 60).
        self.add_mixed_constraints(nlp, problem, self.node_point(problem), N, (X[:, :-1], U), stages=intervals)
        if problem.mixed_path_constraints:
            F = self.interval_map(problem)  # (x_k, u_k, h, p) -> (x_{k+1}, cost)
            ins = [ca.MX.sym(F.name_in(i), F.sparsity_in(i)) for i in range(F.n_in())]
            end_point = ca.Function("end_point", ins, [F(*ins)[0], ins[1]], F.name_in(), ["x_end", "u_end"])
            self.add_mixed_constraints(nlp, problem, end_point, N, (X[:, :-1], U, T[:, :-1] / N, P), suffix="@end",
                                       stages=intervals)
        self.add_node_constraints(nlp, problem, X, P)
        nlp.minimize(ca.sum2(cost) + problem.with_parameters("terminal_cost")(X[:, -1], P))
        return nlp

    def describe(self):
        return f"multiple shooting, RK4 x{self.substeps}, stage-wise layout, N={self.N}"


class StagewiseLieMultipleShooting(_GroupPreserving, StagewiseMultipleShooting):
    """LieMultipleShooting (RKMK4 on the group) in the stage-wise layout."""

    integrator = LieMultipleShooting.integrator
    interval = LieMultipleShooting.interval
    interval_map = LieMultipleShooting.interval_map

    def describe(self):
        return f"multiple shooting, RKMK4 (exp chart) x{self.substeps}, stage-wise layout, N={self.N}"
