"""A small NLP builder over CasADi MX with named variable and constraint blocks.

Transcriptions declare blocks by name; after the solve, the primal values and the multipliers of
each block come back under the same names (the multipliers are what the indirect method's warm
start needs). Ipopt's Lagrangian is ``f + λᵀ g`` with ``g`` as written here, so a constraint
written ``lhs - rhs`` has multiplier ``λ`` with that sign.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .derivatives import NotStaged, StagedDerivatives, Stages


@dataclass
class _Block:
    name: str
    shape: tuple[int, int]
    start: int

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]

    def take(self, vector) -> np.ndarray:
        flat = np.asarray(vector, float).ravel()[self.start : self.start + self.size]
        return flat.reshape(self.shape, order="F")  # CasADi is column-major


def _broadcast(value, shape):
    return np.broadcast_to(np.asarray(value, float).reshape(-1, 1) if np.ndim(value) == 1 else np.asarray(value, float), shape)


class NLP:
    """Collects variables, constraints and an objective; builds an Ipopt solver."""

    def __init__(self):
        self._vars, self._lbx, self._ubx, self._x0 = [], [], [], []
        self._g, self._lbg, self._ubg = [], [], []
        self._params, self._param_values = [], []
        self.variables: dict[str, _Block] = {}
        self.constraints: dict[str, _Block] = {}
        self.parameters: dict[str, _Block] = {}
        self._nx = self._ng = self._np = 0
        self.objective = 0
        self._stages: list[Stages] = []
        self._derivatives: StagedDerivatives | None = None

    def variable(self, name, rows, cols=1, lower=-np.inf, upper=np.inf, guess=0.0) -> ca.MX:
        sym = ca.MX.sym(name, rows, cols)
        shape = (rows, cols)
        self._vars.append(ca.vec(sym))
        for store, value in ((self._lbx, lower), (self._ubx, upper), (self._x0, guess)):
            store.append(np.asarray(_broadcast(value, shape)).ravel(order="F"))
        self.variables[name] = _Block(name, shape, self._nx)
        self._nx += rows * cols
        return sym

    def parameter(self, name, value) -> ca.MX:
        value = np.atleast_1d(np.asarray(value, float))
        sym = ca.MX.sym(name, value.size)
        self._params.append(sym)
        self._param_values.append(value)
        self.parameters[name] = _Block(name, (value.size, 1), self._np)
        self._np += value.size
        return sym

    def constrain(self, name, expr, lower=0.0, upper=0.0):
        """``lower ≤ expr ≤ upper``; the default is the equality ``expr == 0``."""
        shape = expr.shape
        self._g.append(ca.vec(expr))
        self._lbg.append(np.asarray(_broadcast(lower, shape)).ravel(order="F"))
        self._ubg.append(np.asarray(_broadcast(upper, shape)).ravel(order="F"))
        self.constraints[name] = _Block(name, shape, self._ng)
        self._ng += shape[0] * shape[1]

    def equal(self, name, lhs, rhs):
        """``lhs == rhs``, stored as ``lhs - rhs = 0`` (this fixes the multiplier's sign)."""
        self.constrain(name, lhs - rhs)

    def minimize(self, expr):
        self.objective = expr

    def stages(self, function: ca.Function, N: int, *args) -> list[ca.MX]:
        """``function.map(N)(*args)``: the N intervals of a transcription.

        Returns stand-ins for the mapped outputs, to be used in constraints and the objective
        like the real ones; declared this way, the NLP's derivatives are assembled interval by
        interval (:mod:`kickocp.derivatives`) instead of differentiating the whole map.
        """
        outputs = [ca.MX.sym(f"{function.name()}_{function.name_out(i)}", function.size1_out(i), function.size2_out(i) * N)
                   for i in range(function.n_out())]
        self._stages.append(Stages(function, list(args), outputs, N))
        return outputs

    # --- solving ------------------------------------------------------------------------
    def problem_dict(self):
        f, g = self.objective, ca.vertcat(*self._g)
        if self._stages:
            symbols = [y for st in self._stages for y in st.outputs]
            calls = [y for st in self._stages for y in st.call()]
            f, g = ca.substitute([ca.MX(f), g], symbols, calls)
        return {"x": ca.vertcat(*self._vars), "f": f, "g": g, "p": ca.vertcat(*self._params)}

    def derivatives(self) -> StagedDerivatives | None:
        """Interval-by-interval derivative functions, or None where the NLP lacks that structure."""
        if self._derivatives is None and self._stages:
            x, p = ca.vertcat(*self._vars), ca.vertcat(*self._params)
            try:
                self._derivatives = StagedDerivatives(x, p, ca.MX(self.objective), ca.vertcat(*self._g), self._stages)
            except NotStaged:
                return None
        return self._derivatives

    def bounds(self):
        cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0)  # noqa: E731
        return {"lbx": cat(self._lbx), "ubx": cat(self._ubx), "lbg": cat(self._lbg), "ubg": cat(self._ubg)}

    @property
    def guess(self) -> np.ndarray:
        return np.concatenate(self._x0)

    def set_guess(self, name, value):
        block = self.variables[name]
        self._x0[list(self.variables).index(name)] = np.asarray(_broadcast(value, block.shape)).ravel(order="F")

    @property
    def parameter_values(self) -> np.ndarray:
        return np.concatenate(self._param_values) if self._param_values else np.zeros(0)

    def solver(self, options: dict) -> ca.Function:
        """Ipopt on this NLP; with interval-by-interval derivatives unless CasADi is asked to
        expand or compile the NLP itself (then it derives everything, as usual)."""
        options = dict(options)
        if not options.get("expand") and not options.get("jit"):
            derivatives = self.derivatives()
            if derivatives is not None:
                options.update(derivatives.options())
        return ca.nlpsol("kickocp_nlp", "ipopt", self.problem_dict(), options)


@dataclass
class NLPSolution:
    """Primal and dual values of a solve, addressed by block name."""

    nlp: NLP
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    objective: float
    stats: dict

    def value(self, name) -> np.ndarray:
        return self.nlp.variables[name].take(self.x)

    def multiplier(self, name) -> np.ndarray:
        return self.nlp.constraints[name].take(self.lam_g)
