"""From a config to what every closed-loop run shares (:class:`~kickocp.replan.loop.Setup`).

The first plan is the offline optimum: the athlete kick solved by kickocp's direct method on the
config's ``[method]`` mesh (coarse), moved onto the re-planning NLP's grid and polished there by
Ipopt, so that the loop starts at a KKT point of the very NLP the controller iterates on.
"""

from __future__ import annotations

import numpy as np

from ..spec import RunSpec, as_spec
from ..kicks import build_problem
from ..schema import ConfigError
from ..direct import solve
from .envelope import EnvelopeProjection
from .loop import Plant, Setup
from .ocp import ReplanNLP
from .reach import Workspace
from .rti import FullResolve, RTIController

KICKS = ("athlete_front_kick", "athlete_roundhouse_kick")


class SetupFailed(RuntimeError):
    """The offline plan could not be found: there is nothing to re-plan from."""


def grid_plan(nlp: ReplanNLP, result) -> np.ndarray:
    """A solved Result on the NLP's grid: states interpolated at N + 1 even nodes, each interval's
    torque the result's at the interval's middle."""
    a, N = result.arrays, nlp.N
    t, x = np.asarray(a["t"], float), np.asarray(a["state"], float)
    T = float(t[-1])
    nodes = np.linspace(0.0, T, N + 1)
    states = np.column_stack([np.interp(nodes, t, x[:, i]) for i in range(x.shape[1])])
    for b in nlp.problem.rotor_blocks:
        states[:, b:b + 4] /= np.linalg.norm(states[:, b:b + 4], axis=1, keepdims=True)
    tc, uc = np.asarray(a["t_control"], float), np.asarray(a["control"], float)
    mids = 0.5 * (nodes[:-1] + nodes[1:])
    index = np.clip(np.searchsorted(tc, mids, side="right") - 1, 0, len(uc) - 1)
    return nlp.layout.pack(states, uc[index], T)


def start_state(problem) -> np.ndarray:
    """The initial set's point (an athlete kick starts at a point: at rest, hanging)."""
    return -np.asarray(problem.initial.residual(np.zeros(problem.nx))).ravel()


def check(cfg: RunSpec):
    """Refuse what cannot be re-planned, before anything slow."""
    spec = as_spec(cfg)
    if spec.problem not in KICKS:
        raise ConfigError(f"kickocp replan re-plans an athlete kick (problem = {' or '.join(map(repr, KICKS))}), "
                          f"not {spec.problem!r}")
    r = spec.replan
    if r.sensing_delay > 0 and abs(r.sensing_delay / r.period - round(r.sensing_delay / r.period)) > 1e-9:
        raise ConfigError(f"replan.sensing_delay = {r.sensing_delay:g} s must be a multiple of replan.period = {r.period:g} s")
    if r.period >= spec.kick.final_time[1]:
        raise ConfigError(f"replan.period = {r.period:g} s is not shorter than the kick's time budget "
                          f"{spec.kick.final_time[1]:g} s")


def build_setup(config: RunSpec, log=None) -> Setup:
    spec = as_spec(config)  # the run spec the edge built (kickocp.replan.run)
    check(spec)
    r = spec.replan
    problem = build_problem(spec)
    offline = solve(spec.with_values({"verify": {"second_order": False}}), problem=problem)
    if offline.status != "solved":
        raise SetupFailed(f"the offline plan ({spec.method.name}, N = {spec.method.N}) did not solve: "
                          f"{offline.status}")
    nlp = ReplanNLP(problem, r.N, r.substeps, r.hessian, r.jit, r.period, r.limit_margin)
    full = FullResolve(nlp)
    full.start(grid_plan(nlp, offline))
    x_start = start_state(problem)
    lo, hi = problem.final_time.lower[0], problem.final_time.upper[0]
    polished = full.solve(x_start, np.asarray(spec.kick.target, float), (lo, hi))
    if not polished["success"]:
        raise SetupFailed(f"the offline plan did not polish on the re-planning grid (N = {r.N}): {polished['status']}")
    try:
        rti = RTIController(nlp, r.regularisation, r.qp_solver, r.hpipm_mode, r.miss_weight, r["hpipm"], r.soften)
    except RuntimeError as exc:  # an option HPIPM does not know (replan.hpipm is passed through)
        reason = str(exc).strip().splitlines()[-1].rsplit(": ", 1)[-1]
        raise ConfigError(f"replan.hpipm = {r['hpipm']!r}: HPIPM refused it ({reason})") from None
    limits = problem.mixed_path_constraints
    return Setup(spec, problem, nlp, rti, full, Plant(problem, r.plant_integrator, r.plant_step),
                 full.w.copy(), full.lam.copy(), full.lam_x.copy(), x_start, limits,
                 EnvelopeProjection(problem, jit=r.jit) if r.project_torque else None,
                 workspace(spec, problem, r.aim_margin))


def workspace(cfg: RunSpec, problem, margin: float = 0.0) -> Workspace:
    """The leg's workspace (:mod:`.reach`): the reach shell of the knee range, and on the planar
    front kick the hip range too."""
    from ..kicks.athlete_limits import segment_parameters
    from ..kicks.athlete_reach import reach_shell

    spec = as_spec(cfg)
    a, legs = spec.athlete, segment_parameters(spec)
    shell = reach_shell(legs.thigh.length, legs.distal.length, a.knee_range)
    planar = spec.problem == "athlete_front_kick"
    return Workspace(problem.outputs["toe_position"], shell, a.knee_range, a.hip_range if planar else None, margin)


def reference_optimum(setup: Setup, target) -> dict:
    """The offline optimum for ``target`` by kickocp's direct method with a torque per controller
    period (collocation, one interval per period of the time budget, piecewise-constant torques):
    what the closed loop, whose torques change once a period, could at best have done had it
    known the final target from the start."""
    N = int(np.ceil(setup.problem.final_time.upper[0] / setup.period))
    result = solve(setup.cfg.with_values({"kick": {"target": [float(v) for v in target]},
                                          "method": {"name": "collocation", "N": N, "controls": "intervals", "refine_from": 0},
                                          "verify": {"second_order": False}}))
    kick = result.summary.get("kick", {})
    return {"status": result.status, "N": N, "toe_speed": kick.get("toe_speed_at_target", float("nan")),
            **({"toe_speed_along_strike": kick["toe_speed_along_strike"]} if "toe_speed_along_strike" in kick else {}),
            "time_s": float(result.final_time)}


def optimum_for(setup: Setup, target) -> dict:
    """The offline optimum of the re-planning NLP from the start for ``target`` (the benchmark's
    reference for the toe speed): Ipopt from the nominal plan; its toe speed as the plant makes
    it (``toe_speed``: the torques replayed) and as planned on the NLP's RK4 grid."""
    lo, hi = setup.problem.final_time.lower[0], setup.problem.final_time.upper[0]
    setup.full.start(setup.w0, setup.lam0, setup.lam_x0)
    out = setup.full.solve(setup.x_start, np.asarray(target, float), (lo, hi))
    states, _, T = setup.nlp.layout.unpack(setup.full.w)
    v = np.asarray(setup.nlp.toe_velocity(states[-1])).ravel()
    from .loop import open_loop
    from .targets import TargetPath

    fixed = TargetPath(np.array([0.0]), np.asarray(target, float)[None], "fixed")
    replayed = open_loop(setup, fixed, w=setup.full.w)  # the optimum's torques on the plant
    return {"success": out["success"], "toe_speed_planned": float(np.linalg.norm(v)), "time_s": T,
            "toe_speed": replayed.toe_speed, "miss_m": replayed.miss_m}
