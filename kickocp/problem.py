"""Optimal-control problems, declared once and independent of any transcription.

An :class:`OptimalControlProblem` is: dynamics ``ẋ = f(x, u)``, a running cost ``l(x, u)``
integrated over the free horizon ``[0, t1]``, a terminal cost ``φ(x(t1))``, boundary sets for the
start and the end, bounds on states, controls and ``t1``, and optional path constraints
``c_lb ≤ c(x) ≤ c_ub``. Every function is a named :class:`casadi.Function`, so transcriptions and
solvers use them without knowing what they describe.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class BoundarySet:
    """The set ``{x : residual(x) = 0}``; ``free`` names what the set leaves unconstrained."""

    residual: ca.Function
    description: str
    free: tuple[str, ...] = ()

    @classmethod
    def point(cls, value, names) -> "BoundarySet":
        x = ca.SX.sym("x", len(value))
        fn = ca.Function("boundary", [x], [x - ca.DM(value)], ["x"], ["residual"])
        desc = ", ".join(f"{n} = {v:g}" for n, v in zip(names, value))
        return cls(fn, desc)

    @property
    def size(self) -> int:
        return self.residual.size1_out(0)

    def violation(self, x) -> float:
        return float(np.max(np.abs(np.asarray(self.residual(x)))) if self.size else 0.0)


@dataclass(frozen=True)
class Box:
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def unbounded(cls, n) -> "Box":
        return cls(np.full(n, -np.inf), np.full(n, np.inf))

    def __post_init__(self):
        lower, upper = np.asarray(self.lower, float), np.asarray(self.upper, float)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        if lower.shape != upper.shape:
            raise ValueError("lower and upper bounds differ in size")
        if np.any(lower > upper):
            raise ValueError(f"lower bound above upper bound: {lower} > {upper}")


@dataclass(frozen=True)
class PathConstraint:
    function: ca.Function  # x -> c(x)
    bounds: Box
    names: tuple[str, ...]


@dataclass
class InitialGuess:
    """Guess as samples on normalised time grids in [0, 1] (``s = t / t1``)."""

    s: np.ndarray
    state: np.ndarray  # (len(s), nx)
    s_control: np.ndarray
    control: np.ndarray  # (len(s_control), nu)
    final_time: float

    def state_at(self, s) -> np.ndarray:
        return np.column_stack([np.interp(s, self.s, c) for c in np.asarray(self.state).T])

    def control_at(self, s) -> np.ndarray:
        return np.column_stack([np.interp(s, self.s_control, c) for c in np.asarray(self.control).T])


@dataclass
class OptimalControlProblem:
    name: str
    dynamics: ca.Function  # (x, u) -> xdot
    running_cost: ca.Function  # (x, u) -> l
    terminal_cost: ca.Function  # x -> phi
    initial: BoundarySet
    terminal: BoundarySet
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    final_time: Box
    state_bounds: Box
    control_bounds: Box
    guess: InitialGuess
    path_constraints: list[PathConstraint] = field(default_factory=list)
    # Functions of the state that are reported but not constrained (velocities, energy...).
    outputs: dict[str, ca.Function] = field(default_factory=dict)
    # Start indices of the state blocks that are unit quaternions (rotors). Group-preserving
    # transcriptions keep these on the unit sphere; nothing else about them is assumed.
    rotor_blocks: tuple[int, ...] = ()

    def __post_init__(self):
        if not self.final_time.lower[0] > 0:
            raise ValueError("the lower bound on t1 must be positive, or the horizon can collapse")
        for b in self.rotor_blocks:
            if not 0 <= b <= self.nx - 4:
                raise ValueError(f"rotor block at {b} does not fit in a state of size {self.nx}")
        taken = [i for b in self.rotor_blocks for i in range(b, b + 4)]
        if len(set(taken)) != len(taken):
            raise ValueError(f"rotor blocks {self.rotor_blocks} overlap")

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)
