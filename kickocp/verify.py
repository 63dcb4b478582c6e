"""Verification: "solved" is a claim about the returned trajectory, checked on it.

The solver's own convergence test reads its internal iterate (bounds relaxed by Ipopt's
``bound_relax_factor``, constraint values of its scaled NLP). A result is "solved" only when the
solver converged *and* the variables it returned pass checks made on them here, each against a
``[verify]`` threshold (docs/direct.md, "What solved guarantees"):

* ``max_defect``: the largest gap between a node and a tight CVODES integration of its interval
  from the previous node under the returned controls (:func:`kickocp.direct.max_defect`): the
  trajectory follows the dynamics, independent of the transcription's own scheme;
* ``boundary_residual``: the start and end sets (:func:`kickocp.direct.boundary_residual`);
* ``bounds``: every variable (t1, node and collocation states, controls) within its bounds;
* ``constraints``: every inequality of the NLP (path constraints at the nodes, terminal
  constraints such as the knee rate n(t1) >= 0) evaluated on the returned variables;
* ``path_between_nodes``: the path constraints and state bounds at ``SAMPLES`` points inside
  every interval of the motion the returned controls produce from each node (the defect check's
  CVODES integration, its states read at those points: below);
* ``second_order``: not a saddle point (:mod:`kickocp.second_order`; a degenerate verdict passes,
  labelled: second order then certifies nothing either way).

Bound and constraint violations are relative to max(1, |bound|), as Ipopt relaxes them.
The cost reported is the objective re-evaluated on the returned variables (Ipopt's own value, at
its relaxed iterate, is kept as ``ipopt_objective``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from .integrators import ReferenceIntegrator
from .nlp import Buffered

# Between-node sampling: the motion inside each interval from its start node under the returned
# control polynomial, read at SAMPLES - 1 points inside it from the defect check's own CVODES
# integration (tol 1e-12; the last point is the interval's end, the defect). Integrating, not
# interpolating the transcription's own polynomial, makes the check the same for collocation,
# multiple shooting and the group-preserving variants (whose polynomials live in a chart), and
# it samples the motion the controls actually produce. One integration serves both checks: an
# RK4 sampler of its own (h/32) cost more than the defects' CVODES did (planar collocation
# N = 60: 7.6 ms against 0.8 ms more for CVODES's outputs inside the intervals), and 15 ms to build.
SAMPLES = 8
GRID = tuple(j / SAMPLES for j in range(1, SAMPLES + 1))


def _violation(values, lower, upper) -> float:
    """Largest violation of ``lower <= values <= upper``, relative to max(1, |bound|)."""
    values = np.asarray(values, float)
    if not values.size:
        return 0.0
    with np.errstate(invalid="ignore"):
        below = np.where(np.isfinite(lower), (lower - values) / np.maximum(1.0, np.abs(lower)), 0.0)
        above = np.where(np.isfinite(upper), (values - upper) / np.maximum(1.0, np.abs(upper)), 0.0)
    worst = np.fmax(below, above)
    if np.any(np.isnan(values)):
        return float("nan")
    return float(max(0.0, np.max(worst)))


class Verifier:
    """The checks for one NLP (its functions built once, reused by re-solves)."""

    def __init__(self, problem, transcription, nlp, reference: ReferenceIntegrator | None = None):
        d = nlp.problem_dict(evaluated_only=True)
        # on preallocated arrays (kickocp.nlp.Buffered): no DM conversions on every re-solve
        self._fg = Buffered(ca.Function("objective_and_constraints", [d["x"], d["p"]], [d["f"], d["g"]], ["x", "p"], ["f", "g"]))
        self.nlp, self.problem, self.N = nlp, problem, transcription.N
        self.reference = reference or ReferenceIntegrator(problem.dynamics, transcription.control_basis())
        self._motion_of = None  # (key, motion) of the last trajectory integrated: the two checks share it
        # each path constraint mapped over the N (SAMPLES - 1) samples once, not on every check
        samples = self.N * (SAMPLES - 1)
        self._path = [pc.function.map(samples) for pc in problem.path_constraints]
        self._fg_at = None  # (x, p, f, g) of the last evaluation: cost and constraints share it

    def _objective_and_constraints(self, x, p):
        last = self._fg_at
        if last is None or not (np.array_equal(last[0], x) and np.array_equal(last[1], p)):
            f, g = self._fg(x, p)
            last = self._fg_at = (np.array(x, float), np.array(p, float), float(f[0]), g.copy())
        return last[2], last[3]

    def motion(self, traj) -> tuple[np.ndarray, np.ndarray]:
        """States and controls of the motion from every node under the returned controls, at
        :data:`GRID` (arrays (N, SAMPLES, nx) and (N, SAMPLES, nu); the last point is the
        interval's end). Integrated once per trajectory: the defect and between-node checks
        read the same integration. CVODES's RuntimeError (a diverged iterate) propagates."""
        state = np.asarray(traj.state, float)
        coeffs = np.asarray(traj.interval_controls, float)
        key = (state.tobytes(), coeffs.tobytes(), float(traj.final_time))
        if self._motion_of is None or self._motion_of[0] != key:
            self._motion_of = None
            motion = self.reference.samples(state[:-1], coeffs, traj.final_time / self.N, GRID)
            self._motion_of = (key, motion)
        return self._motion_of[1]

    def max_defect(self, traj) -> float:
        """Largest gap between each node and a tight CVODES integration of its interval from the
        previous node (:func:`kickocp.direct.max_defect`, read off :meth:`motion`)."""
        states, _ = self.motion(traj)
        return float(np.max(np.abs(states[:, -1, :] - np.asarray(traj.state, float)[1:])))

    def cost(self, x, p) -> float:
        return self._objective_and_constraints(x, p)[0]

    def constraint_violation(self, x, p, bounds=None) -> float:
        """The NLP's inequality rows (equalities are the defect and boundary checks' business),
        against ``bounds`` (a re-solve's; default: the NLP's own)."""
        b = bounds if bounds is not None else self.nlp.bounds()
        g = self._objective_and_constraints(x, p)[1]
        inequality = b["lbg"] < b["ubg"]
        return _violation(g[inequality], b["lbg"][inequality], b["ubg"][inequality])

    def between_nodes(self, traj, problem=None) -> float:
        """Path constraints and state bounds on the sampled motion inside every interval, those of
        ``problem`` (a re-solve's, its bounds perhaps moved; default: the verifier's)."""
        problem = problem or self.problem
        sb = problem.state_bounds
        state_rows = np.flatnonzero(np.isfinite(sb.lower) | np.isfinite(sb.upper))
        if not self._path and not state_rows.size:
            return 0.0
        xs, us = self.motion(traj)  # the points inside the intervals: all but the last (the next node)
        states = xs[:, :-1, :].reshape(-1, xs.shape[2]).T  # nx x N (SAMPLES - 1)
        controls = us[:, :-1, :].reshape(-1, us.shape[2]).T
        worst = 0.0
        if state_rows.size:
            i = state_rows
            worst = max(worst, _violation(states[i], sb.lower[i][:, None], sb.upper[i][:, None]))
        for fn, box in zip(self._path, [pc.bounds for pc in problem.path_constraints]):
            args = (states, controls) if fn.n_in() == 2 else (states,)
            values = np.asarray(fn(*args))
            worst = max(worst, _violation(values, box.lower[:, None], box.upper[:, None]))
        return worst


def check(value, threshold) -> dict:
    ok = bool(np.isfinite(value) and value <= threshold)
    return {"value": value, "threshold": threshold, "pass": ok}


@dataclass(frozen=True)
class Check:
    """One check a method measured on its returned solution: its name, whether it passed, and
    the one line that says why not."""

    name: str
    passed: bool
    reason: str = ""


def certify(result, checks: list[Check], failure_message: Callable[[list[Check]], str]):
    """The certify stage, one for the direct and the indirect methods (DESIGN.md: certify is a
    stage, not a side effect of solving). ``result`` comes from a method's report stage, its
    status the solver's own word (``"solved"`` only when it converged: necessary, never
    sufficient); ``checks``: what the method measured on the solution it returned (the direct
    method's :class:`Certifier`, the indirect one's ``kickocp.indirect.verification``), in its
    order. A solved result with a failed check is failed, ``failure_message`` of the failed ones
    saying why. Returns ``result``."""
    failed = [c for c in checks if not c.passed]
    s = result.summary
    if s["status"] == "solved" and failed:
        s["status"], s["message"] = "failed", failure_message(failed)
    return result


def _all_failed(failed: list[Check]) -> str:
    return f"verification failed: {'; '.join(c.reason for c in failed)}"


REASONS = {"max_defect": "max defect", "boundary_residual": "boundary residual", "bounds": "bound violation",
           "constraints": "constraint violation", "path_between_nodes": "path violation between nodes"}


def verification(verifier: Verifier, settings: dict, solution, traj, parameters, summary: dict,
                 certificate=None, converged: bool = False, bounds=None, problem=None) -> dict:
    """Every check's value, threshold and pass, and the verdict ``passed``/``reason``;
    ``converged``: the solver's own verdict (its message is the summary's). ``bounds`` and
    ``problem``: the solve's NLP bounds and problem (a re-solve may have moved them; default: the
    verifier's own)."""
    b = bounds if bounds is not None else verifier.nlp.bounds()
    checks = {
        "solver": {"value": summary["message"], "pass": bool(converged)},
        "max_defect": check(summary["max_defect"], settings["max_defect"]),
        "boundary_residual": check(summary["boundary_residual"], settings["boundary_residual"]),
        "bounds": check(_violation(solution.x, b["lbx"], b["ubx"]), settings["constraint_tol"]),
        "constraints": check(verifier.constraint_violation(solution.x, parameters, b), settings["constraint_tol"]),
        "path_between_nodes": check(_safe(verifier.between_nodes, traj, problem), settings["path_tol"]),
    }
    if certificate is not None:
        checks["second_order"] = {"value": certificate.verdict, "pass": certificate.verdict != "saddle"}
    failed = [c for c in _checks(checks, certificate) if not c.passed]
    return {"passed": all(c["pass"] for c in checks.values()), "reason": "; ".join(c.reason for c in failed),
            "checks": checks}


def _checks(checks: dict, certificate=None) -> list[Check]:
    """The certify stage's checks of a direct solve's ``verification`` block (the solver's own
    verdict is the status already: not one of them)."""
    out = []
    for name, c in checks.items():
        if name == "solver":
            continue
        if c["pass"]:
            out.append(Check(name, True))
        elif name == "second_order":
            out.append(Check(name, False, f"a saddle point ({certificate.negative_directions} negative curvature direction"
                                          f"{'s' if certificate.negative_directions > 1 else ''}, min eigenvalue "
                                          f"{certificate.min_eigenvalue:.2e})"))
        else:
            out.append(Check(name, False, f"{REASONS[name]} {c['value']:.3g} > {c['threshold']:g}"))
    return out


def _safe(fn, *args) -> float:
    """NaN for an iterate the sampler cannot integrate (a diverged failed solve)."""
    try:
        return fn(*args)
    except RuntimeError:
        return float("nan")


class Certifier:
    """Cost re-evaluation, second-order certificate and verification of one NLP's solutions:
    decides a result's status (the hook of :class:`kickocp.direct.DirectSolver`)."""

    def __init__(self, problem, transcription, nlp, reference=None):
        self.verifier = Verifier(problem, transcription, nlp, reference)
        self.nlp = nlp
        self._derivatives = None
        self._structured = None  # kickocp.structured_certificate.StructuredCertifier, on the first certificate

    def certificate(self, solution, parameters, bounds, settings):
        """The structured certificate (KKT inertia, linear in N; its symbolic part built on the
        first call and reused by every re-solve), the dense one where that cannot decide."""
        from .second_order import LagrangianDerivatives, certificate, dynamics_split
        from .structured_certificate import StructuredCertifier, interval_groups
        from .threads import blas_threads

        if self._derivatives is None:
            derivatives = LagrangianDerivatives(self.nlp)
            self._derivatives = derivatives, dynamics_split(self.nlp)
            self._structured = StructuredCertifier(derivatives, interval_groups(self.nlp))
        derivatives, (dependent, determining) = self._derivatives
        x, lam_g, lam_x = solution.x, solution.lam_g, solution.lam_x

        def dense():
            return certificate(derivatives, x, parameters, lam_g, lam_x, bounds, settings["active_tol"],
                               settings["curvature_tol"], dependent, determining)

        with blas_threads():
            return self._structured.certificate(x, parameters, lam_g, lam_x, bounds, settings["active_tol"],
                                                settings["curvature_tol"], dense)

    def apply(self, result, solution, traj, data, problem, settings, converged: bool):
        """``result`` with its cost re-evaluated, ``second_order`` and ``verification`` added and
        its status decided (``converged``: the solver's own verdict), all at the solve's
        ``data`` (:class:`kickocp.nlp.NLPData`: parameters and bounds) and ``problem`` (its
        boxes); returns (result, certificate or None)."""
        parameters, bounds = data.p, data.bounds()
        s = result.summary
        s["ipopt_objective"] = solution.objective
        finite = bool(np.all(np.isfinite(solution.x)))
        s["cost"] = self.verifier.cost(solution.x, parameters) if finite else float("nan")
        cert = None
        if settings["second_order"]:
            if finite:
                try:
                    cert = self.certificate(solution, parameters, bounds, settings)
                except np.linalg.LinAlgError:
                    if converged:
                        raise
            s["second_order"] = cert.summary() if cert is not None else {"verdict": "not computed"}
        v = verification(self.verifier, settings, solution, traj, parameters, s, cert, converged, bounds, problem)
        s["verification"] = v
        return certify(result, _checks(v["checks"], cert), _all_failed), cert

