"""The torque sent, projected onto the strength envelope along the model's prediction of the hold.

The re-planning NLP keeps the strength rows at both ends of the first controller period, but the
torque actually sent is one SQP step's, on a QP that HPIPM may stop short of solving (status 1:
iteration limit, 2: minimum step): measured on the front jump, the last QP (status 2) left a
torque-velocity row at 1.0015 of its limit in the linearisation itself, so no back-off covers it.
Before a torque is sent, :class:`EnvelopeProjection` therefore predicts the state over the hold
with the model (RK4 from the state the controller has, under that torque), and clips each
component into the interval the strength rows allow at every predicted sample (the box too):
the rows are affine in the torque with one component each (``τ/T0 ± ω/ω_max ≤ 1``), so the
feasible set at a state is a box. Clipping changes the motion and so the speeds, so the clip
is repeated on the new prediction until the torque satisfies the rows at its own prediction
(each time from the planned torque, so that it is not clipped further than needed).

This is the controller's work: the plant is not clamped, and the loop's check
(``limits_honoured``) still measures the plant's states, on its own grid, against the torque
that was applied.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

SAMPLES = 16  # predicted states per hold (both ends included: 17), denser than the plant's check (1 ms)
MARGIN = 2e-4  # the clip's bound this far inside each row's limit (row units: torque over T0)
ITERATIONS = 8


class EnvelopeProjection:
    """``project(x, u, duration)`` -> the torque nearest ``u`` (per component) that keeps the strength
    rows at the model's predicted states over the hold, and whether it moved."""

    def __init__(self, problem, samples: int = SAMPLES, margin: float = MARGIN, jit: bool = False):
        from ..integrators import rk4_step

        nx, nu = problem.nx, problem.nu
        x, u, h = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h")
        self.box = problem.control_bounds
        self.margin = margin
        rows, lower, upper = [], [], []
        for pc in problem.mixed_path_constraints:
            rows.append(pc.function(x, u))
            lower.append(pc.bounds.lower)
            upper.append(pc.bounds.upper)
        self.enabled = bool(rows)
        if not self.enabled:
            return
        c = ca.vertcat(*rows)
        A = ca.jacobian(c, u)
        if ca.depends_on(A, ca.vertcat(x, u)):
            raise ValueError("the strength rows are not affine in the torque: no box to project onto")
        A = np.asarray(ca.DM(ca.Function("A", [], [A])()["o0"]))
        if np.any(np.count_nonzero(A, axis=1) > 1):
            raise ValueError("a strength row couples torque components: no box to project onto")
        self.A = A
        self.column = np.argmax(np.abs(A), axis=1)
        self.coefficient = A[np.arange(len(A)), self.column]
        self.lower, self.upper = np.concatenate(lower), np.concatenate(upper)
        # accepted at half the margin (a clip to the last prediction's bound lands just inside the
        # next): per component, half the margin in torque, by its rows' smallest coefficient
        scale = np.full(nu, np.inf)
        for j, a in zip(self.column, self.coefficient):
            if a != 0:
                scale[j] = min(scale[j], abs(a))
        self.slack = 0.5 * margin / np.where(np.isfinite(scale), scale, 1.0)
        # The rows' torque-free part c(x, 0) at the samples of one hold, predicted by RK4.
        step = rk4_step(problem.dynamics, None, 1)
        c0 = ca.Function("c0", [x], [ca.substitute(c, u, ca.DM.zeros(nu))])
        states, z = [x], x
        for _ in range(samples):
            z = step(z, u, h / samples, ca.DM())[0]
            states.append(z)
        c0_samples = c0.map(samples + 1)(ca.horzcat(*states))
        # per row, the torque-free part's extremes over the hold: all the clip needs
        extremes = [ca.vertcat(*[ca.mmax(c0_samples[i, :]) for i in range(c.numel())]),
                    ca.vertcat(*[ca.mmin(c0_samples[i, :]) for i in range(c.numel())])]
        self.predict = ca.Function("hold_extremes", [x, u, h], extremes, ["x", "u", "h"], ["c0_max", "c0_min"])
        if jit:
            from .compiled import compiled

            self.predict = compiled([self.predict], f"replan_envelope_{problem.name}_{samples}")[0]
        from ..nlp import Buffered

        self._predict = Buffered(self.predict)  # evaluated on preallocated arrays: no DM conversions

    def interval(self, c0_max: np.ndarray, c0_min: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per torque component, the interval every row allows at every predicted sample."""
        lo, hi = self.box.lower.copy(), self.box.upper.copy()
        a, m = self.coefficient, self.margin
        # lower_i + m ≤ c0 + a u ≤ upper_i - m at every sample: a > 0 bounds u above by the
        # largest c0 against the upper limit, below by the smallest against the lower; a < 0 the reverse
        top = np.where(a > 0, (self.upper - m - c0_max) / np.where(a > 0, a, 1.0),
                       (self.lower + m - c0_min) / np.where(a < 0, a, 1.0))
        bottom = np.where(a > 0, (self.lower + m - c0_min) / np.where(a > 0, a, 1.0),
                          (self.upper - m - c0_max) / np.where(a < 0, a, 1.0))
        live = a != 0
        np.minimum.at(hi, self.column[live], top[live])
        np.maximum.at(lo, self.column[live], bottom[live])
        return lo, hi

    def project(self, x, u, duration: float) -> tuple[np.ndarray, bool]:
        u = np.asarray(u, float)
        if not self.enabled:
            return u, False
        # The fixed point of u -> clip(u_planned, interval at the prediction under u): clipping
        # slows the joints it brakes, which widens the envelope again, so each clip starts from
        # the planned torque (not the last clip: that would over-brake). The step's sensitivity
        # is small (a 40 N m change moves a speed by ~0.2 rad/s over 5 ms), so a few iterations do.
        current, feasible = u, None
        for _ in range(ITERATIONS):
            c0_max, c0_min = (v.copy() for v in self._predict(x, current, duration))
            lo, hi = self.interval(c0_max, c0_min)
            inside = np.all(current <= hi + self.slack) and np.all(current >= lo - self.slack)
            # an envelope closed at a sample (lo > hi: no torque allowed): its middle
            clipped = np.where(lo <= hi, np.clip(u, lo, hi), 0.5 * (lo + hi))
            if inside:
                feasible = current
                if np.all(np.abs(clipped - current) <= self.slack):
                    break
            current = clipped
        sent = current if feasible is None else feasible
        return sent, bool(np.any(sent != u))
