"""A small NLP builder over CasADi MX with named variable and constraint blocks.

Transcriptions declare blocks by name; after the solve, the primal values and the multipliers of
each block come back under the same names (the multipliers are what the indirect method's warm
start needs). Ipopt's Lagrangian is ``f + λᵀ g`` with ``g`` as written here, so a constraint
written ``lhs - rhs`` has multiplier ``λ`` with that sign.

Two layouts of the decision and constraint vectors:

* blocks (the default): each block is one contiguous slice, in declaration order;
* stage-wise (``NLP(stagewise=True)``): every block says at which stage each of its columns
  lives (``stages=``), and both vectors are ordered stage by stage (stage 0's columns, then
  stage 1's, ...), within a stage in declaration order. This is the layout fatrop's structure
  detection needs (x0, u0, x1, u1, ..., xN; each stage's gap-closing rows, then its other
  constraints). A block is then a set of positions, not a slice; ``value``, ``multiplier`` and
  the bounds address it by name exactly as in the block layout.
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
    index: np.ndarray  # positions in the assembled vector, in column-major order of ``shape``

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def start(self) -> int:
        return int(self.index[0]) if self.size else 0

    def take(self, vector) -> np.ndarray:
        flat = np.asarray(vector, float).ravel()[self.index]
        return flat.reshape(self.shape, order="F")  # CasADi is column-major


def _broadcast(value, shape):
    return np.broadcast_to(np.asarray(value, float).reshape(-1, 1) if np.ndim(value) == 1 else np.asarray(value, float), shape)


def _flat(value, shape) -> np.ndarray:
    return np.array(_broadcast(value, shape)).ravel(order="F")


@dataclass
class _Declared:
    """A block as declared: its data in declaration order, and the stage of each column."""

    name: str
    shape: tuple[int, int]
    stages: tuple[int, ...] | None
    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray | None = None


def _layout(declared: list[_Declared], stagewise: bool) -> dict[str, _Block]:
    """Positions of every block: declaration order, or stage by stage (stable within a stage)."""
    if not stagewise:
        blocks, start = {}, 0
        for d in declared:
            size = d.shape[0] * d.shape[1]
            blocks[d.name] = _Block(d.name, d.shape, np.arange(start, start + size))
            start += size
        return blocks
    columns = [(stage, order, j, d) for order, d in enumerate(declared) for j, stage in enumerate(d.stages)]
    columns.sort(key=lambda c: (c[0], c[1]))  # Python's sort is stable: ties keep column order
    index = {d.name: np.zeros(d.shape, int) for d in declared}
    start = 0
    for _, _, j, d in columns:
        rows = d.shape[0]
        index[d.name][:, j] = np.arange(start, start + rows)
        start += rows
    return {d.name: _Block(d.name, d.shape, index[d.name].ravel(order="F")) for d in declared}


class NLP:
    """Collects variables, constraints and an objective; builds an Ipopt (or fatrop) solver."""

    def __init__(self, stagewise: bool = False):
        self.stagewise = stagewise
        self._var_syms: list[list[ca.MX]] = []  # per block: its symbol, or one per column (stage-wise)
        self._var_decl: list[_Declared] = []
        self._g: list[ca.MX] = []
        self._con_decl: list[_Declared] = []
        self._params, self._param_values = [], []
        self.parameters: dict[str, _Block] = {}
        self._np = 0
        self._variables: dict[str, _Block] | None = None
        self._constraints: dict[str, _Block] | None = None
        self.objective = 0
        self._stages: list[Stages] = []  # interval maps (``stages``), not the layout's stages
        self._derivatives: dict[int, StagedDerivatives | None] = {}

    def _column_stages(self, name, cols, stages):
        if not self.stagewise:
            if stages is not None:
                raise ValueError(f"block {name!r}: stages only apply to a stage-wise NLP")
            return None
        if stages is None or len(stages) != cols:
            raise ValueError(f"block {name!r}: a stage-wise NLP needs one stage per column ({cols})")
        return tuple(int(s) for s in stages)

    def variable(self, name, rows, cols=1, lower=-np.inf, upper=np.inf, guess=0.0, stages=None) -> ca.MX:
        """A ``rows x cols`` matrix of unknowns; ``stages[j]``: the stage of column j (stage-wise only)."""
        stages = self._column_stages(name, cols, stages)
        shape = (rows, cols)
        if stages is None:
            sym = ca.MX.sym(name, rows, cols)
            self._var_syms.append([ca.vec(sym)])
        else:  # one symbol per column, so that the columns can be placed apart in x
            parts = [ca.MX.sym(f"{name}_{j}", rows) for j in range(cols)]
            sym = ca.horzcat(*parts)
            self._var_syms.append(parts)
        self._var_decl.append(_Declared(name, shape, stages, _flat(lower, shape), _flat(upper, shape), _flat(guess, shape)))
        self._variables = None
        self._derivatives.clear()  # built for the NLP as it was
        return sym

    def parameter(self, name, value) -> ca.MX:
        value = np.atleast_1d(np.asarray(value, float))
        sym = ca.MX.sym(name, value.size)
        self._params.append(sym)
        self._param_values.append(value)
        self._derivatives.clear()
        self.parameters[name] = _Block(name, (value.size, 1), np.arange(self._np, self._np + value.size))
        self._np += value.size
        return sym

    def constrain(self, name, expr, lower=0.0, upper=0.0, stages=None):
        """``lower ≤ expr ≤ upper``; the default is the equality ``expr == 0``.

        In a stage-wise NLP, ``stages[j]`` is the stage of column j of ``expr``.
        """
        shape = expr.shape
        stages = self._column_stages(name, shape[1], stages)
        self._g.append(ca.vec(expr))
        self._con_decl.append(_Declared(name, shape, stages, _flat(lower, shape), _flat(upper, shape)))
        self._constraints = None
        self._derivatives.clear()

    def equal(self, name, lhs, rhs, stages=None):
        """``lhs == rhs``, stored as ``lhs - rhs = 0`` (this fixes the multiplier's sign)."""
        self.constrain(name, lhs - rhs, stages=stages)

    def minimize(self, expr):
        self.objective = expr
        self._derivatives.clear()

    def stages(self, function: ca.Function, N: int, *args) -> list[ca.MX]:
        """``function.map(N)(*args)``: the N intervals of a transcription.

        Returns stand-ins for the mapped outputs, to be used in constraints and the objective
        like the real ones; declared this way, the NLP's derivatives are assembled interval by
        interval (:mod:`kickocp.derivatives`) instead of differentiating the whole map.
        """
        outputs = [ca.MX.sym(f"{function.name()}_{function.name_out(i)}", function.size1_out(i), function.size2_out(i) * N)
                   for i in range(function.n_out())]
        self._stages.append(Stages(function, list(args), outputs, N))
        self._derivatives.clear()
        return outputs

    # --- layout -------------------------------------------------------------------------
    @property
    def variables(self) -> dict[str, _Block]:
        if self._variables is None:
            self._variables = _layout(self._var_decl, self.stagewise)
        return self._variables

    @property
    def constraints(self) -> dict[str, _Block]:
        if self._constraints is None:
            self._constraints = _layout(self._con_decl, self.stagewise)
        return self._constraints

    def _assemble(self, blocks: dict[str, _Block], declared: list[_Declared], field: str) -> np.ndarray:
        out = np.zeros(sum(b.size for b in blocks.values()))
        for d in declared:
            out[blocks[d.name].index] = getattr(d, field)
        return out

    def _x(self) -> ca.MX:
        if not self.stagewise:
            return ca.vertcat(*[parts[0] for parts in self._var_syms])
        placed = [(self.variables[d.name].index[j * d.shape[0]], part)
                  for d, parts in zip(self._var_decl, self._var_syms) for j, part in enumerate(parts)]
        return ca.vertcat(*[part for _, part in sorted(placed, key=lambda p: p[0])])

    def _gvec(self) -> ca.MX:
        g = ca.vertcat(*self._g)
        if not self.stagewise or g.numel() == 0:
            return g
        order = np.concatenate([self.constraints[d.name].index for d in self._con_decl])  # final position of each row
        permutation = np.argsort(order)  # row of the declared vector at each final position
        return g[[int(i) for i in permutation]]

    # --- solving ------------------------------------------------------------------------
    def problem_dict(self, evaluated_only: bool = False):
        """The NLP as CasADi's nlpsol takes it. ``evaluated_only``: ``f`` for evaluation, never
        differentiated by CasADi (Ipopt given the staged derivatives, the verifier): taken from
        the interval function restricted to its cost outputs (:meth:`Stages.call_for`, the same
        values bit for bit, 3x cheaper). CasADi's own derivatives of it would be summed in
        another order than those of the whole map (fatrop's iterates moved in the 13th digit)."""
        f, g = self.objective, self._gvec()
        if self._stages:
            symbols = [y for st in self._stages for y in st.outputs]
            calls = [y for st in self._stages for y in st.call()]
            if evaluated_only:
                objective_calls = [y for st in self._stages for y in st.call_for(ca.MX(f))]
                g = ca.substitute([g], symbols, calls)[0]
                f = ca.substitute([ca.MX(f)], symbols, objective_calls)[0]
            else:
                f, g = ca.substitute([ca.MX(f), g], symbols, calls)
        return {"x": self._x(), "f": f, "g": g, "p": ca.vertcat(*self._params)}

    def derivatives(self, threads: int = 1) -> StagedDerivatives | None:
        """Interval-by-interval derivative functions (their interval maps on ``threads``
        threads), or None where the NLP lacks that structure."""
        if threads not in self._derivatives:
            try:
                self._derivatives[threads] = StagedDerivatives(self._x(), ca.vertcat(*self._params), ca.MX(self.objective),
                                                               self._gvec(), self._stages, threads) if self._stages else None
            except (NotStaged, RuntimeError):
                # Not this structure (NotStaged), or CasADi cannot take these derivatives (e.g.
                # an interval function with sparse inputs): CasADi's own AD of the whole NLP.
                self._derivatives[threads] = None
        return self._derivatives[threads]

    def bounds(self):
        return {"lbx": self._assemble(self.variables, self._var_decl, "lower"),
                "ubx": self._assemble(self.variables, self._var_decl, "upper"),
                "lbg": self._assemble(self.constraints, self._con_decl, "lower"),
                "ubg": self._assemble(self.constraints, self._con_decl, "upper")}

    @property
    def equality(self) -> list[bool]:
        """Per constraint row: is it an equality (lower == upper)? fatrop's ``equality`` option."""
        b = self.bounds()
        return [bool(lo == up) for lo, up in zip(b["lbg"], b["ubg"])]

    @property
    def guess(self) -> np.ndarray:
        return self._assemble(self.variables, self._var_decl, "guess")

    def set_guess(self, name, value):
        d = next(d for d in self._var_decl if d.name == name)
        d.guess = _flat(value, d.shape)

    @property
    def parameter_values(self) -> np.ndarray:
        return np.concatenate(self._param_values) if self._param_values else np.zeros(0)

    def solver(self, options: dict, plugin: str = "ipopt", threads: int = 1) -> ca.Function:
        """Ipopt (or fatrop) on this NLP. Ipopt gets interval-by-interval derivatives unless CasADi
        is asked to expand or compile the NLP itself (then it derives everything, as usual).
        fatrop always gets CasADi's own: its CasADi interface has no options to take derivative
        functions (``jac_g``, ``grad_f``, ``hess_lag`` are Ipopt's; fatrop refuses them)."""
        options = dict(options)
        derivatives = None
        if plugin == "ipopt" and not options.get("expand") and not options.get("jit"):
            derivatives = self.derivatives(threads)
            if derivatives is not None:
                options.update(derivatives.options())
        return ca.nlpsol("kickocp_nlp", plugin, self.problem_dict(evaluated_only=derivatives is not None), options)


@dataclass
class NLPData:
    """What a re-solve changes, and nothing it has to rebuild: the solver's inputs.

    The structure (the symbolic NLP, its derivative Functions, the built solver) is fixed when it
    is built; a weight, a target, a bound or a start is data, updated in place between solves
    (crocoddyl's model/data split). ``x0`` is the cold start (the problem's guess, transcribed);
    a warm start is a primal-dual point, given per solve.
    """

    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray

    @classmethod
    def of(cls, nlp: "NLP") -> "NLPData":
        """The data ``nlp`` was built with: its parameter values, bounds and guess."""
        return cls(p=nlp.parameter_values.copy(), x0=nlp.guess, **nlp.bounds())

    def bounds(self) -> dict[str, np.ndarray]:
        return {"lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg, "ubg": self.ubg}

    def arguments(self, start: dict | None = None) -> dict[str, np.ndarray]:
        """The solver call's inputs: from ``start`` (``x0``, and ``lam_x0``/``lam_g0`` for a
        warm start), else cold from ``x0``."""
        return {"p": self.p, **self.bounds(), **(start if start is not None else {"x0": self.x0})}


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


class Buffered:
    """A CasADi Function evaluated on preallocated numpy arrays: its inputs' and outputs' nonzeros.

    ``Function.__call__`` converts every argument to a DM and every result back (measured: 78 µs
    for a 3-vector, against 0.2 µs evaluated on bound buffers); the controller calls a few
    functions each period, so the conversions were a third of its time. ``inputs[i]`` and
    ``outputs[i]`` are the nonzeros of argument and result ``i`` in CasADi's (column-major)
    order; they may be written in place, and an output array may be bound as another Buffered's
    input (:meth:`bind_input`) so that no copy is made between two functions.
    """

    def __init__(self, function: ca.Function):
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        self.inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._bind()

    def _bind(self):
        for i, a in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(a))

    def bind_input(self, i: int, array: np.ndarray):
        """Argument ``i`` read from ``array`` (contiguous float64, the argument's nonzeros) from now on."""
        if array.dtype != np.float64 or not array.flags.c_contiguous or array.size != self.function.nnz_in(i):
            raise ValueError(f"argument {i} of {self.function.name()} needs {self.function.nnz_in(i)} contiguous floats")
        self.inputs[i] = array
        self._buffer.set_arg(i, memoryview(array))

    def __call__(self, *args) -> list[np.ndarray]:
        """Evaluate with the arguments given (None: keep what the input array holds); the outputs
        are overwritten by the next call."""
        for array, value in zip(self.inputs, args):
            if value is not None:
                array[...] = np.ravel(value, order="F")
        # bound anew each call (a few µs): through CasADi's HPIPM interface a second evaluation on
        # the same bindings returned the first one's solution (measured), the pointers moved
        self._bind()
        self._evaluate()
        return self.outputs

    def stats(self) -> dict:
        return self._buffer.stats()
