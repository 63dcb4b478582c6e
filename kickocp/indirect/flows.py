"""Integrators of the extremal flow and of its variational equations.

The shooting map needs the flow to ~1e-12 and its Jacobian. Two integrators:

* ``"gbs"`` (default): Gragg–Bulirsch–Stoer extrapolation of the modified midpoint rule with the
  step sequence 2, 4, …, 12 (order 12), on ``steps`` equal macro steps. A fixed-step scheme is a
  smooth, deterministic map of its inputs, so Newton converges on it to rounding level instead
  of stalling on adaptive-step noise. Measured on the planar extremals against SciPy's DOP853 at
  rtol 2.3e-14: 2e-12 with 50 steps.
* ``"cvodes"``: CVODES (Adams) at ``tol``. Measured: at 1e-14 its error at t1 is up to 3.5e-10
  on the thesis-convention extremal (BDF at 1e-12: 2e-9), which caps the true shooting residual
  near 1e-10; kept for comparison (SPEC §6's 1e-12 CVODES is not enough here).

Both integrate ``dy/ds = P F(y)`` on ``s ∈ [0, 1]`` (``P`` the segment's duration) with the
running cost as a quadrature, and the variational equations ``Φ' = P A Φ``, ``ψ' = F + P A ψ``
(``A = ∂F/∂y`` by AD, ``Φ = ∂y/∂y0``, ``ψ = ∂y/∂P``) with the flow.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

INTEGRATORS = ("gbs", "cvodes")
GBS_SEQUENCE = (2, 4, 6, 8, 10, 12)


def gbs_step(rhs, z, H, sequence=GBS_SEQUENCE):
    """One extrapolated step of length ``H`` for ``z' = rhs(z)`` (SX expressions)."""

    def midpoint(n):  # Gragg's modified midpoint rule with the smoothing final step
        h = H / n
        prev, cur = z, z + h * rhs(z)
        for _ in range(1, n):
            prev, cur = cur, prev + 2 * h * rhs(cur)
        return 0.5 * (cur + prev + h * rhs(cur))

    table = []
    for j, n in enumerate(sequence):  # Aitken–Neville in h², order 2(j + 1)
        row = [midpoint(n)]
        for k in range(1, j + 1):
            row.append(row[k - 1] + (row[k - 1] - table[j - 1][k - 1]) / ((n / sequence[j - k]) ** 2 - 1))
        table.append(row)
    return table[-1][-1]


def _cvodes_options(tol):
    return {"abstol": tol, "reltol": tol, "max_num_steps": 500000,
            "linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}


class ExtremalFlow:
    """``end``, ``variational`` and ``grid`` evaluations of one PMP flow, by either integrator."""

    def __init__(self, pmp, integrator: str = "gbs", steps: int = 50, tol: float = 1e-14):
        if integrator not in INTEGRATORS:
            raise ValueError(f"indirect integrator must be one of {INTEGRATORS} (got {integrator!r})")
        self.pmp, self.kind, self.steps, self.tol = pmp, integrator, int(steps), tol
        ny = pmp.ny
        y, P = ca.SX.sym("y", ny), ca.SX.sym("P")
        q = ca.SX.sym("q")
        F = pmp.flow(y)
        l = pmp.running(y[: pmp.nx], y[pmp.nx :])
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
