"""State bounds that the end point sits on: tangential arrival at t1.

When the terminal set pins a coordinate exactly at one of its bounds (the knee: β(t1) = 0 with
β ≤ 0), the path bound implies a terminal inequality on that coordinate's rate: arriving at an
upper bound from inside needs ``ẋ_i(t1) ≥ 0`` (``≤ 0`` at a lower bound). If the extremal with the
plain transversality condition arrives with the wrong sign, it crosses the bound just before t1,
and the constrained optimum arrives tangentially instead: ``ẋ_i(t1) = 0`` becomes one more
terminal condition (it replaces one transversality condition), with a KKT multiplier of a known
sign. This needs ``ẋ_i`` to be a function of the state alone (a constraint of order two or more,
like an angle whose rate is a velocity); a rate the controls enter directly is refused.

Measured on the shipped planar configs (docs/indirect.md): the knee arrives flexing
(n(t1) < 0) on the plain extremal, so the shipped optimum has n(t1) = 0.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from ..problem import BoundarySet, OptimalControlProblem
from .pmp import PMPRefused


@dataclasses.dataclass(frozen=True)
class EndContact:
    index: int  # state coordinate pinned on its bound at t1
    name: str
    side: str  # "upper" or "lower"

    @property
    def multiplier_sign(self) -> float:
        """Sign ν of the extra condition ẋ_i = 0 must have (λ1 = ∂φ + Σ ν ∂h, minimum form)."""
        return -1.0 if self.side == "upper" else 1.0


def pinned_bounds(problem: OptimalControlProblem, x1, tol: float = 1e-9, boundary: BoundarySet | None = None) -> list[EndContact]:
    """Coordinates that the terminal set (or ``boundary``) pins and whose value there sits on a state bound."""
    boundary = boundary or problem.terminal
    if not boundary.size:
        return []
    x = ca.SX.sym("x", problem.nx)
    A = np.asarray(ca.Function("A", [x], [ca.jacobian(boundary.residual(x), x)])(x1))
    out = []
    # x_i is pinned when some terminal condition involves x_i alone (its row is a multiple of e_i).
    single = [int(np.flatnonzero(row)[0]) for row in A if np.count_nonzero(row) == 1]
    for i, name in enumerate(problem.state_names):
        if i not in single:
            continue
        for side, bound in (("upper", problem.state_bounds.upper[i]), ("lower", problem.state_bounds.lower[i])):
            if np.isfinite(bound) and abs(x1[i] - bound) < tol:
                out.append(EndContact(i, name, side))
    return out


def state_rate(problem: OptimalControlProblem, index: int) -> ca.Function:
    x, u = ca.SX.sym("x", problem.nx), ca.SX.sym("u", problem.nu)
    rate = problem.dynamics(x, u)[index]
    if ca.depends_on(rate, u):
        raise PMPRefused(f"indirect method: {problem.state_names[index]} ends on its bound but its rate depends "
                         "on the controls; tangential arrival of a first-order state constraint is not supported")
    return ca.Function("rate", [x], [ca.substitute(rate, u, ca.DM.zeros(problem.nu))])


def wrong_way(problem: OptimalControlProblem, contact: EndContact, x1, tol: float = 1e-9) -> bool:
    """True if the extremal arrives at the bound from outside (it crossed the bound before t1)."""
    r = float(state_rate(problem, contact.index)(x1))
    return r < -tol if contact.side == "upper" else r > tol


def with_tangential_arrival(problem: OptimalControlProblem, contacts: list[EndContact]) -> OptimalControlProblem:
    """The problem with ``ẋ_i(t1) = 0`` appended to the terminal set for each contact."""
    x, p = ca.SX.sym("x", problem.nx), ca.SX.sym("p", problem.parameters.size)
    rates = [state_rate(problem, c.index)(x) for c in contacts]
    residual = ca.Function("terminal_set", [x], [ca.vertcat(problem.terminal.residual(x), *rates)], ["x"], ["residual"])
    # The parametric version too (a target the solver may change): the set is replaced whole.
    parametric = ca.Function("terminal_set", [x, p], [ca.vertcat(problem.with_parameters("terminal_residual")(x, p), *rates)],
                             ["x", "p"], ["residual"])
    names = ", ".join(f"d/dt {c.name} = 0" for c in contacts)
    # The rate of the pinned coordinate was what the free directions left open; nothing is free now
    # on the planar kick (4 conditions on 4 states), in general one direction less per contact.
    terminal = BoundarySet(residual, f"{problem.terminal.description}, {names} (tangential arrival)", parametric=parametric)
    return dataclasses.replace(problem, terminal=terminal)
