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

from .nlp import NLP, Buffered, NLPData, NLPSolution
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
    fatrop: its success flag with return flag 0 (it has no acceptable level). The Newton
    re-solve (:class:`NewtonResolve`): its KKT error at most ``solver.tol``."""
    if "newton" in stats:
        return bool(stats["newton"]["converged"])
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

    ``cold`` solves from a guess; a re-solve from a primal-dual point (``resolvable`` only) is
    first :attr:`newton` (:class:`NewtonResolve`, Ipopt's NLPs with the staged derivatives), then,
    where that returns nothing, ``warm`` (Ipopt with :data:`WARM_START_OPTIONS`, a second
    instance since Ipopt's options are fixed when it is built; built on first use). fatrop has
    no warm-start mode: its re-solver is the cold one, started from the last solution.
    """

    def __init__(self, problem: OptimalControlProblem, method: dict, solver_cfg: dict, progress: bool = False,
                 resolvable: bool = True, near_start: bool = False):
        self.problem = problem  # the problem the structure was built for (its functions, its layout)
        self.transcription: Transcription = make_transcription(method, problem, solver_cfg)
        self.nlp: NLP = self.transcription.transcribe(problem)
        self._method, self._solver_cfg = method, solver_cfg
        self.solver_name = solver_cfg["name"]
        self.monitor = None
        self.newton: NewtonResolve | None = None  # the warm re-solve's first try (Ipopt only)
        self.resolvable = resolvable
        self._warm, self._warm_options = None, None
        if self.solver_name == "fatrop":
            options = fatrop_options(solver_cfg, self.nlp.equality)
            if near_start:  # as for Ipopt below; fatrop takes the same mu_init
                options["fatrop"] = {**NEAR_START_OPTIONS, **options["fatrop"]}
            self.cold = self._build(options)
            self._warm = self.cold if resolvable else None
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
        # Built on first use (:attr:`warm`): a warm re-solve tries Newton first.
        self._warm_options = warm_options(options) if resolvable else None
        # A warm re-solve tries Newton's method first (Ipopt where it returns nothing); not with
        # jit (its functions are not compiled) or without the staged derivatives.
        if resolvable and not solver_cfg["jit"] and self.nlp.derivatives(solver_cfg["threads"]) is not None:
            self.newton = NewtonResolve(self.nlp, solver_cfg["tol"], solver_cfg["threads"])

    def _build(self, options):
        label = {"ipopt": "Ipopt"}.get(self.solver_name, self.solver_name)
        try:
            return self.nlp.solver(options, self.solver_name, self._solver_cfg["threads"])
        except RuntimeError as exc:
            # Ipopt checks its options here; fatrop's structure detection runs here too.
            raise ConfigError(f"{label} rejected the problem or its options: {last_line(exc)}") from None

    @property
    def warm(self):
        """The warm Ipopt (None unless ``resolvable``), built on first use: a warm re-solve
        tries :attr:`newton` first, so a study whose re-solves all converge by Newton never
        builds it (planar N = 60: 20 ms less in each worker's build)."""
        if self._warm is None and self._warm_options is not None:
            self._warm = self._build(self._warm_options)
        return self._warm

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

    def run(self, data: NLPData, start: dict | None = None, warm: bool = False,
            newton: bool = True) -> tuple[NLPSolution, float]:
        """One solve on ``data`` from ``start`` (cold from ``data.x0`` without one); returns the
        solution and the solver's wall time (s). A warm one tries :attr:`newton` first (unless
        ``newton`` is False); where that returns nothing, Ipopt solves from the same start, its
        stats saying what the Newton re-solve did (``newton_tried``) and its time included."""
        import time

        t = time.perf_counter()
        tried = None
        if warm and newton and self.newton is not None and start is not None and "lam_g0" in start:
            solution, tried = self.newton.solve(data, start)
            if solution is not None:
                return solution, time.perf_counter() - t
        solver = self.warm if warm and self.warm is not None else self.cold
        try:
            out = solver(**data.arguments(start))
        except RuntimeError as exc:
            if "option not supported" in str(exc):  # fatrop reads its options only when it solves
                raise ConfigError(f"fatrop rejected the solver options: {last_line(exc)}") from None
            raise
        elapsed = time.perf_counter() - t
        if self.monitor is not None:
            self.monitor.finish()
        stats = solver.stats()
        if tried is not None:
            stats["newton_tried"] = tried["newton"]
        solution = NLPSolution(self.nlp, np.asarray(out["x"]).ravel(), np.asarray(out["lam_x"]).ravel(),
                               np.asarray(out["lam_g"]).ravel(), float(out["f"]), stats)
        return solution, elapsed


