"""The re-planning NLP: the rest of an athlete kick from a measured state, one structure.

Multiple shooting on N intervals of the remaining time T (a shrinking horizon: T is free, its
bounds move with the clock), piecewise-constant torques, RK4 intervals. The measured state (the
bounds of x_0) and the target (an NLP parameter) are data, so a re-plan changes data, never structure (docs/replan.md).

The remaining time is carried as a state of every stage (``T_{k+1} = T_k``) rather than as one
global variable: then every stage's variables ``z_k = (x_k, T_k, u_k)`` meet only their
neighbours' in the constraints and the Lagrangian's Hessian is block diagonal, one block per
stage, which is what lets the real-time iteration convexify it block by block (and what a
structure-exploiting QP solver needs). The torque-velocity rows at an interval's end,
``c(x_{k+1}) + a·u_k``, are affine in ``u_k``, so they do not couple the blocks either.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..integrators import rk4_step
from ..problem import Box, OptimalControlProblem

TARGET = "kick.target"


@dataclass
class Layout:
    """Where each stage's variables sit in w = (z_0, ..., z_N), z_k = (x_k, T_k, u_k), z_N = (x_N, T_N)."""

    N: int
    nx: int
    nu: int

    @property
    def stage(self) -> int:
        return self.nx + 1 + self.nu

    @property
    def nw(self) -> int:
        return self.N * self.stage + self.nx + 1

    def x(self, k: int) -> slice:
        return slice(k * self.stage, k * self.stage + self.nx)

    def T(self, k: int) -> int:
        return k * self.stage + self.nx

    def u(self, k: int) -> slice:
        start = k * self.stage + self.nx + 1
        return slice(start, start + self.nu)

    def blocks(self) -> list[slice]:
        """The Hessian's diagonal blocks: one per stage."""
        return [slice(k * self.stage, (k + 1) * self.stage) for k in range(self.N)] + \
            [slice(self.N * self.stage, self.nw)]

    def pack(self, states, controls, T: float) -> np.ndarray:
        """w from (N+1, nx) states, (N, nu) controls and the remaining time."""
        stages = np.hstack([np.asarray(states, float)[:-1], np.full((self.N, 1), T), np.asarray(controls, float)])
        return np.concatenate([stages.ravel(), np.asarray(states, float)[-1], [T]])

    def unpack(self, w):
        w = np.asarray(w, float).ravel()
        stages = w[: self.N * self.stage].reshape(self.N, self.stage)
        states = np.vstack([stages[:, : self.nx], w[self.N * self.stage: self.N * self.stage + self.nx]])
        return states, stages[:, self.nx + 1:].copy(), float(w[self.nx])

    @property
    def T_index(self) -> np.ndarray:
        return np.arange(self.N + 1) * self.stage + self.nx


def _backed_off(upper, margin: float) -> np.ndarray:
    """Finite upper bounds lowered by ``margin`` (a safety back-off for the one-step linearisation)."""
    upper = np.asarray(upper, float)
    return np.where(np.isfinite(upper), upper - margin, upper)


