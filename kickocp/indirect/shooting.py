"""Single and multiple shooting of the extremal flow, solved by a globalised Newton method.

Time is normalised, ``t = s t1``, so t1 is an ordinary unknown. With M segments (M = 1 is single
shooting) the unknowns are

    z = (λ(0), t1, (x_k, λ_k) for the M - 1 interior nodes),

and the residual is the continuity of (x, λ) at the interior nodes followed by the n + 1
terminal conditions of :meth:`PMPSystem.terminal_conditions`: a square system. The flow is
integrated by CVODES at tolerance ``integrator_tol`` (1e-12 by default: SPEC §6 measured that
at 1e-6 Newton converges on integrator noise) and its Jacobian comes from CVODES's forward
sensitivities through CasADi's AD, so Newton uses the exact derivative of the integrated map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .pmp import PMPSystem


def flow_integrator(pmp: PMPSystem, tol: float, grid=None) -> ca.Function:
    """``(y0, T) -> (y(1), ∫ l)`` of ``dy/ds = T F(y)`` over ``s ∈ [0, 1]`` (or on ``grid``)."""
    y, T = ca.SX.sym("y", pmp.ny), ca.SX.sym("T")
    dae = {"x": y, "p": T, "ode": T * pmp.flow(y), "quad": T * pmp.running(y[: pmp.nx], y[pmp.nx :])}
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 200000, "fsens_err_con": True}
    return ca.integrator("extremal_flow", "cvodes", dae, 0.0, 1.0 if grid is None else list(grid), opts)


@dataclass
class ShootingLayout:
    """Where each unknown sits in ``z``."""

    nx: int
    nl: int
    segments: int

    @property
    def ny(self) -> int:
        return self.nx + self.nl

    @property
    def size(self) -> int:
        return self.nl + 1 + self.ny * (self.segments - 1)

    def split(self, z):
        lam0, T = z[: self.nl], z[self.nl]
        nodes = [z[self.nl + 1 + k * self.ny : self.nl + 1 + (k + 1) * self.ny] for k in range(self.segments - 1)]
        return lam0, T, nodes

    def pack(self, lam0, T, nodes=()) -> np.ndarray:
        parts = [np.asarray(lam0, float).ravel(), [float(T)]] + [np.asarray(n, float).ravel() for n in nodes]
        return np.concatenate(parts)


class ShootingProblem:
    """The residual map ``z -> F(z)`` and its Jacobian for ``segments`` shooting segments."""

    def __init__(self, pmp: PMPSystem, x0, null_basis, segments: int = 1, integrator_tol: float = 1e-12):
        if int(segments) != segments or segments < 1:
            raise ValueError(f"the number of shooting segments must be a positive integer (got {segments})")
        self.pmp, self.x0 = pmp, np.asarray(x0, float)
        self.layout = ShootingLayout(pmp.nx, pmp.nl, int(segments))
        self.integrator_tol = integrator_tol
        self.null_basis = np.asarray(null_basis, float)
        step = flow_integrator(pmp, integrator_tol)
        z = ca.MX.sym("z", self.layout.size)
        lam0, T, nodes = self.layout.split(z)
        M = self.layout.segments
        starts = [ca.vertcat(ca.DM(self.x0), lam0)] + list(nodes)
        residual, cost = [], 0
        ends = []
        for k in range(M):
            out = step(x0=starts[k], p=T / M)
            ends.append(out["xf"])
            cost += out["qf"]
        for k in range(M - 1):
            residual.append(ends[k] - starts[k + 1])
        yf = ends[-1]
        residual.append(pmp.terminal_conditions(self.null_basis)(yf[: pmp.nx], yf[pmp.nx :]))
        F = ca.vertcat(*residual)
        self.residual = ca.Function("shooting_residual", [z], [F])
        self.jacobian = ca.Function("shooting_jacobian", [z], [F, ca.jacobian(F, z)])
        x1 = yf[: pmp.nx]
        self.cost = ca.Function("shooting_cost", [z], [cost + pmp.problem.terminal_cost(x1)])

    def end_state(self, z) -> np.ndarray:
        """``y(t1)`` integrated from the last segment's start."""
        z = np.asarray(z, float)
        step = flow_integrator(self.pmp, self.integrator_tol)
        out = step(x0=self.segment_starts(z)[-1], p=z[self.layout.nl] / self.layout.segments)
        return np.asarray(out["xf"]).ravel()

    def segment_starts(self, z) -> list[np.ndarray]:
        lam0, _, nodes = self.layout.split(np.asarray(z, float))
        return [np.concatenate([self.x0, lam0])] + [np.asarray(n) for n in nodes]

    def dense(self, z, points_per_segment: int = 400):
        """Times and ``y = (x, λ)`` on a fine grid, integrated segment by segment."""
        z = np.asarray(z, float)
        T = z[self.layout.nl]
        M = self.layout.segments
        grid = np.linspace(0.0, 1.0, points_per_segment + 1)
        integ = flow_integrator(self.pmp, self.integrator_tol, grid[1:])
        ts, ys = [], []
        for k, y0 in enumerate(self.segment_starts(z)):
            yk = np.asarray(integ(x0=y0, p=T / M)["xf"]).T
            ts.append((k + grid) * T / M)
            ys.append(np.vstack([y0, yk]))
        return np.concatenate(ts), np.vstack(ys)


