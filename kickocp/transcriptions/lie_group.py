"""Group-preserving transcriptions for problems whose state holds unit quaternions (rotors).

Both work in exponential coordinates about each interval's start node (Munthe-Kaas): on
interval k the rotor is ``q(t) = q_k ⊗ exp(ξ(t))`` with ``ξ(t_k) = 0``, and ``ξ`` obeys
``ξ̇ = dexp⁻¹_ξ(ω)``, ``ω = 2 vec(q̄ ⊗ q̇) / |q|²`` the body angular velocity read off the
problem's own dynamics. The other state components are integrated as they are. The next node is
``q_k ⊗ exp(ξ(t_{k+1}))``: a unit quaternion whenever ``q_k`` is, with no projection; the
initial condition fixes ``q_0``, so by induction every node, every collocation point and every
Runge–Kutta stage is unit to rounding (and to the converged continuity constraints).

* :class:`LieMultipleShooting` — RK4 in these coordinates: the classical RKMK4 method.
* :class:`LieCollocation` — collocation (Radau or Legendre) of the same local ODE: the
  collocation variables of a rotor block are its 3 exponential coordinates, not 4 quaternion
  components, so collocation points lie on the group by construction.

``dexp⁻¹`` is not written by hand: ``M(ξ) = 2 vec(exp(ξ)‾ ⊗ ∂exp/∂ξ)`` (the body velocity of
``exp(ξ(t))`` per unit ``ξ̇``) is an AD Jacobian and ``ξ̇ = M(ξ)⁻¹ ω``. For a rotor turning about
a fixed axis ``ξ`` is the angle times that axis and ``M ω = ω``, so on the maximal torus these
schemes are exactly RK4 / collocation in the joint angles: the planar kick's discrete problem
embeds unchanged (tested).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..integrators import RKMK4, RotorChart
from .collocation import Collocation
from .multiple_shooting import MultipleShooting


class _GroupPreserving:
    """Mixin: normalized node guesses and the unit-norm diagnostic."""

    chart: RotorChart

    def bind(self, problem):
        """Read the problem's rotor blocks (transcribe does this; tests call it directly)."""
        self.chart = RotorChart(problem)
        return self

    def transcribe(self, problem):
        self.bind(problem)
        nlp = super().transcribe(problem)
        s_nodes = np.linspace(0.0, 1.0, self.N + 1)
        nlp.set_guess("state", self.chart.normalized(problem.guess.state_at(s_nodes)).T)
        return nlp

    def unit_norm_error(self, solution) -> float:
        """max ||w| - 1| over every node (and, for collocation, every collocation point)."""
        return self.chart.unit_norm_error(self.point_states(solution))

    def point_states(self, solution) -> np.ndarray:
        return solution.value("state").T


class LieMultipleShooting(_GroupPreserving, MultipleShooting):
    """Multiple shooting with RKMK4 (RK4 in exponential coordinates about each node)."""

    name = "ms"
    integrator = RKMK4  # preserves_group: every node is a unit rotor by construction

    def interval(self) -> ca.Function:
        """``(x_k, u_k, h) -> (x_{k+1}, cost)``: RKMK4 (:class:`kickocp.integrators.RKMK4`)."""
        return self.integrator.interval(self.chart, self.substeps)

    def interval_map(self, problem) -> ca.Function:
        # X[k+1] == q_k ⊗ exp(ξ_end), the rest by RK4: MultipleShooting.add_dynamics does the rest.
        return self.interval()

    def describe(self):
        return f"multiple shooting, RKMK4 (exp chart) x{self.substeps}, N={self.N}"


