"""Single and multiple shooting of the extremal flow, solved by a globalised Newton method.

Time is normalised, ``t = s t1``, so t1 is an ordinary unknown. With M segments (M = 1 is single
shooting) the unknowns are

    z = (λ(0), t1, (x_k, λ_k) for the M - 1 interior nodes),

and the residual is the continuity of (x, λ) at the interior nodes (``space.continuity``: on a
rotor block, vec(q_start⁻¹ ⊗ q_end) and |q_start|² - 1, so the system stays square with the
node's 4 quaternion components as unknowns) followed by the n + 1
terminal conditions of :meth:`PMPSystem.terminal_conditions`: a square system. The flow and its
variational equations are integrated by :class:`kickocp.integrators.VariationalFlow` (order-12
extrapolation by default, accurate to ~2e-12; docs/model.md §6: a loose integrator makes Newton converge on its noise).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..integrators import VariationalFlow
from .pmp import PMPSystem


def extremal_flow(pmp: PMPSystem, integrator: str = "gbs", steps: int = 50, tol: float = 1e-14) -> VariationalFlow:
    """The PMP flow ``y' = F(y)``, ``y = (x, λ)``, with the minimised running cost as quadrature."""
    return VariationalFlow(pmp.flow, lambda y: pmp.running(y[: pmp.nx], y[pmp.nx :]), integrator, steps, tol)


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

    def __init__(self, pmp: PMPSystem, x0, null_basis, segments: int = 1, flow: VariationalFlow | None = None):
        if int(segments) != segments or segments < 1:
            raise ValueError(f"the number of shooting segments must be a positive integer (got {segments})")
        self.pmp, self.x0 = pmp, np.asarray(x0, float)
        self.layout = ShootingLayout(pmp.nx, pmp.nl, int(segments))
        self.flow = flow or extremal_flow(pmp)
        self.null_basis = np.asarray(null_basis, float)
        tc = pmp.terminal_conditions(self.null_basis)
        x, lam = ca.SX.sym("x", pmp.nx), ca.SX.sym("lam", pmp.nl)
        r = tc(x, lam)
        self._terminal = ca.Function("terminal", [x, lam], [r, ca.jacobian(r, ca.vertcat(x, lam))])
        # Continuity at an interior node, in the costate space's own terms (y_end - y_start for
        # coordinates; on a rotor block 3 rotation components and the start's unit norm).
        ye, ys = ca.SX.sym("y_end", pmp.ny), ca.SX.sym("y_start", pmp.ny)
        c = pmp.space.continuity(ye[: pmp.nx], ye[pmp.nx :], ys[: pmp.nx], ys[pmp.nx :])
        self._continuity = ca.Function("continuity", [ye, ys], [c, ca.jacobian(c, ye), ca.jacobian(c, ys)])

    def segment_starts(self, z) -> list[np.ndarray]:
        lam0, _, nodes = self.layout.split(np.asarray(z, float))
        return [np.concatenate([self.x0, lam0])] + [np.asarray(n) for n in nodes]

    def _ends(self, z):
        P = float(z[self.layout.nl]) / self.layout.segments
        outs = [self.flow.end(s, P) for s in self.segment_starts(z)]
        return [y for y, _ in outs], sum(q for _, q in outs)

    def end_state(self, z) -> np.ndarray:
        """``y(t1)`` integrated from the last segment's start."""
        return self._ends(np.asarray(z, float))[0][-1]

    def residual(self, z) -> np.ndarray:
        z = np.asarray(z, float)
        ends, _ = self._ends(z)
        starts = self.segment_starts(z)
        parts = [np.asarray(self._continuity(ends[k], starts[k + 1])[0]).ravel() for k in range(self.layout.segments - 1)]
        x1, lam1 = ends[-1][: self.pmp.nx], ends[-1][self.pmp.nx :]
        parts.append(np.asarray(self._terminal(x1, lam1)[0]).ravel())
        return np.concatenate(parts)

    def jacobian(self, z):
        """``(F(z), ∂F/∂z)`` from the variational equations of every segment."""
        z = np.asarray(z, float)
        L, M, ny, nl = self.layout, self.layout.segments, self.layout.ny, self.layout.nl
        P = float(z[nl]) / M
        starts = self.segment_starts(z)
        J = np.zeros((L.size, L.size))
        F = np.zeros(L.size)

        def columns(k):  # where segment k's start lives in z, and which of its rows are unknowns
            return (slice(0, nl), slice(ny - nl, ny)) if k == 0 else (slice(nl + 1 + (k - 1) * ny, nl + 1 + k * ny), slice(0, ny))

        for k in range(M):
            end, Phi, psi = self.flow.variational(starts[k], P)
            cols, sub = columns(k)
            if k < M - 1:
                rows = slice(k * ny, (k + 1) * ny)
                c, dc_end, dc_start = (np.asarray(v) for v in self._continuity(end, starts[k + 1]))
                F[rows] = c.ravel()
                J[rows, cols] = dc_end @ Phi[:, sub]
                J[rows, nl] = dc_end @ psi / M
                J[rows, columns(k + 1)[0]] = dc_start
            else:
                rows = slice((M - 1) * ny, L.size)
                r, dr = self._terminal(end[: self.pmp.nx], end[self.pmp.nx :])
                dr = np.asarray(dr)
                F[rows] = np.asarray(r).ravel()
                J[rows, cols] = dr @ Phi[:, sub]
                J[rows, nl] = dr @ psi / M
        return F, J

    def cost(self, z) -> float:
        ends, running = self._ends(np.asarray(z, float))
        return running + float(self.pmp.problem.terminal_cost(ends[-1][: self.pmp.nx]))

    def dense(self, z, points_per_segment: int = 400):
        """Times and ``y = (x, λ)`` on a fine grid, integrated segment by segment."""
        z = np.asarray(z, float)
        T = z[self.layout.nl]
        M = self.layout.segments
        s = np.linspace(0.0, 1.0, points_per_segment + 1)
        ts, ys = [], []
        for k, y0 in enumerate(self.segment_starts(z)):
            ts.append((k + s) * T / M)
            ys.append(self.flow.grid(y0, T / M, points_per_segment))
        return np.concatenate(ts), np.vstack(ys)


