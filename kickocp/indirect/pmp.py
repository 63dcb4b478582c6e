"""Pontryagin's minimum principle for an :class:`~kickocp.problem.OptimalControlProblem`, by AD.

Minimum form (docs/model.md §4's p0 = -1 form with ``p = -λ``): the control Hamiltonian is

    𝓗(x, λ, u) = l(x, u) + ⟨λ, f(x, u)⟩,

the optimal control minimises it (∂𝓗/∂u = 0), the costate obeys ``λ̇ = -∂𝓗/∂x``, and with
the free final time ``𝓗 ≡ 0``. At t1, with the terminal set ``h(x) = 0`` and terminal cost ``φ``,
``λ(t1) = ∂φ/∂x + (∂h/∂x)ᵀ ν`` for some multipliers ν: only the components of ``λ(t1) - ∂φ/∂x``
along the free directions of the terminal set (the null space of ∂h/∂x) are conditions.

The costate lives in the dual of the state's tangent space. :class:`EuclideanStates` is that
space for states that are plain coordinates (the planar kick on the torus, where the angles are
coordinates of an abelian group and the right-trivialized derivative is the partial derivative).
A state with unit-quaternion blocks (the roundhouse kick) uses :class:`.group.RotorStates`
(right-trivialized costates with the coadjoint term). Everything below uses only the space's
methods, so both plug into the same shooting code.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..schema import ConfigError
from ..problem import OptimalControlProblem
from .group import RotorStates


class PMPRefused(ConfigError):
    """The problem is outside what the indirect method handles; the message is one line.

    A :class:`ConfigError` (so a ``ValueError``): the config asks for a method that does not
    apply to its problem, which the CLI reports as bad input (exit 2)."""


class EuclideanStates:
    """States that are coordinates: costates of the same size, gradients are partial derivatives."""

    def __init__(self, nx: int):
        self.nx = nx

    @property
    def costate_size(self) -> int:
        return self.nx

    def pairing(self, x, lam, xdot):
        """⟨λ, ẋ⟩: the costate paired with the state's rate."""
        return ca.dot(lam, xdot)

    def gradient(self, expr, x):
        """The (co)gradient of a scalar function of the state, in costate coordinates."""
        return ca.gradient(expr, x)

    def jacobian(self, expr, x):
        """Rows: gradients (in costate coordinates) of each component of ``expr``."""
        return ca.jacobian(expr, x)

    def costate_rate(self, hamiltonian, x, lam, xdot):
        """λ̇ = -∂𝓗/∂x."""
        return -ca.gradient(hamiltonian, x)

    def costate_names(self, state_names) -> list[str]:
        return list(state_names)

    def from_ambient(self, x, lam_ambient) -> np.ndarray:
        """The direct method's (Euclidean) costate estimate is already in these coordinates."""
        return np.asarray(lam_ambient, float).ravel()

    def unit_norm_error(self, states) -> float:
        return 0.0

    def continuity(self, x_end, lam_end, x_start, lam_start):
        """Mismatch at a multiple-shooting node (as many components as ``y = (x, λ)``)."""
        return ca.vertcat(x_end - x_start, lam_end - lam_start)

    def project(self, x) -> np.ndarray:
        return np.asarray(x, float).ravel()


def state_space_for(problem: OptimalControlProblem):
    """The costate space of a problem: right-trivialized on its rotor blocks (:mod:`.group`)."""
    if problem.rotor_blocks:
        return RotorStates(problem.nx, problem.rotor_blocks)
    # A unit-quaternion block must be declared (``rotor_blocks``); undeclared, it would be
    # treated as four coordinates and the costate would have the wrong size.
    if any("quaternion" in n or n.endswith(("_qw", "_qx", "_qy", "_qz")) for n in problem.state_names):
        raise PMPRefused(f"indirect method: {problem.name} has quaternion-named states but no rotor_blocks")
    return EuclideanStates(problem.nx)


@dataclass
class PMPSystem:
    """The extremal flow and boundary functions of one problem, as CasADi Functions.

    ``flow(y) -> ydot`` with ``y = (x, λ)``; ``control(x, λ) -> u*``;
    ``hamiltonian(x, λ) -> 𝓗(x, λ, u*)``; ``running(x, λ) -> l(x, u*)``.
    """

    problem: OptimalControlProblem
    space: EuclideanStates | RotorStates
    flow: ca.Function
    control: ca.Function
    hamiltonian: ca.Function
    running: ca.Function

    @property
    def nx(self) -> int:
        return self.problem.nx

    @property
    def nl(self) -> int:
        return self.space.costate_size

    @property
    def ny(self) -> int:
        return self.nx + self.nl

    def initial_state(self) -> np.ndarray:
        """The unique point of the initial set (the indirect method needs a fixed start)."""
        return initial_point(self.problem)

    def terminal_conditions(self, null_basis: np.ndarray) -> ca.Function:
        """``(x1, λ1) -> (h(x1), Nᵀ P (λ1 - ∂φ/∂x), 𝓗(x1, λ1))``: n + 1 conditions.

        ``P`` projects onto the null space of ∂h/∂x (eliminating ν by least squares); ``N`` is a
        fixed basis of that null space (from the warm start), which makes the system square and
        is equivalent to ``P(λ1 - ∂φ/∂x) = 0`` as long as ``N`` is not orthogonal to the true
        null space.
        """
        x, lam = ca.SX.sym("x", self.nx), ca.SX.sym("lam", self.nl)
        p = self.problem
        h = p.terminal.residual(x)
        gap = lam - self.space.gradient(p.terminal_cost(x), x)
        if p.terminal.size:
            A = self.space.jacobian(h, x)
            gap = gap - ca.mtimes(A.T, ca.solve(ca.mtimes(A, A.T), ca.mtimes(A, gap)))
        N = ca.DM(np.asarray(null_basis, float))
        out = ca.vertcat(h, ca.mtimes(N.T, gap), self.hamiltonian(x, lam))
        return ca.Function("terminal_conditions", [x, lam], [out], ["x", "lam"], ["r"])

    def terminal_multipliers(self, x1, lam1) -> np.ndarray:
        """ν of ``λ(t1) = ∂φ/∂x + (∂h/∂x)ᵀ ν`` by least squares (reported, not solved for)."""
        p = self.problem
        if not p.terminal.size:
            return np.zeros(0)
        x = ca.SX.sym("x", self.nx)
        A = ca.Function("A", [x], [self.space.jacobian(p.terminal.residual(x), x)])(x1)
        g = ca.Function("g", [x], [self.space.gradient(p.terminal_cost(x), x)])(x1)
        return np.linalg.lstsq(np.asarray(A).T, np.asarray(lam1).ravel() - np.asarray(g).ravel(), rcond=None)[0]

    def free_terminal_directions(self, x1) -> np.ndarray:
        """An orthonormal basis (columns) of the null space of ∂h/∂x at ``x1``."""
        p = self.problem
        if not p.terminal.size:
            return np.eye(self.nl)
        x = ca.SX.sym("x", self.nx)
        A = np.asarray(ca.Function("A", [x], [self.space.jacobian(p.terminal.residual(x), x)])(x1))
        _, s, vt = np.linalg.svd(A)
        rank = int(np.sum(s > 1e-10 * max(1.0, s[0])))
        if rank < A.shape[0]:
            raise PMPRefused("indirect method: the terminal conditions are not independent at the end point")
        return vt[rank:].T


