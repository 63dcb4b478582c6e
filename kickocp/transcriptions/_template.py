"""The template every transcription fills in: variables, dynamics, cost, boundaries, bounds.

A transcription turns an :class:`~kickocp.problem.OptimalControlProblem` into an :class:`NLP`.
The steps common to all of them (the free final time as a variable, the state at the N + 1
nodes, the boundary sets, path constraints, the objective) live here once; a subclass adds its
controls and its discrete dynamics in :meth:`add_dynamics`, and says how its controls look on one
interval (:meth:`control_basis`), which the diagnostics use to re-integrate each interval.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..nlp import NLP, NLPSolution
from ..problem import InitialGuess, OptimalControlProblem


@dataclass
class Trajectory:
    """A solved (or partial) discrete trajectory on the transcription's own grids."""

    t: np.ndarray  # node times, N + 1
    state: np.ndarray  # (N + 1, nx)
    t_control: np.ndarray
    control: np.ndarray  # (len(t_control), nu)
    interval_controls: np.ndarray  # (N, nu, d): coefficients of control_basis per interval
    final_time: float


class Transcription(ABC):
    name: str
    #: Order of convergence of the cost in N that the scheme is expected to show.
    order: int

    def __init__(self, N: int):
        if int(N) != N or N < 1:
            raise ValueError(f"N must be a positive integer (got {N})")
        self.N = int(N)

    def transcribe(self, problem: OptimalControlProblem) -> NLP:
        nlp = NLP()
        guess = problem.guess
        T = nlp.variable("final_time", 1, 1, problem.final_time.lower, problem.final_time.upper, guess.final_time)
        s_nodes = np.linspace(0.0, 1.0, self.N + 1)
        X = nlp.variable("state", problem.nx, self.N + 1, problem.state_bounds.lower, problem.state_bounds.upper, guess.state_at(s_nodes).T)
        h = T / self.N
        # Weights and targets enter as NLP parameters: changing them rebuilds nothing.
        P = nlp.parameter("problem", problem.parameters.values)
        running_cost = self.add_dynamics(nlp, problem, X, h, P)
        self.add_node_constraints(nlp, problem, X, P)
        nlp.minimize(running_cost + problem.with_parameters("terminal_cost")(X[:, -1], P))
        return nlp

    def add_node_constraints(self, nlp: NLP, problem: OptimalControlProblem, X, P):
        """Boundary sets, path constraints at the nodes, terminal constraints; ``P`` is the NLP
        parameter vector (a terminal set may depend on it: a target).

        In a stage-wise NLP each sits at the stage of its node (node k is stage k).
        """
        N = self.N
        at = (lambda stages: stages) if nlp.stagewise else (lambda stages: None)
        nlp.constrain("initial", problem.initial.residual(X[:, 0]), stages=at([0]))
        if problem.terminal.size:
            nlp.constrain("terminal", problem.with_parameters("terminal_residual")(X[:, -1], P), stages=at([N]))
        for pc in problem.state_path_constraints:  # mixed ones: where add_dynamics has the controls
            values = pc.function.map(N + 1)(X)
            nlp.constrain(pc.label, values, pc.bounds.lower, pc.bounds.upper, stages=at(range(N + 1)))
        for tc in problem.terminal_constraints:
            nlp.constrain(f"terminal:{'+'.join(tc.names)}", tc.function(X[:, -1]), tc.bounds.lower, tc.bounds.upper,
                          stages=at([N]))

    @abstractmethod
    def add_dynamics(self, nlp: NLP, problem: OptimalControlProblem, X, h, P):
        """Add controls and the discrete dynamics; return the quadrature of the running cost.

        ``P`` is the NLP parameter vector of ``problem.parameters``, for
        ``problem.with_parameters("running_cost")``.
        """

    @staticmethod
    def add_mixed_constraints(nlp: NLP, problem: OptimalControlProblem, point: ca.Function, N: int, args,
                              suffix: str = "", stages=None):
        """Each mixed path constraint ``c(x, u)`` at the points ``point`` gives per interval.

        ``point(*interval args) -> (states, controls)`` (nx x m, nu x m) maps one interval's
        variables to its m evaluation points; declared through ``nlp.stages`` so the NLP's
        derivatives stay interval by interval (kickocp.derivatives).
        """
        for pc in problem.mixed_path_constraints:
            ins = [ca.SX.sym(point.name_in(i), point.sparsity_in(i)) for i in range(point.n_in())]
            xs, us = point(*ins)
            values = ca.horzcat(*[pc.function(xs[:, j], us[:, j]) for j in range(xs.shape[1])])
            fn = ca.Function(f"mixed_{'_'.join(pc.names)}", ins, [values])
            (c,) = nlp.stages(fn, N, *args)
            nlp.constrain(pc.label + suffix, c, pc.bounds.lower, pc.bounds.upper, stages=stages)

    @abstractmethod
    def control_basis(self) -> ca.Function:
        """``s -> basis`` such that on interval k, ``u = interval_controls[k] @ basis(s)``."""

    @abstractmethod
    def control_times(self) -> np.ndarray:
        """Normalised times (in [0, 1]) of the control samples, in storage order."""

    def trajectory(self, solution: NLPSolution) -> Trajectory:
        t1 = float(solution.value("final_time")[0, 0])
        control = solution.value("control")  # (nu, n_samples)
        d = control.shape[1] // self.N
        return Trajectory(
            t=np.linspace(0.0, t1, self.N + 1),
            state=solution.value("state").T,
            t_control=self.control_times() * t1,
            control=control.T,
            interval_controls=control.reshape(control.shape[0], self.N, d).transpose(1, 0, 2),
            final_time=t1,
        )

    def describe(self) -> str:
        return f"{self.name} N={self.N}"


def guess_from_trajectory(traj: Trajectory) -> InitialGuess:
    """An initial guess (for any transcription and N) from a solved trajectory."""
    t1 = traj.final_time
    return InitialGuess(traj.t / t1, traj.state, traj.t_control / t1, traj.control, t1)