@dataclass
class NewtonReport:
    z: np.ndarray
    residual: float  # max |F| at z
    iterations: int
    converged: bool
    message: str
    history: list = field(default_factory=list)  # max |F| before each step
    tolerance: float = float("nan")  # the stopping tolerance in force at the end (scaled_tolerance)


# The rounding floor of the shooting map, relative to its first-order model u ‖J‖∞ max(1, ‖z‖∞):
# rounding z to working precision moves F by up to that; the integration's own rounding, amplified
# by the same flow sensitivities, adds more. Measured ratio (spread of F under ±u perturbations of
# z, 10 samples) / model at the shipped solutions (scripts/indirect_trust.py): 4.4, 10.7, 3.7 (hard
# ends: planar, thesis, roundhouse), 5.8, 1.3, 2.8 (soft ends). 20 covers the largest by ~2.
ROUNDING_SAFETY = 20.0
# Never stop above this, whatever ‖J‖ (far from a solution ‖J‖ can be huge): it is the threshold the
# returned extremal's re-evaluated residual must meet (verification.THRESHOLDS), so a stop above
# it could only ever be a failure labelled as Newton's success.
MAX_TOLERANCE = 1e-7


def scaled_tolerance(J, z, tol: float) -> float:
    """Newton's stopping tolerance: ``tol`` or the shooting map's rounding floor if that is larger,
    ``ROUNDING_SAFETY · u · ‖J‖∞ · max(1, ‖z‖∞)`` (at most ``MAX_TOLERANCE``). Below it F is rounding noise (a soft end's
    weight makes ‖J‖ ~1e5 on the planar kick: floor ~1e-9, where 1e-11 cannot be reached).
    Newton's tolerance only: the returned extremal is verified against fixed thresholds."""
    model = np.finfo(float).eps * float(np.max(np.sum(np.abs(J), axis=1))) * max(1.0, float(np.max(np.abs(z))))
    return max(float(tol), min(ROUNDING_SAFETY * model, MAX_TOLERANCE))