class ReplanNLP:
    """``min f(w, p)  s.t.  lbg ≤ g(w, p) ≤ ubg,  lbx ≤ w ≤ ubx`` with ``p`` the target.

    Rows of g, stage by stage (HPIPM's order): the gap ``x_{k+1} - F(x_k, u_k, T_k/N)`` and
    ``T_{k+1} - T_k``, the state path constraints at x_k (k ≥ 1), the mixed path constraints
    at both ends of interval k (its end as F(x_k, u_k): every row within one stage); then at x_N the
    state path constraints, the terminal set ``toe(x_N) - target`` and the terminal
    inequalities. The variable bounds hold the torque box, the state bounds
    (not at x_0: the measured state is what it is) and the remaining-time window (``bounds``).
    """

    def __init__(self, problem: OptimalControlProblem, N: int, substeps: int = 2, hessian: str = "exact",
                 jit: bool = False, period: float | None = None, margin: float = 0.0):
        if TARGET not in problem.parameters.names:
            raise ValueError(f"{problem.name} has no {TARGET} parameter: nothing to re-plan towards")
        self.problem, self.N = problem, N
        nx, nu = problem.nx, problem.nu
        self.layout = L = Layout(N, nx, nu)
        params = problem.parameters
        where, _ = params._slices[TARGET]
        target = ca.SX.sym("target", 3)
        base = ca.DM(params.values)
        pvec = ca.vertcat(base[: where.start], target, base[where.stop:])
        F = rk4_step(problem.dynamics, problem.with_parameters("running_cost"), substeps)
        mixed, state_pc = problem.mixed_path_constraints, problem.state_path_constraints

        # One stage, k < N: z = (x, T, u) and the next stage's (x, T).
        z, z1, first = ca.SX.sym("z", L.stage), ca.SX.sym("z1", nx + 1), ca.SX.sym("first")
        x, T, u = z[:nx], z[nx], z[nx + 1:]
        xf, q = F(x, u, T / N, pvec)
        rows = [(pc.function(x), pc.bounds) for pc in state_pc]  # at x_0 unbounded (data): x_0 is measured
        # The mixed (strength) rows at the interval's ends and at the end of a controller period
        # with the interval's torque held: the plant holds u_0 for one period from the measured
        # state (longer than the first interval at the very end of the kick, when T < period).
        ends = [x, xf]
        if period is not None:
            hold = first * ca.fmin(period, T) + (1 - first) * ca.fmin(period, T / N)
            ends.insert(1, F(x, u, hold, pvec)[0])
        mixed_rows = [(pc.function(xs, u), Box(pc.bounds.lower, _backed_off(pc.bounds.upper, margin)))
                      for pc in mixed for xs in ends]
        rows += mixed_rows
        g_stage = ca.vertcat(z1[:nx] - xf, z1[nx] - T, *[e for e, _ in rows])
        lo_stage = np.concatenate([np.zeros(nx + 1), *[b.lower for _, b in rows]])
        hi_stage = np.concatenate([np.zeros(nx + 1), *[b.upper for _, b in rows]])
        n_state_rows = sum(int(e.numel()) for e, _ in rows[: len(state_pc)])
        # The terminal stage: z_N = (x_N, T_N).
        zN = ca.SX.sym("zN", nx + 1)
        end = problem.with_parameters("terminal_residual")(zN[:nx], pvec)
        # Components that the state cannot move (the planar kick's e2) are dropped: a zero row.
        moved = ca.jacobian(end, zN).sparsity().row()
        self.end_components = np.array(sorted(set(moved)), int)
        end = end[self.end_components.tolist()]
        rows_N = [(pc.function(zN[:nx]), pc.bounds) for pc in state_pc]
        rows_N.append((end, Box(np.zeros(end.numel()), np.zeros(end.numel()))))
        rows_N += [(pc.function(zN[:nx]), pc.bounds) for pc in problem.terminal_constraints]
        g_N = ca.vertcat(*[e for e, _ in rows_N])
        phi = problem.with_parameters("terminal_cost")(zN[:nx], pvec)

        r, rN = int(g_stage.numel()), int(g_N.numel())
        lam, lam_N = ca.SX.sym("lam", r), ca.SX.sym("lamN", rN)
        both = ca.vertcat(z, z1)
        stage = ca.Function("stage", [z, z1, first, target, lam],
                            [q, g_stage, ca.gradient(q, z), ca.jacobian(g_stage, both),
                             ca.hessian(q + (ca.dot(lam, g_stage) if hessian == "exact" else 0), z)[0]])
        terminal = ca.Function("terminal", [zN, target, lam_N],
                               [phi, g_N, ca.gradient(phi, zN), ca.jacobian(g_N, zN),
                                ca.hessian(phi + ca.dot(lam_N, g_N), zN)[0]])
        if jit:  # the linearisation's stage functions from C (compiled once per machine: .compiled)
            from .compiled import compiled

            stage, terminal = compiled([stage, terminal], f"replan_{problem.name}")

        # The whole NLP as an MX graph over the stage function mapped on N stages.
        w, p, lam_all = ca.MX.sym("w", L.nw), ca.MX.sym("target", 3), ca.MX.sym("lam", N * r + rN)
        Z = ca.reshape(w[: N * L.stage], L.stage, N)
        Z1 = ca.horzcat(Z[: nx + 1, 1:], w[N * L.stage:])
        LAM = ca.reshape(lam_all[: N * r], r, N)
        FIRST = ca.DM([[1.0] + [0.0] * (N - 1)])
        qs, gs, dqs, Js, Hs = stage.map(N)(Z, Z1, FIRST, p, LAM)
        phiN, gN, dphi, JN, HN = terminal(w[N * L.stage:], p, lam_all[N * r:])
        f = ca.sum2(qs) + phiN
        g = ca.vertcat(ca.vec(gs), gN)
        grad = ca.vertcat(ca.vec(dqs), dphi)
        blocks = []
        for k in range(N):
            Jk = Js[:, k * (L.stage + nx + 1):(k + 1) * (L.stage + nx + 1)]
            left, right = k * L.stage, L.nw - k * L.stage - L.stage - nx - 1
            blocks.append(ca.horzcat(ca.MX(r, left), Jk, ca.MX(r, right)))
        blocks.append(ca.horzcat(ca.MX(rN, N * L.stage), JN))
        J = ca.vertcat(*blocks)
        # f and g alone (Ipopt's and the plant check's): the same stages without the multipliers.
        stage_fg = ca.Function("stage_fg", [z, z1, first, target], [q, g_stage])
        terminal_fg = ca.Function("terminal_fg", [zN, target], [phi, g_N])
        q_only, g_only = stage_fg.map(N)(Z, Z1, FIRST, p)
        phi_only, gN_only = terminal_fg(w[N * L.stage:], p)
        f_only, g_all = ca.sum2(q_only) + phi_only, ca.vertcat(ca.vec(g_only), gN_only)
        self.w, self.p, self.f, self.g = w, p, f_only, g_all
        self.lbg = np.concatenate([np.tile(lo_stage, N), *[b.lower for _, b in rows_N]])
        self.ubg = np.concatenate([np.tile(hi_stage, N), *[b.upper for _, b in rows_N]])
        self.lbg[nx + 1: nx + 1 + n_state_rows] = -np.inf  # the state constraints at the measured x_0
        self.ubg[nx + 1: nx + 1 + n_state_rows] = np.inf
        self.ng = N * r + rN
        start = N * r + sum(int(e.numel()) for e, _ in rows_N[: len(state_pc)])
        self.end_rows = slice(start, start + len(self.end_components))
        self.stage_rows = [r - nx - 1] * N + [rN]
        self.structure = {"N": N, "nx": [nx + 1] * (N + 1), "nu": [nu] * N + [0], "ng": self.stage_rows}
        self.functions = ca.Function("replan_nlp", [w, p], [f_only, g_all], ["w", "p"], ["f", "g"])
        # The stage blocks of the Hessian come out dense, side by side, for the block-wise convexification.
        self.linearisation = ca.Function("replan_linearisation", [w, p, lam_all],
                                         [ca.densify(Hs), ca.densify(HN), grad, J, g, f],
                                         ["w", "p", "lam"], ["H_stages", "H_end", "grad", "J", "g", "f"])
        self.hessian_sparsity = ca.diagcat(*[ca.Sparsity.dense(L.stage, L.stage)] * N, ca.Sparsity.dense(nx + 1, nx + 1))
        self.jacobian_sparsity = J.sparsity()
        self.exact_hessian = ca.diagcat(*[Hs[:, k * L.stage:(k + 1) * L.stage] for k in range(N)], HN)
        self.lam = lam_all
        self.toe_position = problem.outputs["toe_position"]
        self.toe_velocity = problem.outputs["toe_velocity"]
        self._box = problem.control_bounds, problem.state_bounds

    def bounds(self, x0, remaining: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: x_0 fixed at the measured ``x0`` (as acados takes it: a bound, so the QP's
        stage structure is untouched), the torque box, the state bounds from x_1 on, T within
        ``remaining``."""
        L = self.layout
        if not hasattr(self, "_bound_template"):
            ubox, xbox = self._box
            lbx, ubx = np.full(L.nw, -np.inf), np.full(L.nw, np.inf)
            for k in range(1, L.N + 1):
                lbx[L.x(k)], ubx[L.x(k)] = xbox.lower, xbox.upper
            for k in range(L.N):
                lbx[L.u(k)], ubx[L.u(k)] = ubox.lower, ubox.upper
            self._bound_template = lbx, ubx
        lbx, ubx = (b.copy() for b in self._bound_template)
        lbx[L.x(0)] = ubx[L.x(0)] = x0
        lbx[L.T_index], ubx[L.T_index] = remaining
        return lbx, ubx