@dataclass
class NewtonReport:
    z: np.ndarray
    residual: float  # max |F| at z
    iterations: int
    converged: bool
    message: str
    history: list = field(default_factory=list)  # max |F| before each step


def newton(problem: ShootingProblem, z0, tol: float = 1e-11, max_iter: int = 30, min_step: float = 1e-6) -> NewtonReport:
    """Newton's method with a backtracking (Armijo) line search on ½|F|².

    A step is halved until ``|F(z + α δ)| ≤ (1 - 1e-4 α) |F(z)|`` or ``α < min_step``; a failed
    integration (NaN, CVODES error) counts as a rejected step. Converged means ``max|F| ≤ tol``.
    """
    z = np.asarray(z0, float).copy()

    def evaluate(zz):
        try:
            F = np.asarray(problem.residual(zz)).ravel()
        except RuntimeError:
            return None
        return F if np.all(np.isfinite(F)) else None

    F = evaluate(z)
    if F is None:
        return NewtonReport(z, float("nan"), 0, False, "the flow cannot be integrated from the initial guess")
    history = []
    for it in range(max_iter + 1):
        norm = float(np.max(np.abs(F)))
        history.append(norm)
        if norm <= tol:
            return NewtonReport(z, norm, it, True, "converged", history)
        if it == max_iter:
            break
        try:
            _, J = problem.jacobian(z)
            delta = np.linalg.solve(np.asarray(J), -F)
        except (RuntimeError, np.linalg.LinAlgError):
            return NewtonReport(z, norm, it, False, "singular Jacobian or failed sensitivity integration", history)
        if not np.all(np.isfinite(delta)):
            return NewtonReport(z, norm, it, False, "singular Jacobian", history)
        alpha, l2 = 1.0, np.linalg.norm(F)
        while alpha >= min_step:
            trial = z + alpha * delta
            if trial[problem.layout.nl] > 0:  # t1 must stay positive
                F_new = evaluate(trial)
                if F_new is not None and np.linalg.norm(F_new) <= (1 - 1e-4 * alpha) * l2:
                    break
            alpha /= 2
        else:
            # Near the root the merit can stall at the integrator's noise floor; report it.
            return NewtonReport(z, norm, it, False, "line search failed (no decrease of |F|)", history)
        z, F = trial, F_new
    return NewtonReport(z, float(np.max(np.abs(F))), max_iter, False, f"no convergence in {max_iter} Newton steps", history)
