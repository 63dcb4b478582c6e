"""The real-time iteration (RTI) on :class:`~kickocp.replan.ocp.ReplanNLP`, and the full re-solve.

One SQP step per controller period, split as acados splits it (Diehl, Bock, Schlöder 2005):

* **preparation** (before the new state arrives): shift the last plan by one period, predict the
  state at the next sampling instant with the model, linearise the NLP there (Jacobian, gradient,
  the Lagrangian's Hessian at the last multipliers), convexify the Hessian stage block by stage
  block (eigenvalues clipped below at ``regularisation``) and form the QP's constant parts;
* **feedback** (when the state and the target arrive): only the QP's bounds move (x_0 is a
  bound, the target enters the terminal row ``toe(x_N) - target`` affinely, so both updates are
  exact), then one structure-exploiting QP solve (HPIPM, Riccati-based, on the stage layout) and
  the full step ``w + Δw``, the QP's multipliers as the next ones.

:class:`FullResolve` is the baseline: Ipopt to convergence on the same NLP every period, warm
started from the shifted plan and its multipliers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..integrators import rk4_step
from ..nlp import Buffered
from .ocp import ReplanNLP


@dataclass
class Plan:
    """One plan: its start time on the clock, the remaining time, nodes and interval torques."""

    t0: float
    T: float
    states: np.ndarray  # (N+1, nx)
    controls: np.ndarray  # (N, nu)

    def times(self) -> np.ndarray:
        return self.t0 + np.linspace(0.0, self.T, len(self.states))


def shifted(nlp: ReplanNLP, w: np.ndarray, dt: float, lower: float) -> np.ndarray:
    """The plan ``w`` as seen ``dt`` later: the same motion on the grid of the remaining
    ``T - dt`` (states interpolated, each new interval's torque the old plan's at its start)."""
    L = nlp.layout
    states, controls, T = L.unpack(w)
    T_new = max(T - dt, lower)
    old = np.linspace(0.0, T, L.N + 1)
    new = np.minimum(dt + np.linspace(0.0, T_new, L.N + 1), T)
    index = np.clip(np.searchsorted(old, new, side="right") - 1, 0, L.N - 1)
    # linear interpolation on the old grid, all columns at once (np.interp's, column by column)
    frac = ((new - old[index]) / (old[index + 1] - old[index]))[:, None]
    states_new = states[index] * (1.0 - frac) + states[index + 1] * frac
    starts = index[:-1]
    for b in nlp.problem.rotor_blocks:  # interpolated quaternions back on the unit sphere
        states_new[:, b:b + 4] /= np.linalg.norm(states_new[:, b:b + 4], axis=1, keepdims=True)
    return L.pack(states_new, controls[starts], T_new)


def clip_eigenvalues(blocks: np.ndarray, floor: float) -> np.ndarray:
    """Each symmetric block (stacked ``(n, m, m)``) with its eigenvalues raised to at least ``floor``."""
    sym = 0.5 * (blocks + np.swapaxes(blocks, 1, 2))
    values, vectors = np.linalg.eigh(sym)
    # Clipping (not reflecting) measured best: from the optimum for a target 10 cm lower, 15
    # iterations reach 4e-2 relative with a floor of 1e-8, 1.2e-1 reflected.
    return np.einsum("kij,kj,klj->kil", vectors, np.maximum(values, floor), vectors)


UNSOLVED = ("2", "3", "4")  # HPIPM: minimum step, NaN in the solution, inconsistent equalities


class ShiftedPlan:
    """What both controllers do between periods: ``self.w`` (the plan on ``self.nlp``) shifted by
    the period, its x_0 the model's prediction (``self.predict``) under the torque applied."""

    def advance(self, dt: float, u_applied, lower: float):
        """After a period: the shifted plan, its x_0 the model's prediction under ``u_applied``."""
        L = self.nlp.layout
        x_pred = self.predict(self.w[L.x(0)], u_applied, dt)
        self.w = shifted(self.nlp, self.w, dt, lower)
        self.w[L.x(0)] = x_pred

    @property
    def remaining(self) -> float:
        return float(self.w[self.nlp.layout.T(0)])


