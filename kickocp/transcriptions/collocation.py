"""Direct collocation (Legendre or Radau), controls at the collocation points by default.

With the controls as collocation-point variables the scheme keeps its full order (2d - 1 for
Radau, 2d for Legendre) in the cost; piecewise-constant controls (``controls="intervals"``, what
rockit's DirectCollocation does) cap it at 2 (docs/model.md §6).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ..integrators import lagrange_basis
from ._template import Transcription

SCHEMES = ("legendre", "radau")


def _lagrange(nodes, j) -> np.poly1d:
    p = np.poly1d([1.0])
    for r, node in enumerate(nodes):
        if r != j:
            p *= np.poly1d([1.0, -node]) / (nodes[j] - node)
    return p


def collocation_coefficients(tau):
    """Derivative matrix C and continuity D on the nodes ``[0] + tau``; quadrature weights B
    (read-only arrays, derived once per process for each set of points: a solve and the replay
    of its result, :mod:`kickocp.replay`, share them)."""
    return _coefficients(tuple(float(t) for t in tau))


@lru_cache(maxsize=None)
def _coefficients(tau: tuple[float, ...]):
    """:func:`collocation_coefficients`.

    B are the weights of the interpolant through the collocation points alone (the Gauss or
    Radau weights): the integrand is only known there. (The weights of the basis that includes
    0 coincide for d >= 2, but not for Radau with d = 1, where ∫ℓ_0 = 1/2.)
    """
    nodes = [0.0] + list(tau)
    d = len(tau)
    C, D = np.zeros((d + 1, d + 1)), np.zeros(d + 1)
    for j in range(d + 1):
        p = _lagrange(nodes, j)
        D[j] = p(1.0)
        C[j] = np.polyder(p)(nodes)
    B = np.array([np.polyint(_lagrange(list(tau), j))(1.0) for j in range(d)])
    for a in (C, D, B):
        a.flags.writeable = False  # shared by every transcription on these points
    return C, D, B


class Collocation(Transcription):
    name = "collocation"

    def __init__(self, N: int, scheme: str = "radau", degree: int = 3, controls: str = "points"):
        super().__init__(N)
        if controls not in ("points", "intervals"):
            raise ValueError(f"collocation controls must be 'points' or 'intervals' (got {controls!r})")
        self.controls = controls
        if scheme not in SCHEMES:
            raise ValueError(f"collocation scheme must be one of {SCHEMES} (got {scheme!r})")
        if int(degree) != degree or not 1 <= degree <= 5:
            raise ValueError(f"collocation degree must be an integer from 1 to 5 (got {degree})")
        self.scheme, self.degree = scheme, int(degree)
        self.tau = np.array(ca.collocation_points(self.degree, scheme))
        self.C, self.D, self.B = collocation_coefficients(self.tau)
        self.order = (2 * self.degree - 1 if scheme == "radau" else 2 * self.degree) if controls == "points" else 2

    def _interval(self, problem) -> ca.Function:
        """Defects, end state and cost quadrature of one interval."""
        nx, nu, d = problem.nx, problem.nu, self.degree
        x0, Xc, Uc, h = ca.SX.sym("x0", nx), ca.SX.sym("Xc", nx, d), ca.SX.sym("Uc", nu, d), ca.SX.sym("h")
        p = ca.SX.sym("p", problem.parameters.size)
        running_cost = problem.with_parameters("running_cost")
        Z = ca.horzcat(x0, Xc)
        defects, cost = [], 0
        for j in range(1, d + 1):
            slope = ca.mtimes(Z, self.C[:, j])
            x_j, u_j = Xc[:, j - 1], Uc[:, j - 1]
            # Scaled by h (not divided): docs/model.md §6's multiplier mapping assumes this form.
            defects.append(h * problem.dynamics(x_j, u_j) - slope)
            cost += self.B[j - 1] * h * running_cost(x_j, u_j, p)
        x_end = ca.mtimes(Z, self.D)
        return ca.Function("collocation_interval", [x0, Xc, Uc, h, p], [ca.horzcat(*defects), x_end, cost],
                           ["x0", "Xc", "Uc", "h", "p"], ["defects", "xf", "q"])

    def add_dynamics(self, nlp, problem, X, h, P):
        Xc = nlp.variable("collocation_state", problem.nx, self.N * self.degree,
                          problem.state_bounds.lower, problem.state_bounds.upper, problem.guess.state_at(self.point_times()).T)
        s_controls = self.control_times()
        U = nlp.variable("control", problem.nu, len(s_controls),
                         problem.control_bounds.lower, problem.control_bounds.upper, problem.guess.control_at(s_controls).T)
        # One control per interval is the same control at each of its collocation points.
        U_points = U if self.controls == "points" else ca.reshape(ca.repmat(U, self.degree, 1), problem.nu, self.N * self.degree)
        defects, X_next, cost = nlp.stages(self._interval(problem), self.N, X[:, :-1], Xc, U_points, h, P)
        nlp.constrain("collocation", defects)
        nlp.equal("continuity", X[:, 1:], X_next)  # X[k+1] == Z_k D
        self.add_mixed_constraints(nlp, problem, self._points(problem), self.N, (X[:, :-1], Xc, U_points))
        return ca.sum2(cost)

    def _points(self, problem) -> ca.Function:
        """Where an interval's mixed constraints are enforced: its start node, its collocation points
        and (Legendre) its end, each state with the interval's control polynomial there. The ends
        matter for a constraint in a control: between the points the polynomial is all there is."""
        x0, Xc, Uc = ca.SX.sym("x0", problem.nx), ca.SX.sym("Xc", problem.nx, self.degree), ca.SX.sym("Uc", problem.nu, self.degree)
        return ca.Function("collocation_points", [x0, Xc, Uc], self._with_ends(x0, Xc, ca.horzcat(x0, Xc), Uc))

    def _with_ends(self, x0, Xc, Z, Uc):
        """States and controls at s = 0, the points and (if no point is at s = 1) the end."""
        basis = self.control_basis()
        control_at = lambda s: ca.mtimes(Uc, basis(s)) if self.controls == "points" else Uc[:, 0]  # noqa: E731
        states, controls = [x0, Xc], [control_at(0.0), Uc]
        if self.tau[-1] < 1 - 1e-12:
            states.append(ca.mtimes(Z, self.D))
            controls.append(control_at(1.0))
        return [ca.horzcat(*states), ca.horzcat(*controls)]

    def control_basis(self):
        return lagrange_basis(self.tau if self.controls == "points" else [0.0])

    def point_times(self):
        """Normalised times of the collocation points, interval by interval."""
        return ((np.arange(self.N)[:, None] + self.tau[None, :]) / self.N).ravel()

    def control_times(self):
        return self.point_times() if self.controls == "points" else np.arange(self.N) / self.N

    def describe(self):
        held = "" if self.controls == "points" else ", piecewise-constant controls"
        return f"{self.scheme} collocation, degree {self.degree}{held}, N={self.N}"
