"""Time steppers for forward simulation: RK4, Gauss–Legendre collocation, and CVODES.

Every stepper integrates ``ż = rhs(z, t, p)`` (a CasADi Function; ``p`` holds whatever the
right-hand side needs besides ``z`` and ``t``, e.g. the coefficients of a torque input) over a
*segment*: ``n`` equal steps of length ``dt`` from ``t0``, returning all ``n + 1`` states.
A stepper declares its ``order`` (``None`` for CVODES, whose accuracy is set by its tolerance).

Why Gauss–Legendre: an s-stage Gauss method has order 2s, is symplectic on canonical
coordinates (the planar kick's angles and their momenta) and preserves every quadratic
invariant of the flow exactly, so on ambient unit quaternions with ``q̇ = ½ q ⊗ (0, ω)`` the
norm ``|q|²`` is kept to rounding with no projection. Its stage equations are solved by Newton
to a residual at rounding level: a loose solve would break both properties at the size of the
solver tolerance.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from functools import lru_cache

import casadi as ca
import numpy as np

# Steps per CasADi call: one mapaccum call replaces CHUNK Python round trips.
CHUNK = 500


class SteppingError(RuntimeError):
    """A step could not be taken; ``states`` holds the trajectory up to the failure."""

    def __init__(self, message: str, states: np.ndarray):
        super().__init__(message)
        self.states = states


class Stepper(ABC):
    name: str
    order: int | None

    def __init__(self, rhs: ca.Function):
        self.rhs = rhs
        self.nz, self.np = rhs.size1_in(0), rhs.size1_in(2)

    @abstractmethod
    def segment(self, z0, t0: float, dt: float, n: int, p) -> np.ndarray:
        """States at ``t0 + k dt``, ``k = 0..n``, as an ``(n + 1, nz)`` array."""

    def describe(self) -> str:
        return self.name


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


class RK4(OneStepMethod):
    """The classic explicit Runge–Kutta method: order 4, neither symplectic nor norm-keeping."""

    name = "rk4"
    order = 4

    def step_expression(self, z, t, dt, p, effort=None):
        f = self.rhs
        k1 = f(z, t, p)
        k2 = f(z + dt / 2 * k1, t + dt / 2, p)
        k3 = f(z + dt / 2 * k2, t + dt / 2, p)
        k4 = f(z + dt * k3, t + dt, p)
        return z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), ca.MX(0)


def gauss_legendre_tableau(stages: int):
    """Butcher tableau ``(A, b, c)`` of the s-stage Gauss method, in closed form for s = 1..3."""
    if stages == 1:
        return np.array([[0.5]]), np.array([1.0]), np.array([0.5])
    if stages == 2:
        r = math.sqrt(3) / 6
        return np.array([[0.25, 0.25 - r], [0.25 + r, 0.25]]), np.array([0.5, 0.5]), np.array([0.5 - r, 0.5 + r])
    if stages == 3:
        r = math.sqrt(15)
        A = np.array([[5 / 36, 2 / 9 - r / 15, 5 / 36 - r / 30],
                      [5 / 36 + r / 24, 2 / 9, 5 / 36 - r / 24],
                      [5 / 36 + r / 30, 2 / 9 + r / 15, 5 / 36]])
        return A, np.array([5 / 18, 4 / 9, 5 / 18]), np.array([0.5 - r / 10, 0.5, 0.5 + r / 10])
    raise ValueError(f"Gauss–Legendre tableaux are given for 1 to 3 stages (got {stages})")


class GaussLegendre(OneStepMethod):
    """s-stage Gauss–Legendre collocation (order 2s), stage equations solved by Newton.

    The unknowns are the stage increments ``Z_i = dt Σ_j a_ij f(z + Z_j)`` rather than the stage
    slopes, which keeps them O(dt) and their rounding error small; the update is
    ``z + Σ_i d_i Z_i`` with ``dᵀ = bᵀ A⁻¹``, exact for the collocation polynomial. Newton is the
    simplified one of Hairer & Wanner (*Solving ODEs II*, IV.8): the Jacobian of ``f`` once per
    step, at the step's midpoint time, so an iteration costs s evaluations of ``f`` and one LU
    of the ``s·nz`` system, against s Jacobians of ``f`` for full Newton (ten times the cost of
    ``f`` for the spatial leg). It contracts by O(dt²) per iteration from an O(dt²) guess, so a
    fixed number of iterations reaches rounding level at sensible steps; every step reports its
    final residual; a chunk of steps that leaves one above ``residual_tol`` is redone with more
    iterations (``efforts``), and fails loudly if the most still do not get there.
    """

    stages: int
    efforts = (4, 8, 16)  # 4 reach rounding level at dt = 0.01 on both legs
    residual_tol = 1e-13

    def __init__(self, rhs: ca.Function):
        self.A, self.b, self.c = gauss_legendre_tableau(self.stages)
        self.d = np.linalg.solve(self.A.T, self.b)
        super().__init__(rhs)

    def step_expression(self, z, t, dt, p, effort):
        s, nz, A = self.stages, self.nz, ca.DM(self.A)
        zs, ts, ps = ca.SX.sym("z", nz), ca.SX.sym("t"), ca.SX.sym("p", self.np)
        jac = ca.Function("rhs_jacobian", [zs, ts, ps], [ca.jacobian(self.rhs(zs, ts, ps), zs)])
        # d(residual_i)/d(Z_j) = δ_ij I - dt a_ij J, J frozen at the step's start state.
        newton_matrix = ca.DM.eye(s * nz) - dt * ca.kron(A, jac(z, t + dt / 2, p))

        def residual(Z):
            slopes = ca.horzcat(*[self.rhs(z + Z[:, j], t + self.c[j] * dt, p) for j in range(s)])
            return Z - dt * ca.mtimes(slopes, A.T)

        Z = ca.mtimes(dt * self.rhs(z, t, p), ca.DM(self.c).T)  # explicit Euler to each stage time
        for _ in range(effort):
            Z = Z - ca.reshape(ca.solve(newton_matrix, ca.vec(residual(Z)), "lapacklu"), nz, s)
        return z + ca.mtimes(Z, ca.DM(self.d)), ca.norm_inf(residual(Z))

    def describe(self):
        return f"Gauss–Legendre collocation, {self.stages} stage{'s' if self.stages > 1 else ''} (order {self.order})"


class ImplicitMidpoint(GaussLegendre):
    name, stages, order = "midpoint", 1, 2


class Gauss4(GaussLegendre):
    name, stages, order = "gauss4", 2, 4


class Gauss6(GaussLegendre):
    name, stages, order = "gauss6", 3, 6


class CVODES(Stepper):
    """CasADi's CVODES (BDF, variable step and order) at tight tolerance: the reference."""

    name = "cvodes"
    order = None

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


STEPPERS = {cls.name: cls for cls in (RK4, ImplicitMidpoint, Gauss4, Gauss6, CVODES)}


def make_stepper(name: str, rhs: ca.Function, tol: float = 1e-12) -> Stepper:
    """The stepper called ``name``; ``tol`` is CVODES's tolerance (and unused by the others)."""
    try:
        cls = STEPPERS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r} (known: {', '.join(STEPPERS)})") from None
    return cls(rhs, tol) if cls is CVODES else cls(rhs)
