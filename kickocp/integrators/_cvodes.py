"""CVODES (SUNDIALS, through CasADi): the adaptive reference of the fixed-step integrators.

Three uses, one integrator: :class:`CVODES` simulates (BDF, variable step and order),
:class:`ReferenceIntegrator` integrates every interval of a trajectory at once for the defect
check and replays (Adams), and :func:`flow_options` sets it up for the extremal flow of the
indirect method (:class:`.VariationalFlow`).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ._base import SteppingError
from ._steppers import Stepper


def flow_options(tol: float) -> dict:
    """CVODES (Adams, functional iteration) at ``tol`` for the extremal flow (not stiff)."""
    return {"abstol": tol, "reltol": tol, "max_num_steps": 500000,
            "linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}


class CVODES(Stepper):
    """CasADi's CVODES (BDF, variable step and order) at tight tolerance: the reference."""

    name = "cvodes"
    order = None
    uses = frozenset({"simulate", "indirect", "reference"})

    def __init__(self, rhs: ca.Function, tol: float = 1e-12):
        super().__init__(rhs)
        self.tol = tol
        self._integrators = lru_cache(maxsize=4)(self._integrator)

    def _integrator(self, dt: float, n: int):
        z, tau, params = ca.SX.sym("z", self.nz), ca.SX.sym("tau"), ca.SX.sym("params", 1 + self.np)
        # Local time tau from 0 with the segment's start time as a parameter, so one integrator
        # serves every segment of the same shape.
        ode = {"x": z, "t": tau, "p": params, "ode": self.rhs(z, params[0] + tau, params[1:])}
        grid = [dt * k for k in range(1, n + 1)]
        opts = {"abstol": self.tol, "reltol": self.tol, "max_num_steps": 1000000}
        return ca.integrator("reference", "cvodes", ode, 0.0, grid, opts)

    def segment(self, z0, t0, dt, n, p):
        z0 = np.asarray(z0, float).ravel()
        try:
            out = self._integrators(float(dt), int(n))(x0=z0, p=np.concatenate([[t0], np.asarray(p, float).ravel()]))
        except RuntimeError as exc:
            raise SteppingError(f"cvodes failed after t = {t0:.6g}: {str(exc).splitlines()[-1]}", z0[None, :]) from None
        return np.vstack([z0, np.asarray(out["xf"]).T])

    def describe(self):
        return f"CVODES (BDF), tolerance {self.tol:g}"


class ReferenceIntegrator:
    """CVODES at tight tolerance over whole intervals, the control a polynomial in time.

    ``u(t0 + s h) = Σ_j U[:, j] ℓ_j(s)``; independent of every transcription's own scheme, it is
    the yardstick for their defects and for replays. :meth:`intervals` integrates all N
    intervals of a trajectory as one stacked system in one call (they share the normalised time
    s in [0, 1]), which is much faster than N calls. CVODES controls a weighted RMS norm, so
    with n stacked states one component may reach sqrt(n) times the tolerance: still 1e-10
    for N = 480 at the default 1e-12.
    """

    def __init__(self, dynamics: ca.Function, basis: ca.Function, tol: float = 1e-12):
        self.dynamics, self.basis, self.tol = dynamics, basis, tol
        self.nx, self.nu, self.d = dynamics.size1_in(0), dynamics.size1_in(1), basis.size1_out(0)
        self._by_count: dict[int, ca.Function] = {}

    def _integrator(self, count: int, grid: tuple[float, ...] | None = None) -> ca.Function:
        """``count`` stacked intervals over s in [0, 1]; with ``grid``, the states at those s."""
        if (count, grid) not in self._by_count:
            nx, nu, d = self.nx, self.nu, self.d
            x, s = ca.SX.sym("x", nx), ca.SX.sym("s")
            h, coeffs = ca.SX.sym("h"), ca.SX.sym("U", nu, d)
            rate = ca.Function("scaled_rate", [x, s, h, ca.vec(coeffs)],
                               [h * self.dynamics(x, ca.mtimes(coeffs, self.basis(s)))]).map(count)
            X, S = ca.MX.sym("X", nx, count), ca.MX.sym("s")
            H, C = ca.MX.sym("H", 1, count), ca.MX.sym("C", nu * d, count)
            # Time is a state (s' = 1) so one integrator serves every interval.
            ode = {"x": ca.vertcat(ca.vec(X), S), "p": ca.vertcat(ca.vec(H), ca.vec(C)),
                   "ode": ca.vertcat(ca.vec(rate(X, S, H, C)), 1)}
            # The leg is not stiff: Adams with functional iteration needs no Jacobian of the
            # stacked system, 3-4x faster than BDF here for the same defects (to 1e-10).
            opts = {"abstol": self.tol, "reltol": self.tol, "max_num_steps": 100000,
                    "linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}
            self._by_count[(count, grid)] = ca.integrator("reference", "cvodes", ode, 0.0, list(grid) if grid else 1.0, opts)
        return self._by_count[(count, grid)]

    def intervals(self, x0, coeffs, h) -> np.ndarray:
        """End states of intervals starting at ``x0[k]`` (count x nx) with controls ``coeffs[k]``."""
        x0 = np.atleast_2d(np.asarray(x0, float))
        coeffs = np.asarray(coeffs, float).reshape(len(x0), self.nu, self.d)
        count = len(x0)
        h = np.broadcast_to(np.asarray(h, float), (count,))
        p = np.concatenate([h, np.stack([c.ravel(order="F") for c in coeffs], axis=1).ravel(order="F")])
        out = self._integrator(count)(x0=np.concatenate([x0.T.ravel(order="F"), [0.0]]), p=p)
        return np.asarray(out["xf"]).ravel()[:-1].reshape(count, self.nx)

    def samples(self, x0, coeffs, h, grid) -> tuple[np.ndarray, np.ndarray]:
        """States and controls of every interval at the normalised times ``grid`` (in (0, 1]):
        arrays (count, len(grid), nx) and (count, len(grid), nu)."""
        x0 = np.atleast_2d(np.asarray(x0, float))
        coeffs = np.asarray(coeffs, float).reshape(len(x0), self.nu, self.d)
        count, grid = len(x0), tuple(float(g) for g in grid)
        h = np.broadcast_to(np.asarray(h, float), (count,))
        p = np.concatenate([h, np.stack([c.ravel(order="F") for c in coeffs], axis=1).ravel(order="F")])
        out = np.asarray(self._integrator(count, grid)(x0=np.concatenate([x0.T.ravel(order="F"), [0.0]]), p=p)["xf"])
        states = out[:-1].reshape(count, self.nx, len(grid)).transpose(0, 2, 1)  # rows: vec(X), X nx x count
        basis = np.column_stack([np.asarray(self.basis(g)).ravel() for g in grid])  # d x len(grid)
        controls = np.einsum("kud,dg->kgu", coeffs, basis)
        return states, controls

    def interval(self, x0, coeffs, h) -> np.ndarray:
        return self.intervals(np.asarray(x0, float)[None, :], np.asarray(coeffs, float)[None], h)[0]
