"""The NLP structure of the direct method, built once: transcription, symbolic NLP, solvers.

The stages of a direct solve (docs/direct.md; crocoddyl separates model, data and solver alike):

* the frozen :class:`~kickocp.problem.OptimalControlProblem`;
* :class:`NLPStructure` (here): the transcription's NLP, its derivative Functions and the built
  CasADi solvers (Ipopt cold and warm, or fatrop), expensive, built once;
* :class:`~kickocp.nlp.NLPData`: what a re-solve changes (parameters, bounds, the guess), updated
  in place, never rebuilding the structure;
* the solver call (:meth:`NLPStructure.run`), returning a :class:`~kickocp.nlp.NLPSolution`;
* certify (:class:`kickocp.verify.Certifier`) and the report (:mod:`kickocp.direct`).

A bound change is data where the structure allows it: :meth:`NLPStructure.data_for` takes the
bounds and guess of another problem with the same functions and the same NLP layout (the family
rebuilt for new bounds, e.g. ``bounds.final_time`` or the athlete kicks' ``kick.final_time``).
"""

from __future__ import annotations

import numpy as np

from .nlp import NLP, NLPData, NLPSolution
from .problem import OptimalControlProblem
from .schema import ConfigError
from .transcriptions import Transcription, make_transcription


def _jit_options() -> dict:
    """CasADi's just-in-time C compilation of the NLP functions (measured in docs/direct.md)."""
    import shutil

    if shutil.which("cc") is None and shutil.which("gcc") is None:
        raise ConfigError("solver.jit = true needs a C compiler (cc or gcc) on the PATH")
    return {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"], "verbose": False}}


def ipopt_options(solver_cfg: dict) -> dict:
    ipopt = {"max_iter": solver_cfg["max_iter"], "tol": solver_cfg["tol"], "print_level": solver_cfg["print_level"],
             "sb": "yes", "hessian_approximation": "exact",
             # Ipopt relaxes bounds by 1e-8 internally; return iterates inside the bounds as given.
             "honor_original_bounds": "yes"}
    ipopt.update(solver_cfg["ipopt"])
    return {"ipopt": ipopt, "print_time": False, **(_jit_options() if solver_cfg["jit"] else {})}


def fatrop_options(solver_cfg: dict, equality: list[bool]) -> dict:
    """fatrop through CasADi: the structure (N, nx, nu, ng per stage) detected from the stage-wise
    NLP's Jacobian, which needs each constraint row flagged equality or not (``equality``).

    fatrop has no ``acceptable`` level and no warm-start options (CasADi 3.8.2 refuses
    ``acceptable_tol``, ``warm_start_init_point``, ``mu_strategy``); its options go in
    ``solver.fatrop``. print_level 0 is silent, higher levels print fatrop's iterations.
    """
    fatrop = {"tol": solver_cfg["tol"], "max_iter": solver_cfg["max_iter"], "print_level": solver_cfg["print_level"]}
    fatrop.update(solver_cfg["fatrop"])
    return {"fatrop": fatrop, "structure_detection": "auto", "equality": list(equality), "print_time": False,
            **(_jit_options() if solver_cfg["jit"] else {})}


# Warm re-solves start next to the last solution: a small barrier parameter (kept fixed:
# monotone) and small bound pushes keep Ipopt from first walking away from it. Measured on the
# planar kick, a 10 % weight change: 3 iterations, against 13 from the same start without them
# and 14 for a cold solve.
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "mu_strategy": "monotone", "mu_init": 1e-7,
                      "warm_start_bound_push": 1e-8, "warm_start_mult_bound_push": 1e-8,
                      "warm_start_slack_bound_push": 1e-8}
