"""What an athlete kick hinges on: the optimum's sensitivity to every strength parameter.

By the envelope theorem the optimal cost's derivative with respect to a parameter p is the
Lagrangian's partial derivative at the optimum, no new solve: with CasADi's multipliers (λ_g of
the rows, λ_x of the variables' bounds, positive at an upper bound) the Lagrangian is
f + λ_gᵀ(g − b_g) + λ_xᵀ(x − b_x), b the bound each multiplier pushes against, so
dJ*/dp = ∂f/∂p + λ_gᵀ ∂g/∂p − λ_gᵀ ∂b_g/∂p − λ_xᵀ ∂b_x/∂p. In the activation formulation
(strength.formulation = "activation") the strength parameters, each direction's isometric
coefficient c (T0 = c M g H) and maximal speed ω_max, enter only the dynamics and the effort term;
in the torque formulation (the roundhouse configs') also the torque box (±T0: the bound terms)
and the torque-velocity rows τ/T0 + ω/ω_max ≤ 1 (in g). ∂/∂p is a central difference of the
Lagrangian at the fixed primal-dual point (the NLP rebuilt at p (1 ± 1e-4), no solve).

The headline figure's sensitivity is the cost's: max_speed's cost is −(toe speed) + ε ∫ effort
and min_time's t1 + ε ∫ effort, so per 1 % more strength the toe speed changes by −ΔJ and t1 by
ΔJ, up to the effort term's change (ε = 1e-3: measured below 1 % of ΔJ in the tests' re-solves).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .spec import RunSpec, as_spec
from .kicks.athlete import athlete_kick
from .kicks.athlete_limits import build_model, joints_of
from .models.anthropometry import STRENGTH
from .transcriptions import make_transcription

STEP = 1e-4  # relative step of the Lagrangian's central difference


def strength_parameters(cfg: RunSpec) -> list[tuple[str, str, float]]:
    """``(config key, kind, value)`` of every strength parameter the kick uses and has switched on."""
    spec = as_spec(cfg)
    s, column = spec.strength, 0 if spec.athlete.sex == "male" else 1
    out = []
    for j in joints_of(spec.problem):
        for direction in (j.positive, j.negative):
            out.append((f"{direction}_c", "isometric limit c", s[f"{direction}_c"] or STRENGTH[direction][column]))
            if s.velocity:
                out.append((f"{direction}_omega_max", "maximal speed omega_max", s[f"{direction}_omega_max"]))
    return out


def headline(cfg: RunSpec) -> tuple[str, str, float]:
    """``(summary kick key, unit, d figure / d cost)`` of the objective's headline figure."""
    k = as_spec(cfg).kick
    if k.objective == "max_speed":
        return ("toe_speed_along_strike" if k.strike_direction else "toe_speed_at_target"), "m/s", -1.0
    return "final_time", "s", 1.0


def lagrangian_derivatives(cfg: RunSpec, problem, solution, model=None) -> list[dict]:
    """Per strength parameter, the cost's change per 1 % more of it (envelope theorem). ``model``:
    the kick's model (its segments: no strength parameter changes them), built once for all."""
    cfg = as_spec(cfg)
    x, lam = np.asarray(solution.x, float), ca.DM(np.asarray(solution.lam_g, float))
    lam_g, lam_x = np.asarray(solution.lam_g, float), np.asarray(solution.lam_x, float)
    model = model if model is not None else build_model(cfg)
    transcription = make_transcription(cfg.method, problem, cfg.solver)  # the same mesh for every strength
    rows = []
    for key, kind, value in strength_parameters(cfg):
        lagrangian = []
        for sign in (1.0, -1.0):
            changed = cfg.with_values({"strength": {key: value * (1 + sign * STEP)}})
            p = athlete_kick(changed, guess=problem.guess, model=model)
            nlp = transcription.transcribe(p)
            d = nlp.problem_dict()
            f = ca.Function("lagrangian", [d["x"], d["p"]], [d["f"] + ca.dot(lam, ca.vec(d["g"]))])
            b = nlp.bounds()
            lagrangian.append(float(f(x, nlp.parameter_values)) - pushed(lam_g, b["lbg"], b["ubg"]) - pushed(lam_x, b["lbx"], b["ubx"]))
        rows.append({"parameter": f"strength.{key}", "kind": kind, "value": value,
                     "cost_per_percent": (lagrangian[0] - lagrangian[1]) / (2 * STEP) * 0.01})
    return rows


def pushed(multipliers, lower, upper) -> float:
    """λᵀb: each multiplier times the bound it pushes against (the upper where positive, the
    lower where negative; none where it is zero or that bound is infinite)."""
    m = np.asarray(multipliers, float)
    bound = np.where(m > 0, np.asarray(upper, float), np.where(m < 0, np.asarray(lower, float), 0.0))
    return float(np.dot(np.where(np.isfinite(bound), m, 0.0), np.where(np.isfinite(bound), bound, 0.0)))


def saved_solution(result, nlp):
    """The primal-dual point a result's trajectory.npz stores (``variable:``, ``multiplier:`` and
    ``bound_multiplier:`` of every block) as an NLP solution of ``nlp``; None where a block is missing."""
    from types import SimpleNamespace

    from .direct import primal_dual_start

    if any(f"variable:{name}" not in result.arrays for name in nlp.variables):
        return None
    start = primal_dual_start(result, nlp)
    return None if start is None else SimpleNamespace(**start)


def add_sensitivities(result, solution=None) -> None:
    """``summary["sensitivities"]`` of a solved athlete kick; ``solution`` its NLP solution
    (default: the primal-dual point the result stores)."""
    from .direct import guess_from_result

    cfg = as_spec(result.summary["config"]).with_values({"method": {"N": result.summary["N"]}})  # the finest level's mesh
    t0 = time.perf_counter()
    model = build_model(cfg)
    problem = athlete_kick(cfg, guess=guess_from_result(result), model=model)  # its guess: the result (no inverse kinematics)
    if solution is None:
        solution = saved_solution(result, make_transcription(cfg.method, problem, cfg.solver).transcribe(problem))
        if solution is None:
            return
    figure, unit, sign = headline(cfg)
    rows = lagrangian_derivatives(cfg, problem, solution, model)
    for row in rows:
        row["figure_per_percent"] = sign * row["cost_per_percent"]
    rows.sort(key=lambda r: -abs(r["figure_per_percent"]))
    result.summary["sensitivities"] = {
        "figure": figure, "unit": f"{unit} per 1 % more", "parameters": rows, "time_s": time.perf_counter() - t0,
        "method": "envelope theorem: the Lagrangian's derivative at the optimum (central difference, no solve)"}
