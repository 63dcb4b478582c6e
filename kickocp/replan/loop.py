"""The closed loop: the leg (the plant, integrated accurately) under a controller that re-plans.

Every controller period the controller reads the state (``replan.sensing_delay`` old, carried
forward to now by the model under the torques it commanded since) and the target's position,
and commands a torque that the plant holds for the period (plus ``replan.torque_noise``). The
kick ends when the plan's remaining time is at most one period: that last torque is held for
the rest of it, and the impact is the plan's end. The miss is the toe's distance to the target
then; the toe speed is the plant's. Three controllers run the same loop: the real-time
iteration, the full Ipopt re-solve, and the open loop (the first plan's torques, blind).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..integrators import make_stepper
from ..spec import RunSpec
from .envelope import EnvelopeProjection
from .ocp import ReplanNLP
from .reach import Workspace
from .rti import FullResolve, Plan, RTIController
from .targets import TargetPath, predictor

MIN_REMAINING = 1e-3  # s: the shortest remaining time a plan may have
LIMIT_TOL = 1e-6  # dimensionless (torque over T0): what "within the strength limits" allows for rounding


@dataclass
class LoopRun:
    controller: str
    t: np.ndarray  # plant samples
    state: np.ndarray
    control: np.ndarray  # the torque applied at each sample (held from the sample on)
    target: np.ndarray  # the target at each sample
    impact_time: float
    miss_m: float
    toe_speed: float
    toe_speed_along_strike: float | None
    limit_violation: float  # largest (torque over T0) excess over the strength limits at the plant's states
    latency_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # computation per period
    feedback_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # state in -> torque out
    cpu_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the latency's CPU time (load-independent)
    plans: list[Plan] = field(default_factory=list)
    failures: int = 0
    failure_statuses: dict = field(default_factory=dict)  # the QP solver's word when it did not succeed
    softened: int = 0  # periods whose QP was unsolved and re-solved with the terminal set softened (.rti)
    projected: int = 0  # periods whose torque the envelope projection moved (.envelope)
    projection_max: float = 0.0  # the largest such move, torque over T0

    @property
    def limits_honoured(self) -> bool:
        return bool(self.limit_violation <= LIMIT_TOL)

    def figures(self, hit_radius: float) -> dict:
        out = {"status": "hit" if self.miss_m < hit_radius else "missed", "replans": len(self.plans),
               "miss_m": self.miss_m, "toe_speed": self.toe_speed, "impact_time_s": self.impact_time,
               "limits_honoured": self.limits_honoured, "max_limit_excess": self.limit_violation,
               "solver_failures": self.failures, **({"solver_failure_statuses": self.failure_statuses}
                                                    if self.failure_statuses else {})}
        if self.plans:
            out["projected"] = {"periods": self.projected, "largest_move": self.projection_max}
            out["softened_periods"] = self.softened
        if self.toe_speed_along_strike is not None:
            out["toe_speed_along_strike"] = self.toe_speed_along_strike
        if self.latency_s.size:
            out["latency_ms"] = percentiles(self.latency_s)
        if self.feedback_s.size:
            out["feedback_ms"] = percentiles(self.feedback_s)
        if self.cpu_s.size:
            out["cpu_ms"] = percentiles(self.cpu_s)
        return out


def percentiles(seconds: np.ndarray) -> dict:
    ms = 1e3 * np.asarray(seconds, float)
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}


class Plant:
    """The leg under a held torque, integrated by one of kickocp's simulation integrators."""

    def __init__(self, problem, integrator: str, step: float, tol: float = 1e-10):
        nx, nu = problem.nx, problem.nu
        z, t, p = ca.SX.sym("z", nx), ca.SX.sym("t"), ca.SX.sym("p", nu)
        rhs = ca.Function("plant_rhs", [z, t, p], [problem.dynamics(z, p)], ["z", "t", "p"], ["zdot"])
        self.stepper = make_stepper(integrator, rhs, tol)
        self.step, self.rotors = step, problem.rotor_blocks

    def hold(self, x, t0: float, duration: float, u) -> tuple[np.ndarray, np.ndarray]:
        """Times and states (both ends included) of ``duration`` under the torque ``u``."""
        n = max(1, math.ceil(duration / self.step * (1 - 1e-9)))
        states = self.stepper.segment(np.asarray(x, float), t0, duration / n, n, np.asarray(u, float))
        return t0 + duration / n * np.arange(n + 1), states


