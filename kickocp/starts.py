"""Initial guesses that need a solve, and multi-start: the roundhouse kick's local optima.

* :func:`torus_guess` — thesis Eq. 3.1: solve the planar kick with the same parameters, method
  and N, then map it onto SO(3) x SO(2) (:func:`kickocp.kicks.roundhouse.torus_map`).
* :func:`multistart` — K deterministic starts (the torus map, geodesic lifts with and without a
  twist of the thigh about its own axis, seeded perturbations of both), each solved; the best is
  returned and the distinct optima are listed in its summary as ``local_optima``.
"""

from __future__ import annotations

import math

import numpy as np

from . import lie
from .kicks import build_problem
from .kicks.roundhouse import build_model, lift_guess, torus_map
from .problem import InitialGuess
from .result import Result, distinct_optima
from .methods import solve
from .schema import ConfigError
from .spec import RunSpec, as_spec


def planar_config(cfg: RunSpec) -> RunSpec:
    """The planar front kick with the roundhouse spec's parameters, cost, bounds and method
    (a spec from the edge, kickocp.config.build_spec: moving it to another family needs its checks)."""
    cfg = as_spec(cfg)
    if cfg.validator is None:
        raise ConfigError("the torus guess moves the run to the planar kick, which needs the run spec from the edge "
                          "(kickocp.build_spec(config)), not a config dict")
    # The planar kick has its own end pose (Eq. 3.1 maps it onto the target) and no thigh twist.
    planar = cfg.for_problem("planar_front_kick", drop_own=True)
    # The coarse start is tuned per kick (the roundhouse config's 15 costs the planar kick time).
    return planar.with_values({"method": {"refine_from": planar.default("method.refine_from")}})


class GuessFailed(RuntimeError):
    """The solve an initial guess needs did not converge; ``result`` is that failed solve."""

    def __init__(self, message: str, result: Result):
        super().__init__(message)
        self.result = result


def torus_guess(cfg: RunSpec, planar: Result | None = None) -> tuple[InitialGuess, Result]:
    """The Eq. 3.1 map of the planar optimum (solved here unless given); :class:`GuessFailed`
    if that planar solve failed (a failed iterate is no optimum to map)."""
    cfg = as_spec(cfg)
    planar = planar if planar is not None else solve(planar_config(cfg))
    if not planar.solved:
        raise GuessFailed(f"the planar kick behind the torus guess did not solve ({planar.summary['message']})", planar)
    a = planar.arrays
    guess = torus_map(build_model(cfg), cfg, a["t"], a["state"], a["velocities"], a["t_control"], a["control"])
    return guess, planar


def perturbed(guess: InitialGuess, rng: np.random.Generator, amplitude: float) -> InitialGuess:
    """The guess with its hip rotor turned by ``amplitude sin(π s)`` about a random body axis,
    its knee flexion and t1 scaled randomly; momenta and controls kept (a guess, not a motion)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    state = np.array(guess.state, float)
    for k, s in enumerate(guess.s):
        turn = lie.exp(axis * amplitude * math.sin(math.pi * s))
        state[k, 0:4] = np.asarray(lie.qmul(state[k, 0:4], turn)).ravel()
    state[:, 4] *= rng.uniform(0.5, 1.5)
    return InitialGuess(guess.s, state, guess.s_control, guess.control, guess.final_time * rng.uniform(0.8, 1.2))


def start_guesses(cfg: RunSpec, K: int, seed: int = 0):
    """The first K of: torus map, lift, lift twisted ±1 rad, then seeded perturbations."""
    cfg = as_spec(cfg)
    model = build_model(cfg)
    torus, _ = torus_guess(cfg)
    named = [("torus", torus), ("lift", lift_guess(model, cfg, twist=0.0)),
             ("lift+twist", lift_guess(model, cfg, twist=1.0)), ("lift-twist", lift_guess(model, cfg, twist=-1.0))]
    rng = np.random.default_rng(seed)
    k = 0
    while len(named) < K:
        base_name, base = named[k % 2]
        named.append((f"{base_name}~{k}", perturbed(base, rng, amplitude=0.6)))
        k += 1
    return named[:K]


def knee_rate_at_bound(cfg: RunSpec, rate: float) -> bool:
    """n(t1) on its bound n(t1) >= 0 (kickocp.kicks.library.knee_rate_at_the_end) to the
    verification's tolerance: Ipopt relaxes the bound by 1e-8, so a verified rate may be -1e-8."""
    cfg = as_spec(cfg)
    hard_straight = cfg.terminal.mode == "hard" and cfg.bounds.knee_angle[1] == 0.0
    return bool(hard_straight and abs(rate) <= cfg.verify.constraint_tol)


def multistart(cfg: RunSpec, K: int, seed: int = 0, log=None) -> Result:
    """Solve from K deterministic starts; return the cheapest solved result (or the first one
    if none solved) with ``starts`` and ``local_optima`` added to its summary. ``log(name,
    result)`` is called after each start (the CLI prints :func:`kickocp.report.start_line`)."""
    if int(K) != K or K < 1:
        raise ConfigError(f"--starts must be a positive integer (got {K})")
    cfg = as_spec(cfg)
    results, entries = [], []
    for name, guess in start_guesses(cfg, int(K), seed):
        result = solve(cfg, problem=build_problem(cfg), guess=guess)
        v = result.arrays["velocities"]
        entries.append({"start": name, "status": result.status, "cost": result.cost, "final_time": result.final_time,
                        "final_knee_rate": float(v[-1, -1]), "iterations": result.summary["iterations"],
                        "solve_time_s": result.summary["solve_time_s"],
                        "knee_rate_at_bound": knee_rate_at_bound(cfg, float(v[-1, -1]))})
        results.append(result)
        if log:
            log(name, result)
    solved = [i for i, r in enumerate(results) if r.solved]
    # The earliest start among those within rounding of the cheapest (ties are the same optimum).
    cheapest = min((results[i].cost for i in solved), default=None)
    best = next((i for i in solved if results[i].cost <= cheapest + 1e-9 * abs(cheapest)), 0)
    out = results[best]
    out.summary["starts"] = entries
    out.summary["best_start"] = entries[best]["start"]
    out.summary["local_optima"] = distinct_optima(entries)
    return out
