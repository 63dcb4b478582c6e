"""The dense replay: a result's solved torques integrated on a fine uniform grid, saved with it.

Interpolating the nodes would put the interpolation's error into OpenSim's finite-difference
accelerations. Instead the result's own controls (the transcription's control polynomials, or an
indirect result's samples) are integrated from its initial state by 6th-order Gauss–Legendre on a
grid that subdivides every interval into equal steps, so the samples are an accurate solution of
the dynamics for the torques beside them. With them go what OpenSim's files need from the model at
those samples (body velocities, generalized forces, knee and toe positions), so that ``kickocp
export`` reads a saved result alone and never imports CasADi (:mod:`kickocp.export`).

It is computed when a result is saved (:func:`defer`, :meth:`kickocp.result.Result.complete`),
not at every solve: a multi-start, a mesh level or a test's solve that is never written does not
pay for it, and what it needs is derived once per process: the leg is the one the solve built
(:func:`kickocp.kicks._family.shared_model`), with its dynamics and outputs, and the batched
Gauss-6 step is built once per leg (:func:`_stepper`); what is left is the steps' arithmetic.
Its numbers are those of :func:`kickocp.simulate.simulate` step for step (the same
stepper on the same inputs, batched into one call; where a step needs more Newton effort the
simulator itself runs).
"""

from __future__ import annotations

import math
import weakref

import casadi as ca
import numpy as np

from .integrators import make_stepper
from .kicks import build_model
from .kicks.library import model_outputs
from .models import HamiltonianModel
from .result import REPLAY_ARRAYS, Result
from .schema import ConfigError
from .simulate import ReplayedTorque, augmented_rhs, simulate
from .spec import as_spec

MAX_SAMPLES = 10**6  # a typo in the spacing would write gigabytes
# Default spacing: at most 0.002 and at least 1000 samples over the kick. Torques that jump at
# the nodes (piecewise-constant controls) blur OpenSim's spline accelerations over a few samples
# around each jump, so its inverse dynamics' RMS error shrinks as the square root of the spacing.
DEFAULT_SPACING, DEFAULT_SAMPLES = 2e-3, 1000
INTEGRATOR = "gauss6"


def default_spacing(final_time: float) -> float:
    return min(DEFAULT_SPACING, final_time / DEFAULT_SAMPLES)


def _states(model: HamiltonianModel, x0, torque: ReplayedTorque, t_end: float, step: float):
    """``simulate(model, x0, torque, t_end, step, "gauss6")``'s times, states and segment
    boundaries (sample indices), its steps taken in one call."""
    stepper = _stepper(model, torque)
    segments = torque.segments(t_end)
    counts = [max(1, math.ceil((t1 - t0) / step * (1 - 1e-12))) for t0, t1, _ in segments]
    dts = [(t1 - t0) / n for (t0, t1, _), n in zip(segments, counts)]
    out = stepper.steps(np.append(np.asarray(x0, float).ravel(), 0.0),
                        np.concatenate([t0 + dt * np.arange(n) for (t0, _, _), dt, n in zip(segments, dts, counts)]),
                        np.concatenate([np.full(n, dt) for dt, n in zip(dts, counts)]),
                        np.hstack([np.tile(p[:, None], (1, n)) for (_, _, p), n in zip(segments, counts)]))
    if out is None:  # a step wanted more Newton iterations: the simulator's own retries
        sim = simulate(model, x0, torque, t_end, step, INTEGRATOR)
        if sim.failure:
            raise ConfigError(f"export: integrating the result's torques failed ({sim.failure})")
        return sim.t, sim.state, list(sim.node_indices)
    t = np.concatenate([np.zeros(1)] + [t0 + dt * np.arange(1, n + 1) for (t0, _, _), dt, n in zip(segments, dts, counts)])
    return t, np.vstack([np.asarray(x0, float).ravel()[None, :], out[:, : model.nx]]), [0, *np.cumsum(counts).tolist()]


_STEPPERS: "weakref.WeakKeyDictionary[HamiltonianModel, dict]" = weakref.WeakKeyDictionary()


def _stepper(model: HamiltonianModel, torque: ReplayedTorque):
    """The Gauss-6 stepper of ``model`` under torques of ``torque``'s form (its basis), built once
    per model and form: the results a process saves (a study's points, the levels of a converged
    solve, kickocp.kicks' shared models) step with one batched function."""
    form = (torque.coefficients.shape[1:], torque.basis.serialize())
    steppers = _STEPPERS.setdefault(model, {})
    if form not in steppers:
        steppers[form] = make_stepper(INTEGRATOR, augmented_rhs(model, torque.function()))
    return steppers[form]


