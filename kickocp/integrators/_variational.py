"""A flow, its running-cost quadrature and its variational equations, by a registered integrator.

The indirect method's shooting map needs the extremal flow to ~1e-12 and its Jacobian. Two
integrators serve (``indirect.integrator``, the registry's "indirect" use):

* ``"gbs"`` (default): :func:`.gbs_step` (order 12) on ``steps`` equal macro steps.
* ``"cvodes"``: CVODES (Adams) at ``tol``. Measured: at 1e-14 its error at t1 is up to 3.5e-10
  on the thesis-convention extremal (BDF at 1e-12: 2e-9), which caps the true shooting residual
  near 1e-10; kept for comparison (CVODES at 1e-12 is not enough here).

Both integrate ``dy/ds = P F(y)`` on ``s ∈ [0, 1]`` (``P`` the segment's duration) with the
running cost ``l(y)`` as a quadrature, and the variational equations ``Φ' = P A Φ``,
``ψ' = F + P A ψ`` (``A = ∂F/∂y`` by AD, ``Φ = ∂y/∂y0``, ``ψ = ∂y/∂P``) with the flow.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ._cvodes import flow_options as _cvodes_options
from ._extrapolation import gbs_step


class VariationalFlow:
    """``end``, ``variational`` and ``grid`` evaluations of ``y' = F(y)``, by either integrator.

    ``flow(y) -> F`` and ``quadrature(y) -> l`` are CasADi Functions (or callables on SX).
    """

    KINDS = ("gbs", "cvodes")  # the integrators with the "indirect" use (checked in the tests)

    def __init__(self, flow, quadrature, integrator: str = "gbs", steps: int = 50, tol: float = 1e-14):
        if integrator not in self.KINDS:
            raise ValueError(f"indirect integrator must be one of {self.KINDS} (got {integrator!r})")
        self.kind, self.steps, self.tol = integrator, int(steps), tol
        ny = flow.size1_in(0)
        y, P = ca.SX.sym("y", ny), ca.SX.sym("P")
        q = ca.SX.sym("q")
        F = flow(y)
        l = quadrature(y)
        Phi, psi = ca.SX.sym("Phi", ny, ny), ca.SX.sym("psi", ny)
        A = ca.jacobian(F, y)
        var_rhs = ca.vertcat(P * F, ca.vec(P * ca.mtimes(A, Phi)), F + P * ca.mtimes(A, psi))
        var_state = ca.vertcat(y, ca.vec(Phi), psi)
        self._ny = ny
        if integrator == "cvodes":
            opts = _cvodes_options(tol)
            self._end = ca.integrator("extremal_flow", "cvodes", {"x": y, "p": P, "ode": P * F, "quad": P * l}, 0.0, 1.0, opts)
            self._var = ca.integrator("variational_flow", "cvodes", {"x": var_state, "p": P, "ode": var_rhs}, 0.0, 1.0, opts)
            self._flow_dae = {"x": y, "p": P, "ode": P * F}
        else:
            H = ca.SX.sym("H")
            zq = ca.vertcat(y, q)
            flow_q = ca.Function("flow_with_cost", [zq, P], [ca.vertcat(P * F, P * l)])  # ignores q
            self._step = ca.Function("gbs_flow_step", [zq, P, H], [gbs_step(lambda v: flow_q(v, P), zq, H)])
            rhs_v = ca.Function("rhs_v", [var_state, P], [var_rhs])
            self._var_step = ca.Function("gbs_variational_step", [var_state, P, H],
                                         [gbs_step(lambda v: rhs_v(v, P), var_state, H)])
            self._end_acc = self._step.mapaccum(self.steps)
            self._var_acc = self._var_step.mapaccum(self.steps)

    def end(self, y0, P):
        """``(y(1), ∫ l ds)``."""
        if self.kind == "cvodes":
            out = self._end(x0=y0, p=P)
            return np.asarray(out["xf"]).ravel(), float(out["qf"])
        z = np.asarray(self._end_acc(np.concatenate([np.asarray(y0, float), [0.0]]), P, 1.0 / self.steps))[:, -1]
        return z[: self._ny], float(z[-1])

    def variational(self, y0, P):
        """``(y(1), Φ(1), ψ(1))``."""
        ny = self._ny
        v0 = np.concatenate([np.asarray(y0, float), np.eye(ny).ravel(order="F"), np.zeros(ny)])
        if self.kind == "cvodes":
            out = np.asarray(self._var(x0=v0, p=P)["xf"]).ravel()
        else:
            out = np.asarray(self._var_acc(v0, P, 1.0 / self.steps))[:, -1]
        return out[:ny], out[ny : ny + ny * ny].reshape(ny, ny, order="F"), out[ny + ny * ny :]

    def grid(self, y0, P, points: int):
        """``y`` at ``s = 0, 1/points, …, 1`` (rows)."""
        if self.kind == "cvodes":
            s = np.linspace(0.0, 1.0, points + 1)[1:]
            integ = ca.integrator("extremal_grid", "cvodes", self._flow_dae, 0.0, list(s), _cvodes_options(self.tol))
            ys = np.asarray(integ(x0=y0, p=P)["xf"]).T
        else:
            # At least the shooting's own steps per output interval, so the grid is as accurate.
            sub = max(1, int(np.ceil(self.steps / points)))
            acc = self._step.mapaccum(points * sub)
            zs = np.asarray(acc(np.concatenate([np.asarray(y0, float), [0.0]]), P, 1.0 / (points * sub)))
            ys = zs[: self._ny, sub - 1 :: sub].T
        return np.vstack([np.asarray(y0, float), ys])
