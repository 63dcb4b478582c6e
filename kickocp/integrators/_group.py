"""Group-preserving integration: RKMK4, RK4 in exponential coordinates about a base rotor.

Why here and not with the transcriptions: keeping a unit quaternion unit is a property of how
the state is advanced (a Euclidean method run in a chart, mapped back by the exponential; or a
method that keeps the quadratic invariant |q|², :mod:`._gauss`), not of how the NLP is laid
out. A transcription only picks an integrator with ``preserves_group``; the chart below also
serves group collocation (:class:`kickocp.transcriptions.LieCollocation`), which shares its
local coordinates.

On an interval the rotor is ``q(t) = q_k ⊗ exp(ξ(t))`` with ``ξ(t_k) = 0``, and ``ξ`` obeys
``ξ̇ = dexp⁻¹_ξ(ω)``, ``ω = 2 vec(q̄ ⊗ q̇) / |q|²`` the body angular velocity read off the
problem's own dynamics; the other state components are integrated as they are. ``dexp⁻¹`` is not
written by hand: ``M(ξ) = 2 vec(exp(ξ)‾ ⊗ ∂exp/∂ξ)`` (the body velocity of ``exp(ξ(t))`` per unit
``ξ̇``) is an AD Jacobian and ``ξ̇ = M(ξ)⁻¹ ω``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import lie
from ._base import Integrator
from ._runge_kutta import rk4_step


class RotorChart:
    """Split of a state into rotor blocks and the rest, and the local coordinates about a base.

    ``problem`` gives ``nx``, ``nu``, ``rotor_blocks`` (first index of each unit quaternion),
    ``dynamics``, ``parameters`` and ``with_parameters("running_cost")`` (an
    :class:`kickocp.problem.OptimalControlProblem` does).
    """

    def __init__(self, problem):
        self.nx, self.nu = problem.nx, problem.nu
        self.blocks = tuple(problem.rotor_blocks)
        rotor = [i for b in self.blocks for i in range(b, b + 4)]
        self.rotor_index = rotor
        self.other_index = [i for i in range(self.nx) if i not in rotor]
        self.nb = len(self.blocks)
        self.nz = 3 * self.nb + len(self.other_index)  # local state: (ξ per block, rest)
        self._build(problem)

    def _state_of(self, base, z):
        """Full state from the stacked base rotors and local coordinates ``z = (ξ..., y)``."""
        parts = [None] * self.nx
        for j, b in enumerate(self.blocks):
            q = lie.qmul(base[4 * j : 4 * j + 4], lie.exp(z[3 * j : 3 * j + 3]))
            for i in range(4):
                parts[b + i] = q[i]
        for k, i in enumerate(self.other_index):
            parts[i] = z[3 * self.nb + k]
        return ca.vertcat(*parts)

    def _build(self, problem):
        base, z, u = ca.SX.sym("base", 4 * self.nb), ca.SX.sym("z", self.nz), ca.SX.sym("u", self.nu)
        x = self._state_of(base, z)
        xdot = problem.dynamics(x, u)
        rates = []
        for j, b in enumerate(self.blocks):
            q, qdot, xi = x[b : b + 4], xdot[b : b + 4], z[3 * j : 3 * j + 3]
            omega = 2 * lie.qmul(lie.qconj(q), qdot)[1:4] / ca.dot(q, q)
            E = lie.exp(xi)
            J = ca.jacobian(E, xi)
            M = ca.horzcat(*[2 * lie.qmul(lie.qconj(E), J[:, c])[1:4] for c in range(3)])
            rates.append(ca.solve(M, omega))
        rates.append(xdot[self.other_index])
        # The base rotors ride along as extra "controls" so rk4_step can be reused unchanged.
        ue = ca.vertcat(u, base)
        self.local_dynamics = ca.Function("local_dynamics", [z, ue], [ca.vertcat(*rates)], ["x", "u"], ["xdot"])
        p = ca.SX.sym("p", problem.parameters.size)
        self.local_cost = ca.Function("local_cost", [z, ue, p], [problem.with_parameters("running_cost")(x, u, p)],
                                      ["x", "u", "p"], ["l"])
        self.state_of = ca.Function("state_of", [base, z], [x], ["base", "z"], ["x"])
        xs = ca.SX.sym("x", self.nx)
        self.base_of = ca.Function("base_of", [xs], [xs[self.rotor_index]])
        self.start_of = ca.Function("start_of", [xs], [ca.vertcat(ca.DM.zeros(3 * self.nb), xs[self.other_index])])

    # --- numeric helpers for guesses and diagnostics -----------------------------------------
    def normalized(self, states: np.ndarray) -> np.ndarray:
        """Guess states with each rotor block scaled to unit norm (guesses only, never iterates)."""
        out = np.array(states, float)
        for b in self.blocks:
            out[:, b : b + 4] /= np.linalg.norm(out[:, b : b + 4], axis=1, keepdims=True)
        return out

    def local(self, base_state: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Local coordinates of ``states`` (rows) about the rotors of ``base_state`` (one state, or
        one per row): ``lie.log`` of ``qconj(base) ⊗ q`` for every row at once, in numpy, the same
        operations in the same order, bit for bit (a transcription's guess, at every point: row by
        row in CasADi it was 1.5 s of a roundhouse transcription at N = 640, most of the 24 that
        the strength sensitivities build)."""
        states = np.atleast_2d(np.asarray(states, float))
        base = np.broadcast_to(np.asarray(base_state, float), states.shape)
        out = np.zeros((len(states), self.nz))
        for j, b in enumerate(self.blocks):
            conj = base[:, b : b + 4] * np.array([1.0, -1.0, -1.0, -1.0])
            out[:, 3 * j : 3 * j + 3] = _log_rows(_qmul_rows(conj, states[:, b : b + 4]))
        out[:, 3 * self.nb :] = states[:, self.other_index]
        return out

    def unit_norm_error(self, states: np.ndarray) -> float:
        if not self.nb or not len(states):
            return 0.0
        return float(max(np.max(np.abs(np.linalg.norm(states[:, b : b + 4], axis=1) - 1)) for b in self.blocks))


