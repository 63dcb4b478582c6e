"""Gauss–Legendre collocation (implicit midpoint, Gauss 4 and 6) for simulation.

Why Gauss–Legendre: an s-stage Gauss method has order 2s, is symplectic on canonical
coordinates (the planar kick's angles and their momenta) and preserves every quadratic
invariant of the flow exactly, so on ambient unit quaternions with ``q̇ = ½ q ⊗ (0, ω)`` the
norm ``|q|²`` is kept to rounding with no projection. Its stage equations are solved by Newton
to a residual at rounding level: a loose solve would break both properties at the size of the
solver tolerance.
"""

from __future__ import annotations

import math
from functools import cached_property

import casadi as ca
import numpy as np

from ._steppers import OneStepMethod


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
    preserves_group = True  # |q|² is a quadratic invariant of q̇ = ½ q ⊗ (0, ω)
    efforts = (4, 8, 16)  # 4 reach rounding level at dt = 0.01 on both legs
    residual_tol = 1e-13

    def __init__(self, rhs: ca.Function):
        self.A, self.b, self.c = gauss_legendre_tableau(self.stages)
        self.d = np.linalg.solve(self.A.T, self.b)
        super().__init__(rhs)

    def step_expression(self, z, t, dt, p, effort):
        setup, residual, update = self._stage_functions
        newton_matrix, Z = setup(z, t, dt, p)
        for _ in range(effort):
            Z = Z - ca.reshape(ca.solve(newton_matrix, ca.vec(residual(z, Z, t, dt, p)), "lapacklu"), self.nz, self.stages)
        return update(z, Z, t, dt, p)

    @cached_property
    def _stage_functions(self) -> tuple[ca.Function, ca.Function, ca.Function]:
        """The step's arithmetic as three SX functions, around the LU solves (which SX has not):
        ``setup`` the Newton matrix and the first guess, ``residual`` the stage equations,
        ``update`` the new state and the final residual. The same operations as writing the step
        in MX throughout (bitwise the same states), with a graph a few times cheaper to build."""
        s, nz, A = self.stages, self.nz, ca.DM(self.A)
        z, t, dt, p = ca.SX.sym("z", nz), ca.SX.sym("t"), ca.SX.sym("dt"), ca.SX.sym("p", self.np)
        Z = ca.SX.sym("Z", nz, s)
        jacobian = ca.jacobian(self.rhs(z, t + dt / 2, p), z)
        # d(residual_i)/d(Z_j) = δ_ij I - dt a_ij J, J frozen at the step's start state.
        newton_matrix = ca.DM.eye(s * nz) - dt * ca.kron(A, jacobian)
        first = ca.mtimes(dt * self.rhs(z, t, p), ca.DM(self.c).T)  # explicit Euler to each stage time
        slopes = ca.horzcat(*[self.rhs(z + Z[:, j], t + self.c[j] * dt, p) for j in range(s)])
        residual = Z - dt * ca.mtimes(slopes, A.T)
        return (ca.Function("gauss_setup", [z, t, dt, p], [newton_matrix, first]),
                ca.Function("gauss_residual", [z, Z, t, dt, p], [residual]),
                ca.Function("gauss_update", [z, Z, t, dt, p], [z + ca.mtimes(Z, ca.DM(self.d)), ca.norm_inf(residual)]))

    def describe(self):
        return f"Gauss–Legendre collocation, {self.stages} stage{'s' if self.stages > 1 else ''} (order {self.order})"


class ImplicitMidpoint(GaussLegendre):
    name, stages, order = "midpoint", 1, 2


class Gauss4(GaussLegendre):
    name, stages, order = "gauss4", 2, 4


class Gauss6(GaussLegendre):
    name, stages, order = "gauss6", 3, 6
