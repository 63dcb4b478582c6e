"""Steppers: integrators that advance a simulation over a segment of equal steps.

Every stepper integrates ``ż = rhs(z, t, p)`` (a CasADi Function; ``p`` holds whatever the
right-hand side needs besides ``z`` and ``t``, e.g. the coefficients of a torque input) over a
*segment*: ``n`` equal steps of length ``dt`` from ``t0``, returning all ``n + 1`` states.
A stepper declares its ``order`` (``None`` for CVODES, whose accuracy is set by its tolerance).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from functools import lru_cache

import casadi as ca
import numpy as np

from ._base import Integrator, SteppingError

# Steps per CasADi call: one mapaccum call replaces CHUNK Python round trips.
CHUNK = 500


class Stepper(Integrator, ABC):
    uses = frozenset({"simulate"})

    def __init__(self, rhs: ca.Function):
        self.rhs = rhs
        self.nz, self.np = rhs.size1_in(0), rhs.size1_in(2)

    @abstractmethod
    def segment(self, z0, t0: float, dt: float, n: int, p) -> np.ndarray:
        """States at ``t0 + k dt``, ``k = 0..n``, as an ``(n + 1, nz)`` array."""


class OneStepMethod(Stepper):
    """A method given by one step ``z_{k+1} = Φ(z_k, t_k, dt, p)``, run CHUNK steps per call.

    ``step_expression`` also returns the residual of whatever equations the step solves (zero
    for an explicit method). A chunk with a step whose residual exceeds ``residual_tol`` is
    taken again with the next, costlier setting in ``efforts`` (Newton iterations for an
    implicit method); when the last one fails too, the step has failed.
    """

    residual_tol = math.inf
    efforts: tuple = (None,)

    @abstractmethod
    def step_expression(self, z, t, dt, p, effort):
        """Symbolic ``(Φ(z, t, dt, p), residual)``."""

    def __init__(self, rhs: ca.Function):
        super().__init__(rhs)
        self._step = lru_cache(maxsize=None)(self._build_step)
        self._chunk = lru_cache(maxsize=8)(lambda effort, m: self._step(effort).mapaccum(m))

    def _build_step(self, effort) -> ca.Function:
        z, t, dt, p = ca.MX.sym("z", self.nz), ca.MX.sym("t"), ca.MX.sym("dt"), ca.MX.sym("p", self.np)
        return ca.Function(f"{self.name}_step", [z, t, dt, p], list(self.step_expression(z, t, dt, p, effort)),
                           ["z", "t", "dt", "p"], ["zf", "residual"])

    def steps(self, z0, times, dts, ps) -> np.ndarray | None:
        """The states after each of the steps from ``z0`` that start at ``times`` with lengths
        ``dts`` and parameters ``ps`` (one column each), all in one call at the first effort:
        step for step the states :meth:`segment` computes over the same steps (the same
        function on the same inputs), without a round trip per segment. None when a step's
        residual is not below ``residual_tol``: :meth:`segment` then retries its chunk with
        more effort, which this batch cannot reproduce."""
        times = np.asarray(times, float).reshape(1, -1)
        try:
            out, residual = self._chunk(self.efforts[0], times.shape[1])(
                np.asarray(z0, float), times, np.asarray(dts, float).reshape(1, -1), np.asarray(ps, float))
        except RuntimeError:  # e.g. an exactly singular Newton matrix: segment() retries with more effort
            return None
        out, residual = np.asarray(out).T, np.asarray(residual).ravel()
        if not (np.all(np.isfinite(out)) and np.all(np.isfinite(residual)) and np.all(residual <= self.residual_tol)):
            return None
        return out

    def segment(self, z0, t0, dt, n, p):
        states = np.asarray(z0, float).reshape(1, -1)
        p = np.asarray(p, float).ravel()
        while len(states) <= n:
            times = t0 + dt * np.arange(len(states) - 1, min(n, len(states) - 1 + CHUNK))
            for effort in self.efforts:
                try:
                    out, residual = self._chunk(effort, len(times))(states[-1], times, dt, p)
                except RuntimeError as exc:  # e.g. an exactly singular Newton matrix
                    if effort != self.efforts[-1]:
                        continue
                    raise SteppingError(f"{self.name} step failed after t = {times[0]:.6g} "
                                        f"({str(exc).splitlines()[-1].strip()}): try a smaller step", states) from None
                out, residual = np.asarray(out).T, np.asarray(residual).ravel()
                finite = np.all(np.isfinite(out), axis=1) & np.isfinite(residual)
                bad = np.flatnonzero(~(finite & (residual <= self.residual_tol)))
                if not bad.size:
                    break
            else:
                k = bad[0]
                why = f"equation residual {residual[k]:.1e} > {self.residual_tol:.0e}" if finite[k] else "not finite"
                raise SteppingError(f"{self.name} step failed at t = {times[k]:.6g} ({why}): try a smaller step",
                                    np.vstack([states, out[:k]]))
            states = np.vstack([states, out])
        return states
