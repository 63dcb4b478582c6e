"""Optimal-control problems, declared once and independent of any transcription.

An :class:`OptimalControlProblem` is: dynamics ``ẋ = f(x, u)``, a running cost ``l(x, u)``
integrated over the free horizon ``[0, t1]``, a terminal cost ``φ(x(t1))``, boundary sets for the
start and the end, bounds on states, controls and ``t1``, and optional path constraints
``c_lb ≤ c(x) ≤ c_ub`` or mixed ``c_lb ≤ c(x, u) ≤ c_ub`` (a torque limit that falls with joint speed). Every function is a named :class:`casadi.Function`, so transcriptions and
solvers use them without knowing what they describe.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np


class Parameters:
    """Named numbers that a problem's costs or targets depend on, kept symbolic.

    A transcription makes them NLP parameters, so a solver can change them (a weight, a target)
    and re-solve without rebuilding anything. Names are config keys (``"cost.a"``); a value is a
    number or a vector (``"target.hip_axis"``), and ``self[name]`` is its symbol, of that shape.
    """

    def __init__(self, values: dict[str, float | list[float]] | None = None):
        values = values or {}
        self.names = tuple(values)
        self._slices, flat, start = {}, [], 0
        for name, value in values.items():
            entries = np.atleast_1d(np.asarray(value, float)).ravel()
            self._slices[name] = (slice(start, start + entries.size), np.ndim(value) > 0)
            flat.append(entries)
            start += entries.size
        self.values = np.concatenate(flat) if flat else np.zeros(0)
        self.symbol = ca.SX.sym("p", start)

    @property
    def size(self) -> int:
        return self.values.size

    def __getitem__(self, name):
        where, vector = self._slices[name]
        return self.symbol[where] if vector else self.symbol[where.start]

    def as_dict(self, flat) -> dict[str, float | list[float]]:
        """The named values of the flat vector ``flat`` (as ``updated`` takes them)."""
        flat = np.asarray(flat, float)
        return {name: (flat[where].tolist() if vector else float(flat[where.start]))
                for name, (where, vector) in self._slices.items()}

    def updated(self, changes: dict[str, float | list[float]]) -> np.ndarray:
        """The flat values with ``changes`` applied (unnamed entries keep their values)."""
        unknown = [k for k in changes if k not in self.names]
        if unknown:
            raise KeyError(f"not a parameter of this problem: {', '.join(unknown)} (parameters: {', '.join(self.names)})")
        out = self.values.copy()
        for name, value in changes.items():
            where, _ = self._slices[name]
            entries = np.atleast_1d(np.asarray(value, float)).ravel()
            if entries.size != where.stop - where.start:
                raise ValueError(f"{name} has {where.stop - where.start} entries, not {entries.size}")
            out[where] = entries
        return out

    def function(self, name, inputs, expr, in_names, out_names) -> tuple[ca.Function, ca.Function]:
        """``(fixed, parametric)``: the function at the current values, and with ``p`` last."""
        parametric = ca.Function(name, [*inputs, self.symbol], [expr], [*in_names, "p"], out_names)
        fixed = ca.Function(name, inputs, [parametric(*inputs, self.values)], in_names, out_names)
        return fixed, parametric


def with_parameter_input(fn: ca.Function, n_params: int) -> ca.Function:
    """``fn`` with an extra last input ``p`` (of size ``n_params``) that it ignores."""
    inputs = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    p = ca.SX.sym("p", n_params)
    return ca.Function(fn.name(), [*inputs, p], fn(*inputs) if fn.n_out() > 1 else [fn(*inputs)],
                       [*fn.name_in(), "p"], fn.name_out())


@dataclass(frozen=True)
class BoundarySet:
    """The set ``{x : residual(x) = 0}``; ``free`` names what the set leaves unconstrained.

    ``parametric``: the residual with the problem's parameters as last input, ``(x, p)``, where
    the set depends on them (a target); ``residual`` is it at the build-time values. Kept on the
    set, so that a changed set (``dataclasses.replace(problem, terminal=...)``) cannot leave a
    stale parametric version behind.
    """

    residual: ca.Function
    description: str
    free: tuple[str, ...] = ()
    parametric: ca.Function | None = None

    def __post_init__(self):
        if self.parametric is not None and self.parametric.size_out(0) != self.residual.size_out(0):
            raise ValueError(f"boundary set {self.description!r}: parametric residual of size "
                             f"{self.parametric.size_out(0)}, residual of size {self.residual.size_out(0)}")

    @classmethod
    def point(cls, value, names) -> "BoundarySet":
        x = ca.SX.sym("x", len(value))
        fn = ca.Function("boundary", [x], [x - ca.DM(value)], ["x"], ["residual"])
        desc = ", ".join(f"{n} = {v:g}" for n, v in zip(names, value))
        return cls(fn, desc)

    @property
    def size(self) -> int:
        return self.residual.size1_out(0)

    def violation(self, x, parameters=None) -> float:
        """Largest residual at ``x``; with ``parameters``, of the set they define (a moved target)."""
        if not self.size:
            return 0.0
        value = self.parametric(x, parameters) if parameters is not None and self.parametric is not None else self.residual(x)
        return float(np.max(np.abs(np.asarray(value))))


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
    """``bounds.lower ≤ c ≤ bounds.upper`` along the path, ``c = function(x)`` or, for a mixed
    state-control constraint, ``c = function(x, u)``.

    A transcription places a state constraint at the nodes, and a mixed one wherever it evaluates
    the dynamics with a control (collocation points; the nodes of multiple shooting with the
    control of the interval they start, and end).
    """

    function: ca.Function  # x -> c(x), or (x, u) -> c(x, u)
    bounds: Box
    names: tuple[str, ...]

    def __post_init__(self):
        if self.function.n_in() not in (1, 2):
            raise ValueError(f"path constraint {'+'.join(self.names)}: a function of x or of (x, u), not of "
                             f"{self.function.n_in()} inputs")
        if self.bounds.lower.size != self.function.size1_out(0):
            raise ValueError(f"path constraint {'+'.join(self.names)}: {self.bounds.lower.size} bounds for "
                             f"{self.function.size1_out(0)} values")

    @property
    def mixed(self) -> bool:
        """True for a function of ``(x, u)``."""
        return self.function.n_in() == 2

    @property
    def label(self) -> str:
        return f"path:{'+'.join(self.names)}"

    def values(self, states, controls=None) -> np.ndarray:
        """``c`` at samples (rows of ``states`` and, for a mixed constraint, of ``controls``)."""
        states = np.atleast_2d(np.asarray(states, float))
        n = states.shape[0]
        if self.mixed:
            if controls is None:
                raise ValueError(f"{self.label} depends on the controls: give them")
            out = self.function.map(n)(states.T, np.atleast_2d(np.asarray(controls, float)).T)
        else:
            out = self.function.map(n)(states.T)
        return np.asarray(out).T

    def violation(self, states, controls=None) -> np.ndarray:
        """Per sample and component, how far ``c`` is outside its bounds (0 inside)."""
        c = self.values(states, controls)
        return np.maximum(np.maximum(c - self.bounds.upper, self.bounds.lower - c), 0.0)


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
    # Inequalities on x(t1) alone (e.g. what a path bound implies at an end point it touches).
    terminal_constraints: list[PathConstraint] = field(default_factory=list)
    # Functions of the state that are reported but not constrained (velocities, energy...).
    outputs: dict[str, ca.Function] = field(default_factory=dict)
    # Symbolic numbers (weights, targets) and the versions of the functions that take them.
    parameters: Parameters = field(default_factory=Parameters)
    parametric: dict[str, ca.Function] = field(default_factory=dict)
    # Start indices of the state blocks that are unit quaternions (rotors). Group-preserving
    # transcriptions keep these on the unit sphere; nothing else about them is assumed.
    rotor_blocks: tuple[int, ...] = ()
    # Figures of a trajectory for the summary (arrays of the result -> dict), if the problem has any.
    report: Callable[[dict], dict] | None = None
    # What the kick looks like, for the views and the export (plain numbers: kickocp.kicks.geometry).
    geometry: dict | None = None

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
    def state_path_constraints(self) -> list[PathConstraint]:
        return [pc for pc in self.path_constraints if not pc.mixed]

    @property
    def mixed_path_constraints(self) -> list[PathConstraint]:
        return [pc for pc in self.path_constraints if pc.mixed]

    def with_parameters(self, name: str) -> ca.Function:
        """The function ``name`` (``"running_cost"``, ``"terminal_cost"``, ``"terminal_residual"``)
        with the parameter vector as last input."""
        if name == "terminal_residual":
            if self.terminal.parametric is not None:
                return self.terminal.parametric
            return with_parameter_input(self.terminal.residual, self.parameters.size)
        if name in self.parametric:
            return self.parametric[name]
        return with_parameter_input(getattr(self, name), self.parameters.size)

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)