# The Newton re-solve's regularisation: λ⁺ = λ + ρ (A dx - r) solves the KKT system with -I/ρ in
# its multiplier block, ρ this times |H| / |A|² (row sums, rows scaled to unit length). So large
# that one solve per step is exact to well below the solver's tolerance (measured, planar N = 60:
# 1e4 needed 4 steps, the same residuals to 1e-13 in 3 from 1e6 with two solves a step, from 1e8
# with one); the KKT residual is evaluated exactly every step, so the regularisation can slow
# the convergence, never move the point it converges to.
NEWTON_PENALTY = 1e8
NEWTON_MAX_STEPS = 6


class NewtonResolve:
    """A warm re-solve without Ipopt: Newton's method on the KKT conditions of the NLP with the
    active set of the start (an SQP step whose QP keeps that active set is this step).

    From a primal-dual point (the last solution), the active set is the certificates' one
    (:func:`kickocp.implied_bounds.active_set`: equalities, strongly active rows and bounds, the
    implied bounds set aside); its rows are imposed as equalities at their bound, its bounds fix
    their variables, every other multiplier is zero. Each step solves the Newton system with the
    exact Lagrangian Hessian, ``H dx + Aᵀ λ⁺ = -∇f``, ``A dx = b - g(x)``, through the augmented
    Hessian ``H + ρ AᵀA`` (positive definite at a strict local minimum for ρ large: one sparse
    LDLᵀ without pivoting, CasADi's ``ldl``, whose ordering is computed once). It returns a
    solution only where, at the returned point, every constraint row and bound holds to ``tol``,
    the gradient of the Lagrangian vanishes to ``tol`` on the free variables, and every active
    inequality's multiplier has its sign: a KKT point of the NLP to ``tol`` with exact
    complementarity. Otherwise (the active set changed, no convergence in
    :data:`NEWTON_MAX_STEPS`, the error not halving) it returns None and the caller re-solves by
    Ipopt. The returned point is then checked and certified like any other (kickocp.verify).
    """

    def __init__(self, nlp: NLP, tol: float, threads: int = 1):
        import casadi as ca

        derivatives = nlp.derivatives(threads)  # Ipopt's (built once per thread count)
        if derivatives is None:
            raise ValueError("the Newton re-solve needs the NLP's interval-by-interval derivatives")
        self.nlp, self.tol = nlp, tol
        n, ng, npar = nlp.guess.size, len(nlp.bounds()["lbg"]), nlp.parameter_values.size
        x, p, lam = ca.MX.sym("x", n), ca.MX.sym("p", npar), ca.MX.sym("lam_g", ng)
        g, J = derivatives.jac_g(x, p)
        f, gf = derivatives.grad_f(x, p)
        self._jac_triplets = tuple(np.asarray(v, int) for v in J.sparsity().get_triplet())
        self._jac_shape = ca.DM(J.sparsity(), 0.0)  # what active_set reads J's size from (its values: the triplets)
        grad = gf + ca.mtimes(J.T, lam)
        # Both functions evaluated on preallocated arrays (kickocp.nlp.Buffered): a CasADi call's
        # conversions of its arguments and results took a fifth of the step (planar N = 60: the
        # KKT values 1.29 -> 0.93 ms a call)
        self._kkt = Buffered(ca.Function("newton_kkt", [x, p, lam], [g, J.nz[:], f, grad]))
        jnz, gv, gradv = ca.MX.sym("jac_g_nz", J.nnz()), ca.MX.sym("g", ng), ca.MX.sym("grad", n)
        free = ca.MX.sym("free", n)
        active, target = ca.MX.sym("active", ng), ca.MX.sym("target", ng)
        # M = H + ρ AᵀA on the free variables (+1 on the fixed ones' diagonal), built on the
        # nonzeros: masks and the symmetric H by index maps, not diagonal matrix products
        hsp = derivatives.hess_lag.sparsity_out(0)
        hr, hc = (np.asarray(v, int) for v in hsp.get_triplet())
        full = (hsp + hsp.T)
        fr, fc = (np.asarray(v, int) for v in full.get_triplet())
        # each entry of the full pattern: the upper triangle's nonzero it mirrors (by its key)
        upper = hr.astype(np.int64) * n + hc
        order = np.argsort(upper)
        wanted = np.minimum(fr, fc).astype(np.int64) * n + np.maximum(fr, fc)
        mirror = order[np.searchsorted(upper, wanted, sorter=order)].tolist()
        hnz = derivatives.hess_lag(x, p, 1.0, lam).nz[:]
        Hm = ca.MX(full, hnz[mirror] * free[fr.tolist()] * free[fc.tolist()])
        jr, jc = self._jac_triplets
        # An entry of rounding size (a Radau end-point row's weights, 1e-16, on the other states)
        # is no coupling: scaled to unit length, such a row would impose a spurious constraint
        # (as the certificate, kickocp.structured_certificate.ZERO_ROW)
        significant = ca.fabs(jnz) > 1e-14 * ca.fmax(1, ca.mmax(ca.fabs(jnz)))
        scaled = jnz * significant * active[jr.tolist()] * free[jc.tolist()]
        length = ca.sqrt(ca.sum2(ca.MX(J.sparsity(), scaled * scaled)))
        scale = ca.if_else(length > 0, 1 / ca.fmax(length, 1e-300), 0)
        A = ca.MX(J.sparsity(), scaled * scale[jr.tolist()])
        h_scale = ca.fmax(ca.mmax(ca.sum2(ca.fabs(Hm))), 1e-300)
        a_scale = ca.fmax(ca.mmax(ca.sum2(ca.fabs(A))) * ca.mmax(ca.sum1(ca.fabs(A))), 1e-300)
        rho = NEWTON_PENALTY * h_scale / a_scale
        M = Hm + rho * ca.mtimes(A.T, A) + ca.diag(1 - free)
        r = scale * active * (target - gv)  # the active rows' residuals, scaled
        self._ldl = ca.Linsol("newton_augmented_hessian", "ldl", M.sparsity())
        dx = self._ldl.solve(M, -free * gradv + rho * ca.mtimes(A.T, r))
        # λ⁺ = λ + ρ (A dx - r), unscaled; rows with no free entry keep their λ
        lam_next = active * (lam + scale * rho * (ca.mtimes(A, dx) - r))
        self._step = Buffered(ca.Function("newton_step", [x, p, lam, jnz, gv, gradv, free, active, target],
                                          [x + free * dx, lam_next]))

    def _implied(self, jv: np.ndarray, rows: np.ndarray, fixed: np.ndarray) -> np.ndarray:
        """Bound-fixed variables the active equality rows fix anyway: where two active rows fix
        one and the same free variable alone once the fixed ones are eliminated (the planar
        kick's terminal knee angle: its own row, and the continuity row from the Radau end point
        at its bound), the fixed variables of those rows. Their bounds are set aside (the rows
        keep them there): otherwise the rows are dependent, their multipliers not unique, and
        the bound's multiplier may come out with the wrong sign at a KKT point."""
        r, c = self._jac_triplets
        significant = (np.abs(jv) > 1e-14 * max(1.0, float(np.max(np.abs(jv), initial=0.0)))) & rows[r]
        on_free = significant & ~fixed[c]
        count = np.bincount(r[on_free], minlength=rows.size)
        single = on_free & (count[r] == 1)
        per_column = np.bincount(c[single], minlength=fixed.size)
        dependent = np.zeros(rows.size, bool)
        dependent[r[single & (per_column[c] > 1)]] = True
        implied = np.zeros(fixed.size, bool)
        implied[c[significant & fixed[c] & dependent[r]]] = True
        return implied

    def solve(self, data: NLPData, start: dict, active_tol: float = 1e-6):
        """(solution or None, its stats): from ``start`` (``x0``, ``lam_x0``, ``lam_g0``) on ``data``."""
        from .implied_bounds import active_set

        b = data.bounds()
        lbx, ubx, lbg, ubg = (np.asarray(b[k], float) for k in ("lbx", "ubx", "lbg", "ubg"))
        x = np.array(start["x0"], float)
        lam = np.array(start["lam_g0"], float)
        g, jv, f, grad = self._kkt(x, data.p, lam)
        rows, _, fixed, _ = active_set(self._jac_shape, g, x, lam, start["lam_x0"], b, active_tol, (*self._jac_triplets, jv))
        fixed = fixed & ~self._implied(jv, rows, fixed)
        equal = lbg == ubg
        lower = rows & ~equal & (np.abs(g - np.where(np.isfinite(lbg), lbg, np.inf)) <=
                                 np.abs(np.where(np.isfinite(ubg), ubg, np.inf) - g))
        upper = rows & ~equal & ~lower
        target = np.where(equal | lower, np.where(np.isfinite(lbg), lbg, 0.0), np.where(np.isfinite(ubg), ubg, 0.0))
        fixed_lower = fixed & (np.abs(x - np.where(np.isfinite(lbx), lbx, np.inf)) <=
                               np.abs(np.where(np.isfinite(ubx), ubx, np.inf) - x))
        fixed_upper = fixed & ~fixed_lower
        free_f, active_f = (~fixed).astype(float), rows.astype(float)
        # (the start's row multipliers outside the active set: zero, as the step's λ⁺ are)
        lam = lam * active_f
        dropped = np.asarray(start["lam_g0"], float) - lam
        if np.any(dropped):  # ∇L with those multipliers: ∇f + Jᵀλ less the dropped rows' share
            r, c = self._jac_triplets
            grad = grad - np.bincount(c, jv * dropped[r], minlength=grad.size)
        last, report = np.inf, {"active_rows": int(rows.sum()), "active_bounds": int(fixed.sum())}
        for steps in range(NEWTON_MAX_STEPS + 1):
            if steps:
                try:
                    g, jv, f, grad = self._kkt(x, data.p, lam)
                except RuntimeError:  # a step so wild that the functions fail there: Ipopt decides
                    return None, {"newton": {"converged": False, **report, "steps": steps, "kkt_error": float("nan"),
                                             "reason": "the functions failed to evaluate at a step"}}
            with np.errstate(invalid="ignore"):
                primal = max(float(np.max(np.fmax(lbg - g, g - ubg), initial=0.0)),
                             float(np.max(np.fmax(lbx - x, x - ubx), initial=0.0)))
            error = max(primal, float(np.max(np.abs(grad[~fixed]), initial=0.0)))
            # Lagrangian f + λᵀg + λₓᵀx, λₓ = -∇L on the fixed variables: λ ≤ 0 at a lower bound, ≥ 0 at an upper one
            wrong = max(float(np.max(lam[lower], initial=0.0)), float(np.max(-lam[upper], initial=0.0)),
                        float(np.max(-grad[fixed_lower], initial=0.0)), float(np.max(grad[fixed_upper], initial=0.0)))
            report.update(steps=steps, kkt_error=error, wrong_sign=wrong)
            # Not converging, or a multiplier across zero by more than the iterate's error (the
            # active set changed): Ipopt decides
            if not np.isfinite(error) or error > 0.5 * last or wrong > max(100 * error, self.tol):
                reason = ("a multiplier changed sign: the active set changed" if wrong > max(100 * error, self.tol)
                          else "the KKT error did not halve")
                return None, {"newton": {"converged": False, **report, "reason": reason}}
            if error <= self.tol:
                break
            last = error
            if steps == NEWTON_MAX_STEPS:
                return None, {"newton": {"converged": False, **report, "reason": f"not converged in {steps} steps"}}
            x, lam = (v.copy() for v in self._step(x, data.p, lam, jv, g, grad, free_f, active_f, target))
        grad = grad.copy()
        stats = {"newton": {"converged": True, **report}, "iter_count": steps, "success": True}
        # within the bounds as given (as Ipopt's honor_original_bounds): a variable an equality
        # row keeps at its bound may sit a rounding error outside it
        x = np.clip(x, lbx, ubx)
        return NLPSolution(self.nlp, x, np.where(fixed, -grad, 0.0), lam, float(f[0]), stats), stats