class LieCollocation(_GroupPreserving, Collocation):
    """Collocation of the local ODE in exponential coordinates about each interval's node."""

    name = "collocation"

    def _interval(self, problem) -> ca.Function:
        chart, d, nu = self.chart, self.degree, problem.nu
        x0, Zc, Uc, h = ca.SX.sym("x0", problem.nx), ca.SX.sym("Zc", chart.nz, d), ca.SX.sym("Uc", nu, d), ca.SX.sym("h")
        p = ca.SX.sym("p", problem.parameters.size)
        base = chart.base_of(x0)
        Z = ca.horzcat(chart.start_of(x0), Zc)
        defects, cost = [], 0
        for j in range(1, d + 1):
            slope = ca.mtimes(Z, self.C[:, j])
            ue = ca.vertcat(Uc[:, j - 1], base)
            defects.append(h * chart.local_dynamics(Zc[:, j - 1], ue) - slope)  # scaled by h, as in Collocation
            cost += self.B[j - 1] * h * chart.local_cost(Zc[:, j - 1], ue, p)
        x_end = chart.state_of(base, ca.mtimes(Z, self.D))
        return ca.Function("lie_collocation_interval", [x0, Zc, Uc, h, p], [ca.horzcat(*defects), x_end, cost],
                           ["x0", "Xc", "Uc", "h", "p"], ["defects", "xf", "q"])

    def add_dynamics(self, nlp, problem, X, h, P):
        chart, d = self.chart, self.degree
        s_points, s_nodes = self.control_times(), np.linspace(0.0, 1.0, self.N + 1)
        nodes = chart.normalized(problem.guess.state_at(s_nodes))
        points = chart.normalized(problem.guess.state_at(self.point_times()))
        z_guess = chart.local(np.repeat(nodes[:-1], d, axis=0), points)  # each point about its interval's start node
        lower, upper = self._local_bounds(problem)
        Zc = nlp.variable("collocation_state", chart.nz, self.N * d, lower, upper, z_guess.T)
        U = nlp.variable("control", problem.nu, len(s_points), problem.control_bounds.lower, problem.control_bounds.upper,
                         problem.guess.control_at(s_points).T)
        # One control per interval (controls = "intervals") is that control at each collocation point.
        U_points = U if self.controls == "points" else ca.reshape(ca.repmat(U, d, 1), problem.nu, self.N * d)
        defects, X_next, cost = nlp.stages(self._interval(problem), self.N, X[:, :-1], Zc, U_points, h, P)
        nlp.constrain("collocation", defects)
        nlp.equal("continuity", X[:, 1:], X_next)
        self.add_mixed_constraints(nlp, problem, self._points(problem), self.N, (X[:, :-1], Zc, U_points))
        return ca.sum2(cost)

    def _points(self, problem) -> ca.Function:
        """Collocation._points with the points as full states ``q_k ⊗ exp(ξ)``."""
        chart, d = self.chart, self.degree
        x0, Zc, Uc = ca.SX.sym("x0", problem.nx), ca.SX.sym("Zc", chart.nz, d), ca.SX.sym("Uc", problem.nu, d)
        base = chart.base_of(x0)
        Xc = ca.horzcat(*[chart.state_of(base, Zc[:, j]) for j in range(d)])
        Z = ca.horzcat(chart.start_of(x0), Zc)
        states, controls = self._with_ends(x0, Xc, Z, Uc)
        if self.tau[-1] < 1 - 1e-12:  # the end, from local coordinates to a state
            states = ca.horzcat(states[:, :-1], chart.state_of(base, ca.mtimes(Z, self.D)))
        return ca.Function("lie_collocation_points", [x0, Zc, Uc], [states, controls])

    def _local_bounds(self, problem):
        """Exponential coordinates are unbounded; the other components keep their bounds."""
        idx = self.chart.other_index
        free = np.full(3 * self.chart.nb, np.inf)
        return (np.r_[-free, problem.state_bounds.lower[idx]], np.r_[free, problem.state_bounds.upper[idx]])

    def point_states(self, solution) -> np.ndarray:
        nodes = solution.value("state")
        Zc = solution.value("collocation_state")
        d = self.degree
        base = np.repeat(np.asarray(self.chart.base_of.map(self.N)(nodes[:, :-1])), d, axis=1)
        points = np.asarray(self.chart.state_of.map(self.N * d)(base, Zc))
        return np.vstack([nodes.T, points.T])

    def describe(self):
        held = "" if self.controls == "points" else ", piecewise-constant controls"
        return f"{self.scheme} collocation on the group (exp chart), degree {self.degree}{held}, N={self.N}"