class RTIController(ShiftedPlan):
    """Real-time iterations of one :class:`ReplanNLP`; the QP solver built once.

    The linearisation, the QP and the model's prediction are evaluated on preallocated buffers
    (:class:`~kickocp.nlp.Buffered`): the QP reads the Jacobian's nonzeros straight
    from the linearisation's output array, and each period's data is written in place.
    """

    def __init__(self, nlp: ReplanNLP, regularisation: float = 1e-8, qp_solver: str = "hpipm", mode: str = "robust",
                 miss_weight: float = 1e5, hpipm: dict | None = None, soften: bool = True):
        self.nlp, self.floor, self.miss_weight, self.soften = nlp, regularisation, miss_weight, soften
        opts = {"error_on_fail": False, "print_time": False}
        if qp_solver == "hpipm":
            # "robust" by default: "speed" stopped at its minimum step (status 2) on every roundhouse QP
            opts.update(nlp.structure, hpipm={"mode": mode, "iter_max": 50, **(hpipm or {})})
        elif qp_solver == "qrqp":
            opts.update(print_iter=False, print_header=False, print_info=False)
        self.qp = ca.conic("rti_qp", qp_solver, {"h": nlp.hessian_sparsity, "a": nlp.jacobian_sparsity}, opts)
        L = nlp.layout
        self.model_step = rk4_step(nlp.problem.dynamics, None, 4)
        self._model = Buffered(self.model_step)
        self._lin = Buffered(nlp.linearisation)
        self._qp = Buffered(self.qp)
        self._in = {name: self.qp.index_in(name) for name in ("h", "g", "a", "lba", "uba", "lbx", "ubx")}
        self._qp.bind_input(self._in["a"], self._lin.outputs[nlp.linearisation.index_out("J")])
        # the terminal rows' Jacobian on z_N (the softened QP's): where its nonzeros sit in J's
        rows, cols = nlp.jacobian_sparsity.get_triplet()
        rows, cols = np.asarray(rows), np.asarray(cols)
        tail = L.N * L.stage
        at = np.flatnonzero((rows >= nlp.end_rows.start) & (rows < nlp.end_rows.stop) & (cols >= tail))
        self._end_nz, self._end_rc = at, (rows[at] - nlp.end_rows.start, cols[at] - tail)
        self._end_shape = (nlp.end_rows.stop - nlp.end_rows.start, L.nw - tail)
        self.w = np.zeros(L.nw)
        self.lam = np.zeros(nlp.ng)
        self._prepared = None
        self.qp_failures, self.qp_statuses, self.softened = 0, {}, 0

    def start(self, w: np.ndarray, lam: np.ndarray | None = None):
        self.w = np.array(w, float)
        self.lam = np.zeros(self.nlp.ng) if lam is None else np.array(lam, float)
        self.qp_failures, self.qp_statuses, self.softened = 0, {}, 0

    def predict(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """The model's state ``dt`` after ``x`` under the held torque ``u`` (RK4, 4 steps)."""
        return self._model(x, u, dt)[0].copy()

    def prepare(self, target, remaining: tuple[float, float]):
        """Linearise at the current guess (its x_0 the predicted state) for the target expected."""
        nlp, L = self.nlp, self.nlp.layout
        target = np.asarray(target, float)
        Hs, HN, grad, _, g, _ = self._lin(self.w, target, self.lam)
        # Hs: the column-major nonzeros of the (stage, N stage) side-by-side blocks
        stages = clip_eigenvalues(Hs.reshape(L.N, L.stage, L.stage).transpose(0, 2, 1), self.floor)
        end = clip_eigenvalues(HN.reshape(L.nx + 1, L.nx + 1, order="F")[None], self.floor)[0]
        lbx, ubx = nlp.bounds(self.w[L.x(0)], remaining)
        self._prepared = dict(h=np.concatenate([stages.transpose(0, 2, 1).ravel(), end.T.ravel()]), g=grad.copy(),
                              lba=nlp.lbg - g, uba=nlp.ubg - g, lbx=lbx - self.w, ubx=ubx - self.w, target=target)

    def qp_data(self) -> dict:
        """The prepared QP as ``conic`` arguments (copies; x_0's step as predicted: zero)."""
        p = self._prepared
        a = ca.DM(self.nlp.jacobian_sparsity, self._lin.outputs[self.nlp.linearisation.index_out("J")].copy())
        return dict(h=ca.DM(self.nlp.hessian_sparsity, p["h"]), g=p["g"].copy(), a=a, lba=p["lba"].copy(),
                    uba=p["uba"].copy(), lbx=p["lbx"].copy(), ubx=p["ubx"].copy())

    def feedback(self, x0, target) -> np.ndarray:
        """One QP with the measured ``x0`` and the ``target``; returns the torque to apply now.

        A QP that HPIPM cannot solve (status 2, minimum step; 3, NaN; 4, inconsistent
        equalities): measured at the end of random-target kicks, when the target moved further
        in one period than the leg can follow in the time left (qpOASES on the same data:
        infeasible; the iterate had a negative remaining time). Then (``soften``) the same step
        is solved once more with the terminal set softened (:meth:`_soften`): the toe as close to the target
        as the linearised limits allow, the miss penalised by ``miss_weight`` instead. The
        roundhouse's QPs, which HPIPM often stops on a few 1e-3 from feasible, measured worse
        softened (miss 31.9 mm against 6.6 mm with the iterates used as they are): its config
        sets ``replan.soften = false``.
        """
        p, L, qp, i = self._prepared, self.nlp.layout, self._qp, self._in
        inputs = qp.inputs
        for name in ("h", "g", "lba", "uba", "lbx", "ubx"):
            inputs[i[name]][:] = p[name]
        shift = (p["target"] - np.asarray(target, float))[self.nlp.end_components]
        rows = self.nlp.end_rows
        # toe(x_N) - target: a new target moves the row's constant only.
        inputs[i["lba"]][rows] -= shift
        inputs[i["uba"]][rows] -= shift
        dx0 = np.asarray(x0, float) - self.w[L.x(0)]
        inputs[i["lbx"]][L.x(0)] = dx0
        inputs[i["ubx"]][L.x(0)] = dx0
        qp()
        stats = qp.stats()
        status = str(stats.get("return_status", "unknown"))
        if self.soften and not stats["success"] and status in UNSOLVED:
            self.softened += 1
            self._soften(inputs[i["h"]], inputs[i["g"]], inputs[i["lba"]], inputs[i["uba"]], inputs[i["a"]])
            qp()
            stats = qp.stats()
            status = str(stats.get("return_status", "unknown"))
        if not stats["success"]:
            self.qp_failures += 1
            self.qp_statuses[status] = self.qp_statuses.get(status, 0) + 1
        dw = qp.outputs[self.qp.index_out("x")]
        if np.all(np.isfinite(dw)):
            self.w = self.w + dw
            self.lam = qp.outputs[self.qp.index_out("lam_a")].copy()
        else:  # keep the last plan, from the measured state: the torque stays feasible for the box
            self.w[L.x(0)] = x0
        return self.w[L.u(0)].copy()

    def _soften(self, h: np.ndarray, grad: np.ndarray, lba: np.ndarray, uba: np.ndarray, a: np.ndarray):
        """In place: the terminal rows ``r + J_e dz_N = 0`` freed and ``W |r + J_e dz_N|²`` added
        to the cost (Gauss–Newton: ``2W J_eᵀJ_e`` to the terminal block, ``2W J_eᵀ r`` to the
        gradient); ``h`` and ``a`` are the QP's Hessian and Jacobian nonzeros."""
        rows, W = self.nlp.end_rows, self.miss_weight
        J_end = np.zeros(self._end_shape)
        J_end[self._end_rc] = a[self._end_nz]
        residual = -lba[rows]  # the rows' constant, the new target in it
        lba[rows], uba[rows] = -np.inf, np.inf
        n = self._end_shape[1]
        h[-n * n:] += (2 * W * J_end.T @ J_end).T.ravel()
        grad[-n:] += 2 * W * J_end.T @ residual

    def _softened(self, qp: dict) -> dict:
        """:meth:`_soften` on a copy of the ``conic`` arguments ``qp`` (:meth:`qp_data`'s form)."""
        soft = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in qp.items()}
        h = np.asarray(qp["h"].nonzeros())
        self._soften(h, soft["g"], soft["lba"], soft["uba"], np.asarray(qp["a"].nonzeros()))
        soft["h"] = ca.DM(self.nlp.hessian_sparsity, h)
        return soft

    def step(self, x0, target, remaining) -> np.ndarray:
        """Preparation and feedback in one call (for the tests: one SQP step from the guess)."""
        self.w[self.nlp.layout.x(0)] = x0
        self.prepare(target, remaining)
        return self.feedback(x0, target)