def initial_point(problem: OptimalControlProblem) -> np.ndarray:
    residual = problem.initial.residual
    if problem.initial.size != problem.nx:
        raise PMPRefused(f"indirect method: the initial set of {problem.name} is not a single point "
                         f"({problem.initial.size} conditions on {problem.nx} states)")
    x = ca.SX.sym("x", problem.nx)
    J = ca.Function("J", [x], [ca.jacobian(residual(x), x)])
    x0 = np.zeros(problem.nx)
    for _ in range(20):  # Newton on the initial set; one step when it is affine
        r = np.asarray(residual(x0)).ravel()
        if np.max(np.abs(r)) < 1e-15:
            break
        x0 = x0 - np.linalg.solve(np.asarray(J(x0)), r)
    return x0


def pmp_system(problem: OptimalControlProblem, space=None) -> PMPSystem:
    """Build the extremal flow of ``problem``; refuse if 𝓗 is not quadratic in u (convex)."""
    if problem.mixed_path_constraints:
        raise PMPRefused(f"indirect method: {problem.name} has mixed state-control constraints "
                         f"({', '.join(pc.label for pc in problem.mixed_path_constraints)}); no closed-form control on their arcs")
    space = space or state_space_for(problem)
    nx, nu = problem.nx, problem.nu
    x, lam, u = ca.SX.sym("x", nx), ca.SX.sym("lam", space.costate_size), ca.SX.sym("u", nu)
    xdot = problem.dynamics(x, u)
    H = problem.running_cost(x, u) + space.pairing(x, lam, xdot)
    Hu = ca.gradient(H, u)
    Huu = ca.jacobian(Hu, u)
    # Closed-form control: 𝓗 must be exactly quadratic in u (affine dynamics, quadratic cost),
    # so ∂𝓗/∂u = Huu u + ∂𝓗/∂u|_{u=0} with Huu free of u.
    if ca.depends_on(ca.vec(Huu), u):
        raise PMPRefused(f"indirect method: the control Hamiltonian of {problem.name} is not quadratic in the "
                         "controls (dynamics not affine or cost not quadratic in u); no closed-form control")
    Huu_fn = ca.Function("Huu", [x, lam], [Huu])
    _check_convex(Huu_fn, problem, space)
    zero = ca.DM.zeros(nu)
    u_star = -ca.solve(ca.substitute(Huu, u, zero), ca.substitute(Hu, u, zero))
    # Envelope: ∂𝓗/∂x at fixed u, then u = u*; exact because ∂𝓗/∂u(u*) = 0.
    lam_dot = space.costate_rate(H, x, lam, xdot)
    y = ca.vertcat(x, lam)
    ydot = ca.substitute(ca.vertcat(xdot, lam_dot), u, u_star)
    H_star = ca.substitute(H, u, u_star)
    l_star = ca.substitute(problem.running_cost(x, u), u, u_star)
    return PMPSystem(
        problem=problem,
        space=space,
        flow=ca.Function("extremal_flow", [y], [ydot], ["y"], ["ydot"]),
        control=ca.Function("optimal_control", [x, lam], [u_star], ["x", "lam"], ["u"]),
        hamiltonian=ca.Function("control_hamiltonian", [x, lam], [H_star], ["x", "lam"], ["H"]),
        running=ca.Function("running_cost_star", [x, lam], [l_star], ["x", "lam"], ["l"]),
    )


def _check_convex(Huu_fn, problem, space):
    """∂²𝓗/∂u² must be positive definite (strengthened Legendre–Clebsch), checked at samples."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        xs, ls = rng.standard_normal(problem.nx), rng.standard_normal(space.costate_size)
        Huu = np.asarray(Huu_fn(xs, ls))
        if np.min(np.linalg.eigvalsh(0.5 * (Huu + Huu.T))) <= 0:
            raise PMPRefused(f"indirect method: the control Hamiltonian of {problem.name} is not strictly convex "
                             "in the controls (∂²H/∂u² not positive definite)")
