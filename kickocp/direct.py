"""The direct method end to end: config -> problem -> transcription -> Ipopt -> Result."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ._version import __version__
from .schema import ConfigError
from .integrators import ReferenceIntegrator
from .kicks import build_problem
from .nlp import NLPSolution
from .nlp_structure import (NEAR_START_OPTIONS, WARM_RESOLVE_DEFAULTS, WARM_START_OPTIONS, NLPStructure,  # noqa: F401
                            converged, fatrop_options, ipopt_options, warm_options)
from .problem import InitialGuess, OptimalControlProblem
from .result import Result
from .spec import RunSpec, as_spec
from .transcriptions import (DIRECT_METHODS, Transcription, Trajectory, guess_from_trajectory,  # noqa: F401
                             make_transcription)


def checked_init(init):
    """``init`` if it can start a solve: a Result (not a folder name) without NaN or inf in its
    trajectory (a failed solve's iterate may have them; Ipopt cannot start from it)."""
    if init is None:
        return None
    if not isinstance(init, Result):
        raise ConfigError(f"init must be a kickocp.Result (kickocp.load(folder) reads one), got {type(init).__name__}")
    for name in ("t", "state", "t_control", "control"):
        if name in init.arrays and not np.all(np.isfinite(init.arrays[name])):
            raise ConfigError(f"the initial result has non-finite values in its {name}: no start to solve from")
    return init


def guess_from_result(result: Result):
    a = checked_init(result).arrays
    traj = Trajectory(a["t"], a["state"], a["t_control"], a["control"], None, float(result.final_time))
    return guess_from_trajectory(traj)


def max_defect(problem: OptimalControlProblem, transcription: Transcription, traj: Trajectory,
               reference: ReferenceIntegrator | None = None) -> float:
    """Largest gap between each node and a tight CVODES integration of its interval."""
    reference = reference or ReferenceIntegrator(problem.dynamics, transcription.control_basis())
    h = traj.final_time / transcription.N
    ends = reference.intervals(traj.state[:-1], traj.interval_controls, h)
    return float(np.max(np.abs(ends - traj.state[1:])))


def boundary_residual(problem: OptimalControlProblem, traj: Trajectory, parameters=None) -> float:
    """Largest violation of the boundary sets, the terminal one at the ``parameters`` the NLP
    was solved with (default: the problem's own; a re-solve may have moved a target)."""
    return max(problem.initial.violation(traj.state[0]), problem.terminal.violation(traj.state[-1], parameters))


REFINE_RATIO = 4  # a coarse start pays from about 4x the coarse N (docs/direct.md)

# Config sections whose changes a re-solve takes as new NLP bounds (not parameters); a change in
# another section that only moves the problem's bounds (the athlete kicks' kick.final_time) is
# taken as new bounds too (NLPStructure.data_for decides).
BOUND_SECTIONS = ("bounds", "path")
# Config sections the NLP structure is built from (the transcription, the solvers): never data.
STRUCTURE_SECTIONS = ("method", "solver")
# Config sections only the certify stage reads (its thresholds): data, and no problem to re-derive.
CERTIFY_SECTIONS = ("verify",)


class DirectSolver:
    """The direct method for one problem structure: built once, solved as often as needed.

    The stages (kickocp.nlp_structure): ``structure`` (the NLP and its solvers, built once),
    ``data`` (:class:`kickocp.nlp.NLPData`: parameters, bounds, guess; what a re-solve changes),
    the solver call, :meth:`certify` and the report. ``solve()`` solves from the initial guess;
    ``solve(cost={"a": 1.1})`` changes parameters (``problem.parameters``: the weights, and the
    roundhouse kick's ``target``) and re-solves, warm-started from the last solution, rebuilding
    nothing; ``solve(bounds={"final_time": [0.1, 2.3]})`` (sections ``bounds`` and ``path``, and
    any key that moves only the problem's bounds, e.g. the athlete kicks' ``kick.final_time``)
    changes the NLP's bounds, which are solver inputs, likewise; ``verify`` thresholds are the
    certify stage's data. Changing anything else (N, the method, the model) needs a new
    DirectSolver. ``solve(warm=False)`` starts from the guess.
    """

    def __init__(self, config: RunSpec, init: Result | None = None,
                 problem: OptimalControlProblem | None = None, progress: bool = False, resolvable: bool = True,
                 guess: InitialGuess | None = None, near_start: bool = False):
        self.spec = as_spec(config)  # the run spec (kickocp.DirectSolver, the API, checks a config dict into one)
        t_build = time.perf_counter()
        self.problem = problem or build_problem(self.spec)
        self._given_guess = init is not None or guess is not None
        if self._given_guess:  # on a copy: a problem passed in stays as it was
            self.problem = dataclasses.replace(self.problem, guess=guess if guess is not None else guess_from_result(init))
        self.structure = NLPStructure(self.problem, self.spec.method, self.spec.solver, progress,
                                      resolvable, near_start)
        self.build_time = time.perf_counter() - t_build
        self.data = self.structure.data()
        self._given_problem = problem is not None
        self._last: NLPSolution | None = None
        self.solution: NLPSolution | None = None
        self._output_maps: dict = {}  # kickocp.direct._outputs' maps, reused by re-solves
        self._certifier = None  # kickocp.verify.Certifier, built on the first solve
        self.certificate = None  # the last solve's second-order certificate

    @property
    def nlp(self):
        return self.structure.nlp

    @property
    def config(self) -> dict:
        """The resolved config of :attr:`spec` (what a result saves)."""
        return self.spec.to_dict()

    @property
    def transcription(self) -> Transcription:
        return self.structure.transcription

    @property
    def solver_name(self) -> str:
        return self.structure.solver_name

    def update(self, **changes: dict):
        """Take parameter and bound changes into ``data`` (and ``config``); a change that is
        refused changes nothing. Rebuilds no structure."""
        if not changes:
            return
        cfg = self.spec.with_values(changes)  # validated like any config value (by the edge's validator)
        structural = [f"{section}.{key}" for section in STRUCTURE_SECTIONS for key in changes.get(section, {})]
        if structural:
            raise ConfigError(f"{', '.join(structural)}: changing it needs a new DirectSolver (the NLP structure is built from it)")
        known = self.problem.parameters
        flat = {f"{section}.{key}": cfg[section][key] for section, values in changes.items() for key in values
                if section not in BOUND_SECTIONS + CERTIFY_SECTIONS}
        taken = {k: v for k, v in flat.items() if k in known.names}
        bound_like = [k for k in flat if k not in known.names]
        p = self.data.p.copy()
        if taken:
            block = self.nlp.parameters["problem"]
            # Unchanged parameters keep the values of earlier re-solves, not the problem's originals.
            p[block.index] = known.updated({**known.as_dict(p[block.index]), **taken})
        data, problem = dataclasses.replace(self.data, p=p), self.problem
        if bound_like or any(section in BOUND_SECTIONS for section in changes):
            if self._given_problem:
                if bound_like:
                    known.updated({k: flat[k] for k in bound_like})  # raises: not a parameter, with the names
                raise ConfigError("bound changes re-derive the problem from the config: not with a problem passed in")
            problem, data = self._rebound(cfg, data, bound_like)
        self.data, self.problem, self.spec = data, problem, cfg

    def _rebound(self, cfg, data, keys):
        """The family's problem for ``cfg`` and the data of its bounds (and guess, unless this
        solver was given its own), on this structure. A key that changes more than bounds (a
        planar target, a mass) needs a new DirectSolver."""
        try:
            problem = build_problem(cfg)  # a change no problem takes (a planar target) fails here, with its reason
        except KeyError as exc:
            raise ConfigError(f"{exc.args[0]}: changing it needs a new DirectSolver") from None
        try:
            new = self.structure.data_for(problem, data)
        except ConfigError as exc:
            if keys:
                raise ConfigError(f"not a parameter of this problem and not a bound: {', '.join(keys)} (parameters: "
                                  f"{', '.join(self.problem.parameters.names)}): changing it needs a new DirectSolver") from None
            raise exc
        if self._given_guess:  # the guess this solver was built from, not the family's
            problem, new = dataclasses.replace(problem, guess=self.problem.guess), dataclasses.replace(new, x0=data.x0)
        return problem, new

    def restart(self, guess: InitialGuess) -> None:
        """Start the next solves from ``guess``: the problem's guess and the data's cold start as a
        DirectSolver built from it would have them, the structure (its solvers) kept; no warm
        start from what this solver solved before."""
        self.problem = dataclasses.replace(self.problem, guess=guess)
        self.data = dataclasses.replace(self.data, x0=self.structure.guess_for(self.problem))
        self._given_guess, self._last = True, None

    def _start(self, warm: bool, start: dict | None, cold_start: np.ndarray | None):
        """(start, warm solver?): the primal-dual point a solve starts from."""
        if cold_start is not None:
            return {"x0": cold_start}, False
        if start is not None and self.structure.resolvable:
            start = {"x0": np.asarray(start["x"], float), "lam_x0": np.asarray(start["lam_x"], float),
                     "lam_g0": np.asarray(start["lam_g"], float)}
            if start["x0"].shape != self.data.x0.shape:
                raise ConfigError(f"the warm start has {start['x0'].size} variables, this NLP {self.data.x0.size}")
            return start, True
        if warm and self._last is not None and self.structure.resolvable:
            return {"x0": self._last.x, "lam_x0": self._last.lam_x, "lam_g0": self._last.lam_g}, True
        return None, False

    def solve(self, warm: bool = True, start: dict | None = None, cold_start: np.ndarray | None = None,
              **changes) -> Result:
        """Solve; keyword sections (``cost={"a": 1.1}``) change parameters first.

        ``start`` (``{"x": ..., "lam_x": ..., "lam_g": ...}``, an earlier ``self.solution``'s
        arrays, perhaps another solver's of the same structure) warm-starts from exactly that
        primal-dual point instead of this solver's last solution: a re-solve that does not depend
        on what the solver solved before (kickocp.studies' continuation relies on it).
        ``cold_start``: a cold solve from these NLP variables (the saddle escape, kickocp.escape)."""
        self.update(**changes)
        begin, use_warm = self._start(warm, start, cold_start)
        solution, solve_time = self.structure.run(self.data, begin, use_warm)
        build_time, self.build_time = self.build_time, 0.0  # a re-solve builds nothing
        result = self.certify(self.report(solution, build_time, solve_time), solution)
        if "newton" in solution.stats and not result.solved:
            # The Newton re-solve's KKT point did not pass the checks (a saddle, a defect):
            # Ipopt from the same start decides, its time added to the Newton one's.
            tried = {**solution.stats["newton"], "failed_check": result.summary["message"],
                     "reason": "its point failed the checks"}
            solution, ipopt_time = self.structure.run(self.data, begin, use_warm, newton=False)
            solution.stats["newton_tried"] = tried
            result = self.certify(self.report(solution, build_time, solve_time + ipopt_time), solution)
        self.solution = solution  # the last solve's primal-dual point, converged or not
        if converged(solution.stats):
            self._last = solution
        return result

    @property
    def certifier(self):
        """The certify stage's checks for this NLP (:class:`kickocp.verify.Certifier`), built on
        first use; its CVODES integration of the returned motion serves the report's defect and
        the between-node check alike."""
        if self._certifier is None:
            from .verify import Certifier

            self._certifier = Certifier(self.problem, self.transcription, self.nlp)
        return self._certifier

    def report(self, solution: NLPSolution, build_time: float, solve_time: float) -> Result:
        """The Result of ``solution`` before it is certified (its status: the solver's word)."""
        traj = self.transcription.trajectory(solution)
        block = self.nlp.parameters["problem"]
        return _result(self.spec, self.problem, self.transcription, solution, traj, build_time, solve_time,
                       self.certifier.verifier.max_defect, self.data.p[block.index], self._output_maps)

    def certify(self, result: Result, solution: NLPSolution) -> Result:
        """The certify stage: cost re-evaluated, second-order certificate, verification of the
        returned trajectory against this solve's data; decides ``result.status``."""
        traj = self.transcription.trajectory(solution)
        result, self.certificate = self._certifier.apply(result, solution, traj, self.data, self.problem,
                                                         self.spec.verify, converged(solution.stats))
        return result


def solve(config: RunSpec, init: Result | None = None, problem: OptimalControlProblem | None = None,
          guess: InitialGuess | None = None, progress: bool = False) -> Result:
    """Solve the kick of ``config`` by the direct method (``method.name`` collocation or ms)
    and return a :class:`Result`. :func:`kickocp.solve` (:mod:`kickocp.methods`) dispatches on
    ``method.name``, the indirect method included; this is its direct entry.

    ``init`` starts from a previous result (any N or transcription), ``guess`` from an explicit
    :class:`InitialGuess` (e.g. the maximal-torus map, :mod:`kickocp.starts`). A solver that does not
    converge still returns a Result, with ``status == "failed"`` and the solver's message; its
    trajectory is the last iterate, kept for inspection, never a solution. ``progress`` shows
    Ipopt's iterations on one self-rewriting line of stderr. For repeated solves with changed
    weights, keep a :class:`DirectSolver`.
    """
    cfg = as_spec(config)
    init = checked_init(init)
    if cfg.method.name not in DIRECT_METHODS:
        raise ConfigError(f"method.name = {cfg.method.name!r} is not a direct method "
                          f"({', '.join(DIRECT_METHODS)}); kickocp.solve dispatches to every method")
    method = cfg.method
    coarse_N = method.refine_from
    # (Not with jit: the coarse NLP would be compiled too, for seconds, to save milliseconds.)
    if (init is None and guess is None and coarse_N and method.N >= REFINE_RATIO * coarse_N
            and not cfg.solver.jit):
        # The coarse solve is only a start: verified like any result, its mesh's defect against
        # verify.start_max_defect.
        coarse_cfg = cfg.with_values({"method": {"N": coarse_N}, "verify": {"max_defect": cfg.verify.start_max_defect}})
        coarse = DirectSolver(coarse_cfg, None, problem, progress, resolvable=False).solve()
        if coarse.solved:
            fine = DirectSolver(cfg, coarse, problem, progress, resolvable=False, near_start=True)
        else:  # the fine mesh starts from the guess, as without the coarse start
            fine = DirectSolver(cfg, None, problem, progress, resolvable=False)
        return _with_coarse_start(_escaped(fine, fine.solve()), coarse)
    if init is not None and guess is None:
        return _escaped(*_solve_from_init(cfg, init, problem, progress))
    solver = DirectSolver(cfg, init, problem, progress, resolvable=False, guess=guess)
    return _escaped(solver, solver.solve())


class ColdStarts:
    """Cold solves of one problem from several guesses on one DirectSolver (the NLP and its solver
    built once, for the first guess): each result bit for bit ``solve(config, problem=problem,
    guess=guess)``'s, the saddle escape included (a start strategy's starts,
    kickocp.athlete_starts). A guess needs no coarse start (``solve`` gives it none).

    A guess whose NLP point (its cold start ``x0``, bit for bit) is an earlier start's is not
    solved again: that start's result is returned and :attr:`repeats` names it (the same data,
    the same deterministic solve; e.g. two guesses whose t1 the time budget clips alike). A point
    equal only after Ipopt's own push into the bounds is solved again: Ipopt's gradient-based
    scaling is evaluated at the point as given."""

    def __init__(self, config: RunSpec, problem: OptimalControlProblem | None = None, progress: bool = False):
        self.spec, self.problem, self.progress = as_spec(config), problem, progress
        self.solver: DirectSolver | None = None
        self._solved: list[tuple[np.ndarray, str, Result]] = []  # (x0, label, result) of each start solved
        self.repeats: str | None = None  # the label of the earlier start the last guess repeated

    def solve(self, guess: InitialGuess, label: str = "") -> Result:
        if self.solver is None:
            self.solver = DirectSolver(self.spec, None, self.problem, self.progress, resolvable=False, guess=guess)
        else:
            self.solver.restart(guess)
        x0 = self.solver.data.x0
        earlier = next(((name, r) for x, name, r in self._solved if np.array_equal(x, x0)), None)
        self.repeats = earlier[0] if earlier else None
        if earlier:
            return earlier[1]
        result = _escaped(self.solver, self.solver.solve())
        self._solved.append((x0.copy(), label, result))
        return result


def primal_dual_start(init: Result, nlp) -> dict | None:
    """The NLP primal-dual point of ``init`` for ``nlp``, if ``init`` solved an NLP of the same
    structure (the same blocks, the same shapes: the same problem, method and N): the values and
    multipliers trajectory.npz stores for every block (results written before the values were
    stored: the guess ``nlp`` was built from, the init's trajectory). None otherwise (another N
    or method)."""
    x = nlp.guess.copy()
    saved_x = {name: init.arrays.get(f"variable:{name}") for name in nlp.variables}
    if all(v is not None and np.shape(v) == nlp.variables[n].shape and np.all(np.isfinite(v)) for n, v in saved_x.items()):
        for name, block in nlp.variables.items():
            x[block.index] = np.asarray(saved_x[name], float).ravel(order="F")
    lam_x, lam_g = np.zeros(nlp.guess.size), np.zeros(len(nlp.bounds()["lbg"]))
    for prefix, blocks, vector in (("bound_multiplier", nlp.variables, lam_x), ("multiplier", nlp.constraints, lam_g)):
        for name, block in blocks.items():
            saved = init.arrays.get(f"{prefix}:{name}")
            if saved is None or np.shape(saved) != block.shape or not np.all(np.isfinite(saved)):
                return None
            vector[block.index] = np.asarray(saved, float).ravel(order="F")
    return {"x": x, "lam_x": lam_x, "lam_g": lam_g}


def _solve_from_init(cfg, init, problem, progress):
    """``--init`` of a result of the same NLP: a primal-dual warm start (planar kick: 3 iterations,
    12 from its trajectory alone); otherwise, or if that does not converge, from its trajectory."""
    solver = DirectSolver(cfg, init, problem, progress, resolvable=True)
    start = primal_dual_start(init, solver.nlp) if init.summary.get("problem") == solver.problem.name else None
    result = solver.solve(start=start) if start is not None else solver.solve(warm=False)
    how = "primal-dual" if start is not None else "primal"
    if start is not None and not result.solved:  # the warm start's small barrier can stall where a cold one does not
        result, how = solver.solve(warm=False), "primal after primal-dual failed"
    result.summary["warm_start"] = how
    return solver, result


def _escaped(solver: "DirectSolver", result: Result) -> Result:
    """``result``, or where it is a saddle the minimum reached from it (kickocp.escape)."""
    from .escape import escapable, escape_saddles

    return escape_saddles(solver, result) if escapable(result) else result




def _with_coarse_start(result: Result, coarse: Result) -> Result:
    """The fine solve's result, its timings including the coarse solve (which it started from,
    when that solved)."""
    s, c = result.summary, coarse.summary
    s["build_time_s"] += c["build_time_s"]
    s["solve_time_s"] += c["solve_time_s"]
    s["coarse_start"] = {"N": c["N"], "status": c["status"], "iterations": c["iterations"], "cost": c["cost"],
                         "build_time_s": c["build_time_s"], "solve_time_s": c["solve_time_s"]}
    return result


def _plain(value):
    return [int(v) for v in value] if isinstance(value, (list, tuple)) else int(value)


def status_message(stats: dict) -> str:
    """Ipopt's return status; for fatrop, which returns a number, that number spelled out; for
    the Newton re-solve (kickocp.nlp_structure.NewtonResolve), its steps and KKT error."""
    if "newton" in stats:
        n = stats["newton"]
        return (f"Newton re-solve from the last solution: {'converged' if n['converged'] else 'not converged'} in "
                f"{n['steps']} step{'s' if n['steps'] != 1 else ''} (KKT error {n['kkt_error']:.1e})")
    if "fatrop" in stats:
        flag = stats["fatrop"].get("return_flag")
        return f"fatrop: {'converged' if converged(stats) else 'not converged'} (return flag {flag})"
    return stats.get("return_status", "unknown")


def _defect_of(problem, transcription, traj, defect, success: bool) -> float:
    """max_defect (``defect(traj)``, a Verifier's; default :func:`max_defect`), or NaN for a failed
    iterate CVODES cannot integrate (one that diverged towards overflow): the failed result is
    still kept. A solution it cannot integrate is a bug: raised."""
    try:
        return defect(traj) if defect is not None else max_defect(problem, transcription, traj)
    except RuntimeError:
        if success:
            raise
        return float("nan")


def _outputs(problem: OptimalControlProblem, states: np.ndarray, maps: dict | None = None) -> dict:
    """The problem's outputs at every node; ``maps`` keeps one function of them all, mapped over
    the nodes and evaluated on preallocated arrays (kickocp.nlp.Buffered: a DirectSolver's, built
    once, not on every re-solve; one call instead of one per output, without DM conversions)."""
    import casadi as ca

    from .nlp import Buffered

    if not problem.outputs:
        return {}
    maps = {} if maps is None else maps
    K = len(states)
    mapped = maps.get(("outputs", K))
    if mapped is None:
        X = ca.MX.sym("states", len(problem.state_names), K)
        mapped = maps[("outputs", K)] = Buffered(ca.Function(
            "outputs", [X], [ca.densify(fn.map(K)(X)) for fn in problem.outputs.values()]))
    values = mapped(np.asarray(states, float).T)
    return {name: v.reshape(-1, K, order="F").T.copy() for name, v in zip(problem.outputs, values)}


def _result(cfg, problem, transcription, solution, traj, build_time, solve_time, defect=None, parameters=None,
            output_maps: dict | None = None) -> Result:
    stats = solution.stats
    success = converged(stats)
    outputs = _outputs(problem, traj.state, output_maps)
    summary = {
        "status": "solved" if success else "failed",
        "message": status_message(stats),
        "cost": solution.objective,
        "final_time": traj.final_time,
        "boundary_residual": boundary_residual(problem, traj, parameters),
        "max_defect": _defect_of(problem, transcription, traj, defect, success),
        **({"max_unit_norm_error": transcription.unit_norm_error(solution)} if problem.rotor_blocks else {}),
        "iterations": int(stats.get("iter_count", -1)),
        "solve_time_s": solve_time,
        "build_time_s": build_time,
        "problem": problem.name,
        "method": transcription.name,
        "method_description": transcription.describe(),
        "solver": as_spec(cfg).solver.name,
        # A warm re-solve's Newton steps (kickocp.nlp_structure.NewtonResolve), or why Ipopt solved instead
        **({"newton": dict(stats["newton"])} if "newton" in stats else {}),
        **({"newton_tried": dict(stats["newton_tried"])} if "newton_tried" in stats else {}),
        # The stages fatrop detected (N, and per stage: states, controls, other constraints).
        **({"fatrop_structure": {key: _plain(stats[key]) for key in ("N", "nx", "nu", "ng")}} if "fatrop" in stats else {}),
        "N": transcription.N,
        "order": transcription.order,
        "config": cfg.to_dict() if isinstance(cfg, RunSpec) else cfg,
        "geometry": problem.geometry,  # what the views draw (kickocp.kicks.geometry)
        "kickocp_version": __version__,
    }
    arrays = {
        "t": traj.t,
        "state": traj.state,
        "t_control": traj.t_control,
        "control": traj.control,
        "interval_controls": traj.interval_controls,
        "state_names": np.array(problem.state_names),
        "control_names": np.array(problem.control_names),
        **outputs,
    }
    if problem.report is not None:  # a problem's own figures (the athlete kicks: toe speed, limit use)
        summary["kick"] = problem.report(arrays)
    for name in solution.nlp.constraints:
        arrays[f"multiplier:{name}"] = solution.multiplier(name)
    for name, block in solution.nlp.variables.items():  # multipliers of the variable bounds
        arrays[f"bound_multiplier:{name}"] = block.take(solution.lam_x)
        # and the values (collocation states too): --init of the same NLP restarts from exactly here
        arrays[f"variable:{name}"] = block.take(solution.x)
    return Result(summary, arrays)