class FullResolve(ShiftedPlan):
    """Ipopt to convergence on the same NLP each period, warm-started (the baseline)."""

    def __init__(self, nlp: ReplanNLP, tol: float = 1e-8, max_iter: int = 200, ipopt: dict | None = None):
        self.nlp = nlp
        options = {"print_level": 0, "sb": "yes", "tol": tol, "max_iter": max_iter, "bound_relax_factor": 0.0,
                   "warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-8,
                   "warm_start_mult_bound_push": 1e-8, "warm_start_slack_bound_push": 1e-8,
                   **(ipopt or {})}
        self.solver = ca.nlpsol("replan_ipopt", "ipopt", {"x": nlp.w, "p": nlp.p, "f": nlp.f, "g": nlp.g},
                                {"ipopt": options, "print_time": False, "error_on_fail": False, "expand": True})
        self.w = np.zeros(nlp.layout.nw)
        self.lam, self.lam_x = np.zeros(nlp.ng), np.zeros(nlp.layout.nw)
        self.model_step = rk4_step(nlp.problem.dynamics, None, 4)
        self.failures = 0
        self.iterations: list[int] = []

    def start(self, w, lam=None, lam_x=None):
        self.w = np.array(w, float)
        self.lam = np.zeros(self.nlp.ng) if lam is None else np.array(lam, float)
        self.lam_x = np.zeros(self.nlp.layout.nw) if lam_x is None else np.array(lam_x, float)
        self.failures, self.iterations = 0, []

    def solve(self, x0, target, remaining) -> dict:
        lbx, ubx = self.nlp.bounds(x0, remaining)
        w = np.clip(self.w, lbx, ubx)
        out = self.solver(x0=w, p=np.asarray(target, float), lbx=lbx, ubx=ubx, lbg=self.nlp.lbg, ubg=self.nlp.ubg,
                          lam_g0=self.lam, lam_x0=self.lam_x)
        stats = self.solver.stats()
        self.iterations.append(int(stats.get("iter_count", 0)))
        if not stats["success"]:
            self.failures += 1
        w_new = np.asarray(out["x"]).ravel()
        if np.all(np.isfinite(w_new)):
            self.w = w_new
            self.lam, self.lam_x = np.asarray(out["lam_g"]).ravel(), np.asarray(out["lam_x"]).ravel()
        return {"success": bool(stats["success"]), "status": stats["return_status"]}

    def predict(self, x, u, dt) -> np.ndarray:
        return np.asarray(self.model_step(x, u, dt, ca.DM())[0]).ravel()

    def feedback(self, x0, target, remaining) -> np.ndarray:
        self.solve(x0, target, remaining)
        return self.w[self.nlp.layout.u(0)].copy()


def timed(fn, *args):
    start = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - start