@dataclass
class Setup:
    """What every run of one config shares: built once (the NLP, the controllers, the first plan)."""

    cfg: RunSpec  # the run's spec (kickocp.spec)
    problem: object
    nlp: ReplanNLP
    rti: RTIController
    full: FullResolve | None
    plant: Plant
    w0: np.ndarray  # the offline optimal plan for the nominal target, on the NLP's grid
    lam0: np.ndarray
    lam_x0: np.ndarray
    x_start: np.ndarray
    limits: object  # (x, u) -> the strength-limit rows, ≤ 1, and the torque box
    envelope: EnvelopeProjection | None = None  # the sent torque onto the strength envelope (None: sent as planned)
    workspace: Workspace | None = None  # the aim kept inside the leg's workspace (.reach; None: aimed as predicted)

    @property
    def period(self) -> float:
        return self.cfg.replan.period

    def window(self, t: float, remaining: float | None = None) -> tuple[float, float]:
        """The remaining time's bounds at clock time ``t`` (the kick's time budget). A plan whose
        ``remaining`` time is longer than ``replan.reserve_release`` must impact
        ``replan.time_reserve`` before the budget's end: the time kept for the last corrections."""
        lo, hi = self.problem.final_time.lower[0], self.problem.final_time.upper[0]
        r = self.cfg.replan
        if r.time_reserve > 0 and remaining is not None and remaining > r.reserve_release:
            hi = hi - r.time_reserve
        upper = max(hi - t, MIN_REMAINING)
        return min(max(lo - t, MIN_REMAINING), upper), upper


def limit_excess(setup: Setup, states, controls) -> float:
    """Largest excess over the strength limits (torque box and torque-velocity rows, in units of T0)."""
    box = setup.problem.control_bounds
    scales = np.where(np.isfinite(box.upper), np.abs(box.upper), 1.0)
    excess = max(float(np.max((controls - box.upper) / scales)), float(np.max((box.lower - controls) / scales)))
    for pc in setup.problem.mixed_path_constraints:
        values = np.asarray(pc.function.map(len(states))(states.T, controls.T)).T
        excess = max(excess, float(np.max(values - pc.bounds.upper)), float(np.max(pc.bounds.lower - values)))
    return max(excess, 0.0)


def _toe(setup: Setup, x):
    p = np.asarray(setup.nlp.toe_position(x)).ravel()
    v = np.asarray(setup.nlp.toe_velocity(x)).ravel()
    return p, v


def _finish(setup, name, times, states, controls, path: TargetPath, t_end, **extra) -> LoopRun:
    t, x, u = np.concatenate(times), np.vstack(states), np.vstack(controls)
    toe, v = _toe(setup, x[-1])
    goal = path(t_end)
    d = setup.cfg.kick.strike_direction
    along = float(v @ (np.asarray(d) / np.linalg.norm(d))) if d else None
    return LoopRun(name, t, x, u, path.sampled(t), float(t_end), float(np.linalg.norm(toe - goal)),
                   float(np.linalg.norm(v)), along, limit_excess(setup, x, u), **extra)


def _segment(plant, x, t, duration, u, times, states, controls):
    ts, xs = plant.hold(x, t, duration, u)
    first = not times
    times.append(ts if first else ts[1:])
    states.append(xs if first else xs[1:])
    controls.append(np.repeat(np.asarray(u, float)[None], len(ts) if first else len(ts) - 1, axis=0))
    return xs[-1]


def open_loop(setup: Setup, path: TargetPath, noise: np.ndarray | None = None, w=None) -> LoopRun:
    """The first plan's (or ``w``'s) torques applied blindly, each held over its interval."""
    states0, controls0, T = setup.nlp.layout.unpack(setup.w0 if w is None else w)
    h = T / setup.nlp.N
    x, times, states, controls = setup.x_start.copy(), [], [], []
    for k, u in enumerate(controls0):
        applied = u + (noise[k] if noise is not None and k < len(noise) else 0.0)
        x = _segment(setup.plant, x, k * h, h, applied, times, states, controls)
    return _finish(setup, "open_loop", times, states, controls, path, T)