# In 3 iterations Ipopt's fixed costs weigh: MUMPS analyses the KKT matrix on every call (CasADi
# starts Ipopt afresh each time), and the QAMD ordering without MUMPS's scaling passes does that
# about 2.5 ms faster; no NLP scaling saves the scaling evaluations at the start (the planar and
# roundhouse kicks' gradient-based factors are 1 anyway, and without scaling Ipopt's tolerance
# applies to the unscaled NLP: never looser). Same iterates to 1e-14, re-solves 15 % faster
# (planar N = 60: 15.7 -> 12.5 ms in Ipopt). Options in ``solver.ipopt`` override these.
WARM_RESOLVE_DEFAULTS = {"mumps_pivot_order": 6, "mumps_scaling": 0, "mumps_permuting_scaling": 0,
                         "nlp_scaling_method": "none"}

# A start from the solution of the same problem on a coarser mesh is already next to the
# optimum: a small initial barrier parameter keeps Ipopt there instead of first pushing the
# iterate into the interior (measured, planar Radau-3, N = 480: 10 iterations instead of 22).
NEAR_START_OPTIONS = {"mu_init": 1e-5}


def warm_options(options: dict) -> dict:
    """The re-solver's options: the cold solver's, with the warm start on top. The user's
    ``solver.ipopt`` overrides the re-solve defaults, not the warm start itself."""
    return dict(options, ipopt={**WARM_RESOLVE_DEFAULTS, **options["ipopt"], **WARM_START_OPTIONS})


def last_line(exc: Exception) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else type(exc).__name__


def converged(stats: dict) -> bool:
    """The solver's own full convergence only. Ipopt: "Solved_To_Acceptable_Level" (looser
    tolerances) is reported as failed, with that message, rather than passed off as a solution.
    fatrop: its success flag with return flag 0 (it has no acceptable level)."""
    if "fatrop" in stats:
        return bool(stats.get("success")) and stats["fatrop"].get("return_flag") == 0
    return bool(stats.get("success")) and stats.get("return_status") == "Solve_Succeeded"


def _functions(problem: OptimalControlProblem) -> list:
    """Every CasADi Function of ``problem`` that its NLP is built from, in a fixed order: the
    versions that take the parameters as an input (a problem built at other parameter values,
    a weight changed by an earlier re-solve, has the same ones), and the parameters' names and
    sizes."""
    fns = [problem.dynamics, problem.initial.residual, *(problem.with_parameters(name) for name in
                                                           ("running_cost", "terminal_cost", "terminal_residual"))]
    fns += [pc.function for pc in problem.path_constraints + problem.terminal_constraints]
    return [f.serialize() for f in fns] + [problem.parameters.names, problem.parameters.size]


def _layout(nlp: NLP):
    return ({k: b.shape for k, b in nlp.variables.items()}, {k: b.shape for k, b in nlp.constraints.items()},
            {k: b.shape for k, b in nlp.parameters.items()})