def dense_replay(result: Result, model: HamiltonianModel, max_step: float | None = None) -> dict[str, np.ndarray]:
    """The motion of ``result`` sampled every ``h / ceil(h / max_step)`` (``h`` its node spacing,
    ``max_step`` by default :func:`default_spacing`), as the arrays :data:`REPLAY_ARRAYS` names;
    a ``kickocp simulate`` result on its own samples (an accurate integration already).

    The torques of a direct result jump at the nodes. At a node the sample is the mean of the
    two one-sided values: a piecewise-linear interpolation of the samples (what OpenSim's
    PrescribedController replays) then carries the right impulse across the jump, and its error
    in the final state is second order in the step instead of first (docs/opensim.md measures it).
    """
    if max_step is None:
        max_step = default_spacing(float(result["t"][-1]))
    if not 0 < max_step < math.inf:
        raise ConfigError(f"export: the sample spacing must be positive and finite (got {max_step})")
    t_nodes = np.asarray(result["t"], float)
    spacing = np.diff(t_nodes)
    if len(t_nodes) < 2 or not np.allclose(spacing, spacing[0], rtol=1e-9, atol=0):
        raise ConfigError("export needs a result on a uniform time grid (every kickocp solve has one)")
    if result.summary.get("method") == "simulate":  # already an accurate integration on its own grid
        t, state = t_nodes, np.asarray(result["state"], float)
        control, nodes = np.asarray(result["control"], float), list(range(len(t_nodes)))
    else:
        if t_nodes[-1] / max_step > MAX_SAMPLES:
            raise ConfigError(f"export: t1 / spacing = {t_nodes[-1]:g} / {max_step:g} is more than {MAX_SAMPLES:.0e} samples")
        h = float(spacing[0])
        substeps = max(1, math.ceil(h / max_step * (1 - 1e-12)))
        try:
            torque = ReplayedTorque.from_result(result)
        except ValueError as exc:  # its arrays do not fit its own method
            raise ConfigError(f"export: cannot replay the result's torques ({exc})") from None
        t, state, nodes = _states(model, result["state"][0], torque, float(t_nodes[-1]), h / substeps)
        control = _node_mean_controls(torque, t, nodes, model.nu)
    outputs, n = model_outputs(model), len(t)
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    force = ca.Function("generalized_force", [x, u], [model.generalized_force(x[: model.nq], u)])
    return {
        "replay_t": t, "replay_state": state, "replay_control": control,
        "replay_velocities": np.asarray(model.velocities.map(n)(state.T)).T,
        "replay_generalized_force": np.asarray(force.map(n)(state.T, control.T)).T,
        "replay_knee_position": np.asarray(outputs["knee_position"].map(n)(state.T)).T,
        "replay_foot_position": np.asarray(outputs["foot_position"].map(n)(state.T)).T,
        "replay_node_indices": np.asarray(nodes, np.int64),
    }


def _node_mean_controls(torque: ReplayedTorque, t, nodes, nu: int) -> np.ndarray:
    """The torque at every sample, the mean of both sides at the segment boundaries."""
    segments = torque.segments()
    times = [np.linspace(t0, t1, i1 - i0 + 1) for (t0, t1, _), i0, i1 in zip(segments, nodes[:-1], nodes[1:])]
    p = np.hstack([np.tile(seg[2][:, None], (1, len(ts))) for seg, ts in zip(segments, times)])
    values = np.asarray(torque.function().map(p.shape[1])(np.concatenate(times)[None, :], p)).T
    control, hits, start = np.zeros((len(t), nu)), np.zeros(len(t)), 0
    for ts, i0, i1 in zip(times, nodes[:-1], nodes[1:]):
        control[i0 : i1 + 1] += values[start : start + len(ts)]
        hits[i0 : i1 + 1] += 1
        start += len(ts)
    return control / hits[:, None]  # interior nodes are the end of one segment and the start of the next


def model_of(result: Result) -> HamiltonianModel:
    """The leg of ``result``, rebuilt from its saved config (CasADi)."""
    return build_model(as_spec(result.config))


def defer(result: Result) -> Result:
    """``result`` with its dense replay computed when it is saved (or exported in memory):
    :meth:`kickocp.result.Result.complete`. A result whose replay fails (a diverged iterate) is
    saved without one."""
    def replay():
        if not np.all(np.isfinite(result["state"])) or "t" not in result.arrays:
            return {}
        try:
            return dense_replay(result, model_of(result))
        except (ConfigError, RuntimeError):  # RuntimeError: CasADi cannot evaluate the iterate
            return {}

    result.deferred = replay
    return result