def _qmul_rows(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """:func:`kickocp.lie.qmul` of each row of ``p`` and the same row of ``q``."""
    pw, p1, p2, p3 = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    qw, q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    dot = p1 * q1 + p2 * q2 + p3 * q3
    cross = (p2 * q3 - p3 * q2, p3 * q1 - p1 * q3, p1 * q2 - p2 * q1)
    vector = [pw * qi + qw * pi + ci for qi, pi, ci in zip((q1, q2, q3), (p1, p2, p3), cross)]
    return np.column_stack([pw * qw - dot, *vector])


def _log_rows(q: np.ndarray) -> np.ndarray:
    """:func:`kickocp.lie.log` of each row of ``q``."""
    sign = np.where(q[:, 0] < 0, -1.0, 1.0)
    qw, qv = sign * q[:, 0], sign[:, None] * q[:, 1:4]
    s_sq = qv[:, 0] * qv[:, 0] + qv[:, 1] * qv[:, 1] + qv[:, 2] * qv[:, 2]
    small = s_sq < lie._SMALL_ANGLE_SQ
    s = np.sqrt(np.where(small, 1.0, s_sq))
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(small, 2 / qw * (1 - s_sq / (3 * qw**2)), 2 * np.arctan2(s, qw) / s)
    return factor[:, None] * qv


class RKMK4(Integrator):
    """RK4 on (ξ, rest) from ξ = 0, then ``q_k ⊗ exp(ξ)``: order 4, unit rotors to rounding."""

    name = "rkmk4"
    order = 4
    preserves_group = True
    uses = frozenset({"interval"})

    @staticmethod
    def interval(chart: RotorChart, substeps: int = 1) -> ca.Function:
        """``(x_k, u_k, h, p) -> (x_{k+1}, cost)`` with ``substeps`` RK4 steps in the chart."""
        step = rk4_step(chart.local_dynamics, chart.local_cost, substeps)
        x0, u, hs = ca.SX.sym("x0", chart.nx), ca.SX.sym("u", chart.nu), ca.SX.sym("h")
        p = ca.SX.sym("p", chart.local_cost.size1_in(2))
        base = chart.base_of(x0)
        z_end, cost = step(chart.start_of(x0), ca.vertcat(u, base), hs, p)
        return ca.Function("rkmk4_interval", [x0, u, hs, p], [chart.state_of(base, z_end), cost],
                           ["x", "u", "h", "p"], ["xf", "q"])