def closed_loop(setup: Setup, path: TargetPath, controller: str = "rti", noise: np.ndarray | None = None) -> LoopRun:
    """The loop with the real-time iteration (``"rti"``) or the full re-solve (``"full_resolve"``)."""
    period = setup.period
    delay = int(round(setup.cfg.replan.sensing_delay / period))
    ctrl = setup.rti if controller == "rti" else setup.full
    ctrl.start(setup.w0, setup.lam0, *((setup.lam_x0,) if controller != "rti" else ()))
    x, t, k = setup.x_start.copy(), 0.0, 0
    measured_states, commanded = [x.copy()], []
    times, states, controls, plans, latency, feedback = [], [], [], [], [], []
    prep = prep_cpu = 0.0
    cpu = []
    projected, projection_max = 0, 0.0
    box = setup.problem.control_bounds
    scale = np.where(np.isfinite(box.upper), np.abs(box.upper), 1.0)
    aim = predictor(setup.cfg)
    if controller == "rti":  # the first preparation happens before the kick starts: not in period 0
        ctrl.prepare(aim(0.0, path(0.0), ctrl.remaining), setup.window(0.0, ctrl.remaining))
        aim.reset()
    while True:
        start, start_cpu = time.perf_counter(), time.thread_time()
        measured = measured_states[max(0, len(measured_states) - 1 - delay)]
        for u_past in commanded[len(commanded) - min(delay, len(commanded)):]:  # carried forward by the model
            measured = ctrl.predict(measured, u_past, period)
        goal = aim(t, path(t), ctrl.remaining)  # the shifted plan's remaining time: the impact expected
        if setup.workspace is not None:  # an aim the toe cannot reach makes every QP infeasible (.reach)
            goal = setup.workspace.project(goal)
        if controller == "rti":
            u = ctrl.feedback(measured, goal)
        else:
            u = ctrl.feedback(measured, goal, setup.window(t, ctrl.remaining))
        T = ctrl.remaining
        last = T <= period * (1 + 1e-9) or t + period >= setup.problem.final_time.upper[0]
        if setup.envelope is not None:  # the torque the plant will hold, within the limits along the model's prediction
            sent, moved = setup.envelope.project(measured, u, T if last else period)
            if moved:
                projected += 1
                projection_max = max(projection_max, float(np.max(np.abs(sent - u) / scale)))
            u = sent
        fb = time.perf_counter() - start
        feedback.append(fb)
        latency.append(fb + prep)
        cpu.append(time.thread_time() - start_cpu + prep_cpu)
        states_plan, controls_plan, _ = setup.nlp.layout.unpack(ctrl.w)
        plans.append(Plan(t, T, states_plan, controls_plan))
        applied = u + (noise[k] if noise is not None and k < len(noise) else 0.0)
        commanded.append(u)
        if last:
            x = _segment(setup.plant, x, t, T, applied, times, states, controls)
            t_end = t + T
            break
        x = _segment(setup.plant, x, t, period, applied, times, states, controls)
        measured_states.append(x.copy())
        t, k = t + period, k + 1
        start, start_cpu = time.perf_counter(), time.thread_time()
        ctrl.advance(period, u, MIN_REMAINING)
        if controller == "rti":
            ctrl.prepare(goal, setup.window(t, ctrl.remaining))  # the last aim: the new one comes with the state
        prep, prep_cpu = time.perf_counter() - start, time.thread_time() - start_cpu
    failures = ctrl.qp_failures if controller == "rti" else ctrl.failures
    statuses = dict(ctrl.qp_statuses) if controller == "rti" else {}
    softened = ctrl.softened if controller == "rti" else 0
    return _finish(setup, controller, times, states, controls, path, t_end, latency_s=np.array(latency),
                   feedback_s=np.array(feedback), cpu_s=np.array(cpu), plans=plans, failures=failures,
                   failure_statuses=statuses, softened=softened, projected=projected, projection_max=projection_max)