def newton(problem: ShootingProblem, z0, tol: float = 1e-11, max_iter: int = 30, min_step: float = 1e-6,
           globalisation: str = "natural") -> NewtonReport:
    """Newton's method with a backtracking line search.

    ``globalisation = "natural"`` (default): Deuflhard's natural monotonicity test, affine
    invariant: accept the step length α when the simplified Newton correction at the trial point,
    ``|J⁻¹ F(z + α δ)|``, is at most ``(1 - α/4) |δ|`` (J the Jacobian at z, reused).
    ``"armijo"``: accept when ``|F(z + α δ)| ≤ (1 - 1e-4 α) |F(z)|``. Either way α is halved
    down to ``min_step``; a failed integration (NaN, CVODES error) rejects the trial point.
    Converged means ``max|F| ≤ τ``, ``τ = scaled_tolerance(J, z, tol)`` from the latest Jacobian
    (``τ = tol`` before the first one): ``tol`` unless the map's rounding floor is above it.
    """
    if globalisation not in ("natural", "armijo"):
        raise ValueError(f"globalisation must be 'natural' or 'armijo' (got {globalisation!r})")
    z = np.asarray(z0, float).copy()

    def evaluate(zz):
        try:
            F = problem.residual(zz)
        except RuntimeError:
            return None
        return F if np.all(np.isfinite(F)) else None

    F = evaluate(z)
    if F is None:
        return NewtonReport(z, float("nan"), 0, False, "the flow cannot be integrated from the initial guess")
    history, tau = [], float(tol)
    for it in range(max_iter + 1):
        norm = float(np.max(np.abs(F)))
        history.append(norm)
        if norm <= tau:
            return NewtonReport(z, norm, it, True, "converged", history, tau)
        if it == max_iter:
            break
        try:
            _, J = problem.jacobian(z)
            tau = scaled_tolerance(J, z, tol) if np.all(np.isfinite(J)) else tau
            if norm <= tau:
                return NewtonReport(z, norm, it, True, "converged", history, tau)
            lu = _factorised(J)
            delta = lu(-F)
        except (RuntimeError, np.linalg.LinAlgError):
            return NewtonReport(z, norm, it, False, "singular Jacobian or failed sensitivity integration", history, tau)
        if not np.all(np.isfinite(delta)):
            return NewtonReport(z, norm, it, False, "singular Jacobian", history, tau)
        alpha, l2, dl2 = 1.0, np.linalg.norm(F), np.linalg.norm(delta)
        while alpha >= min_step:
            trial = z + alpha * delta
            if trial[problem.layout.nl] > 0:  # t1 must stay positive
                F_new = evaluate(trial)
                if F_new is not None:
                    if globalisation == "armijo":
                        ok = np.linalg.norm(F_new) <= (1 - 1e-4 * alpha) * l2
                    else:
                        ok = np.linalg.norm(lu(-F_new)) <= (1 - alpha / 4) * dl2
                    # At the integrator's noise floor neither test can be met; a full step that
                    # does not increase |F| is then the best there is.
                    if ok or (alpha == 1.0 and np.max(np.abs(F_new)) <= max(norm, 100 * tau) and norm < 1e3 * tau):
                        break
            alpha /= 2
        else:
            return NewtonReport(z, norm, it, False, "line search failed (no acceptable step)", history, tau)
        z, F = trial, F_new
    return NewtonReport(z, float(np.max(np.abs(F))), max_iter, False, f"no convergence in {max_iter} Newton steps", history, tau)


def _factorised(J):
    """A solver for ``J x = b``, factorised once for the Newton step and its line search.

    numpy has no LU object, so the inverse is the factorisation: computing it costs a third of
    an SVD, it gives the 1-norm condition number exactly, and each solve is then a product (with
    one step of iterative refinement, which restores the accuracy of a direct solve). With an SVD
    for the condition number and a fresh solve per trial point, 300 shooting segments (2400
    unknowns) spent 7 of 9.5 s there.
    """
    J = np.array(J, float)
    if not np.all(np.isfinite(J)):
        raise np.linalg.LinAlgError("non-finite Jacobian")
    inverse = np.linalg.inv(J)  # LinAlgError if exactly singular
    if not np.all(np.isfinite(inverse)) or np.linalg.norm(J, 1) * np.linalg.norm(inverse, 1) > 1e15:
        raise np.linalg.LinAlgError("singular Jacobian")

    def solve(b):
        x = inverse @ b
        return x + inverse @ (b - J @ x)

    return solve