class NLPStructure:
    """The transcribed NLP of one problem and the solvers built on it (built once).

    ``cold`` solves from a guess; ``warm`` (Ipopt with :data:`WARM_START_OPTIONS`, a second
    instance since Ipopt's options are fixed when it is built; None unless ``resolvable``)
    re-solves from a primal-dual point. fatrop has no warm-start mode: its re-solver is the cold
    one, started from the last solution.
    """

    def __init__(self, problem: OptimalControlProblem, method: dict, solver_cfg: dict, progress: bool = False,
                 resolvable: bool = True, near_start: bool = False):
        self.problem = problem  # the problem the structure was built for (its functions, its layout)
        self.transcription: Transcription = make_transcription(method, problem, solver_cfg)
        self.nlp: NLP = self.transcription.transcribe(problem)
        self._method, self._solver_cfg = method, solver_cfg
        self.solver_name = solver_cfg["name"]
        self.monitor = None
        if self.solver_name == "fatrop":
            options = fatrop_options(solver_cfg, self.nlp.equality)
            if near_start:  # as for Ipopt below; fatrop takes the same mu_init
                options["fatrop"] = {**NEAR_START_OPTIONS, **options["fatrop"]}
            self.cold = self._build(options)
            self.warm = self.cold if resolvable else None
            return
        options = ipopt_options(solver_cfg)
        if near_start:  # the start solved this problem on a coarser mesh; the user's options win
            options["ipopt"] = {**NEAR_START_OPTIONS, **options["ipopt"]}
        if progress:
            from .progress import IpoptProgress

            b = self.nlp.bounds()
            self.monitor = IpoptProgress(len(self.nlp.guess), len(b["lbg"]), len(self.nlp.parameter_values),
                                         b["lbg"], b["ubg"], f"{problem.name} N={self.transcription.N}")
            options["iteration_callback"] = self.monitor
        self.cold = self._build(options)
        # The re-solver shares the NLP's interval-by-interval derivatives (kickocp.derivatives),
        # so it is cheap to build, except with jit (compiled again) or where those do not apply.
        self.warm = self._build(warm_options(options)) if resolvable else None

    def _build(self, options):
        label = {"ipopt": "Ipopt"}.get(self.solver_name, self.solver_name)
        try:
            return self.nlp.solver(options, self.solver_name, self._solver_cfg["threads"])
        except RuntimeError as exc:
            # Ipopt checks its options here; fatrop's structure detection runs here too.
            raise ConfigError(f"{label} rejected the problem or its options: {last_line(exc)}") from None

    def data(self) -> NLPData:
        """The data the structure was built with (parameters, bounds, guess)."""
        return NLPData.of(self.nlp)

    def guess_for(self, problem: OptimalControlProblem) -> np.ndarray:
        """The NLP point ``problem``'s guess transcribes to, ``problem`` one of this structure (its
        guess aside): bit for bit the cold start of a structure built from it, no solver built."""
        return make_transcription(self._method, problem, self._solver_cfg).transcribe(problem).guess

    def data_for(self, problem: OptimalControlProblem, data: NLPData) -> NLPData:
        """``data`` with the bounds and the guess of ``problem``, a problem of this structure (the
        same functions, the same NLP blocks) that differs in its bounds; the parameters stay.
        Refused (ConfigError) where the NLP would differ: a bound that adds a constraint (an
        infinite path bound made finite), or, with fatrop, one that makes a row an equality or
        undoes one (fatrop is built with the equality flags)."""
        if _functions(problem) != _functions(self.problem) or problem.rotor_blocks != self.problem.rotor_blocks:
            raise ConfigError("this change alters the problem's functions, not only its bounds: it needs a new DirectSolver")
        nlp = make_transcription(self._method, problem, self._solver_cfg).transcribe(problem)
        if _layout(nlp) != _layout(self.nlp) or (self.solver_name == "fatrop" and nlp.equality != self.nlp.equality):
            raise ConfigError("this bound change adds or removes constraints: it needs a new DirectSolver")
        return NLPData(p=data.p, x0=nlp.guess, **nlp.bounds())

    def run(self, data: NLPData, start: dict | None = None, warm: bool = False) -> tuple[NLPSolution, float]:
        """One solver call on ``data`` from ``start`` (cold from ``data.x0`` without one); returns
        the solution and the solver's wall time (s)."""
        import time

        solver = self.warm if warm and self.warm is not None else self.cold
        t = time.perf_counter()
        try:
            out = solver(**data.arguments(start))
        except RuntimeError as exc:
            if "option not supported" in str(exc):  # fatrop reads its options only when it solves
                raise ConfigError(f"fatrop rejected the solver options: {last_line(exc)}") from None
            raise
        elapsed = time.perf_counter() - t
        if self.monitor is not None:
            self.monitor.finish()
        solution = NLPSolution(self.nlp, np.asarray(out["x"]).ravel(), np.asarray(out["lam_x"]).ravel(),
                               np.asarray(out["lam_g"]).ravel(), float(out["f"]), solver.stats())
        return solution, elapsed
