"""The classic explicit Runge–Kutta method (RK4), for simulation and for shooting intervals."""

from __future__ import annotations

import casadi as ca

from ._steppers import OneStepMethod


def rk4_update(f, z, t, dt):
    """One RK4 step of ``z' = f(z, t)`` (symbolic)."""
    k1 = f(z, t)
    k2 = f(z + dt / 2 * k1, t + dt / 2)
    k3 = f(z + dt / 2 * k2, t + dt / 2)
    k4 = f(z + dt * k3, t + dt)
    return z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_step(dynamics: ca.Function, running_cost: ca.Function | None, substeps: int = 1) -> ca.Function:
    """Classic RK4 over one interval of length ``h`` with ``substeps`` equal steps.

    Returns ``F(x, u, h, p) -> (xf, q)`` with ``q`` the RK4 quadrature of the running cost
    ``running_cost(x, u, p)``, integrated alongside the state so that cost and state are of the
    same order (without a running cost ``p`` is empty and ``q`` zero).
    """
    nx, nu = dynamics.size1_in(0), dynamics.size1_in(1)
    n_params = running_cost.size1_in(2) if running_cost is not None else 0
    x, u, h, p = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h"), ca.SX.sym("p", n_params)

    def rhs(z, _t):  # autonomous over the interval: the control is held
        xdot = dynamics(z[:nx], u)
        qdot = running_cost(z[:nx], u, p) if running_cost is not None else 0
        return ca.vertcat(xdot, qdot)

    z = ca.vertcat(x, 0)
    dt = h / substeps
    for _ in range(substeps):
        z = rk4_update(rhs, z, 0, dt)
    return ca.Function("rk4_interval", [x, u, h, p], [z[:nx], z[nx]], ["x", "u", "h", "p"], ["xf", "q"])


class RK4(OneStepMethod):
    """The classic explicit Runge–Kutta method: order 4, neither symplectic nor norm-keeping.

    Simulates (:meth:`segment`) and gives multiple shooting its interval map (:meth:`interval`).
    """

    name = "rk4"
    order = 4
    uses = frozenset({"simulate", "interval"})

    interval = staticmethod(rk4_step)

    def step_expression(self, z, t, dt, p, effort=None):
        return rk4_update(lambda zz, tt: self.rhs(zz, tt, p), z, t, dt), ca.MX(0)
