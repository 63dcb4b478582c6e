"""Integration steps shared by the transcriptions, the diagnostics and the simulator."""

from __future__ import annotations

import casadi as ca
import numpy as np


def rk4_step(dynamics: ca.Function, running_cost: ca.Function | None, substeps: int = 1) -> ca.Function:
    """Classic RK4 over one interval of length ``h`` with ``substeps`` equal steps.

    Returns ``F(x, u, h) -> (xf, q)`` with ``q`` the RK4 quadrature of the running cost, which
    is integrated alongside the state so that cost and state are of the same order.
    """
    nx, nu = dynamics.size1_in(0), dynamics.size1_in(1)
    x, u, h = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h")

    def rhs(z):
        xdot = dynamics(z[:nx], u)
        qdot = running_cost(z[:nx], u) if running_cost is not None else 0
        return ca.vertcat(xdot, qdot)

    z = ca.vertcat(x, 0)
    dt = h / substeps
    for _ in range(substeps):
        k1 = rhs(z)
        k2 = rhs(z + dt / 2 * k1)
        k3 = rhs(z + dt / 2 * k2)
        k4 = rhs(z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4_interval", [x, u, h], [z[:nx], z[nx]], ["x", "u", "h"], ["xf", "q"])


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


class ReferenceIntegrator:
    """CVODES at tight tolerance over one interval, the control a polynomial in time.

    ``u(t0 + s h) = Σ_j U[:, j] ℓ_j(s)``; independent of every transcription's own scheme, it is
    the yardstick for their defects and for replays.
    """

    def __init__(self, dynamics: ca.Function, basis: ca.Function, tol: float = 1e-12):
        nx, nu = dynamics.size1_in(0), dynamics.size1_in(1)
        d = basis.size1_out(0)
        x, s = ca.SX.sym("x", nx), ca.SX.sym("s")
        h, coeffs = ca.SX.sym("h"), ca.SX.sym("U", nu, d)
        u = ca.mtimes(coeffs, basis(s))
        # Time is a state (s' = 1) so the integrator's time argument is not needed.
        ode = {"x": ca.vertcat(x, s), "p": ca.vertcat(h, ca.vec(coeffs)), "ode": ca.vertcat(h * dynamics(x, u), 1)}
        opts = {"abstol": tol, "reltol": tol, "max_num_steps": 100000}
        self._integrator = ca.integrator("reference", "cvodes", ode, 0.0, 1.0, opts)
        self.nx = nx

    def interval(self, x0, coeffs, h) -> np.ndarray:
        p = np.concatenate([[h], np.asarray(coeffs, float).ravel(order="F")])
        out = self._integrator(x0=np.concatenate([np.asarray(x0, float).ravel(), [0.0]]), p=p)
        return np.asarray(out["xf"]).ravel()[: self.nx]
