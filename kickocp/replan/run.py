"""``kickocp replan``: one closed-loop run (and its baselines) to DIR/replan.json, npz files, a figure.

DIR/replan.json: the real-time iteration's figures at the top (``status``, ``replans``,
``latency_ms``, ``feedback_ms``, ``miss_m``, ``toe_speed``, ``limits_honoured``), the same for
``open_loop`` and ``full_resolve``, and ``offline_optimum``: kickocp's direct method from the
start for the target where it ended up, one torque per controller period (:func:`reference_optimum`). DIR/trajectory.npz holds each
controller's plant samples, DIR/plans.npz every plan of the real-time iteration, DIR/replan.png
the target path, the toe paths and the successive plans fading in, DIR/replan.html the kick and
the moving target as a meshcat animation (one self-contained page).
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from ..config import load_config, resolve
from ..result import _atomic_write, _jsonable
from ..schema import ConfigError
from .episode import run_once
from .loop import LoopRun
from .setup import build_setup, check, reference_optimum
from .targets import target_path


def load(config) -> dict:
    if isinstance(config, (str, os.PathLike)):
        return load_config(config)
    return resolve(config)


def summary(setup, runs: dict) -> dict:
    spec, radius = setup.cfg, setup.cfg.replan.hit_radius
    rti = runs["rti"]
    final_target = runs["path"](rti.impact_time)
    optimum = reference_optimum(setup, final_target)
    out = {"kickocp_replan": 1, "problem": spec.problem, "target_motion": runs["path"].description,
           **rti.figures(radius),
           "open_loop": runs["open_loop"].figures(radius),
           **({"full_resolve": runs["full_resolve"].figures(radius)} if "full_resolve" in runs else {}),
           "offline_optimum": {"target": final_target, **optimum,
                               "toe_speed_ratio": rti.toe_speed / optimum["toe_speed"]},
           "controller": {k: spec.replan[k] for k in ("period", "N", "substeps", "hessian", "regularisation",
                                                        "qp_solver", "hpipm_mode", "jit", "limit_margin", "torque_noise",
                                                        "sensing_delay", "aim_margin", "time_reserve", "reserve_release")},
           "units": {"miss_m": "m", "toe_speed": "m/s", "latency_ms": "ms", "impact_time_s": "s"},
           "load_average": list(os.getloadavg())}
    return _jsonable(out)


def write(out: Path, setup, runs: dict, figures: dict):
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "replan.json", lambda fh: fh.write((json.dumps(figures, indent=2) + "\n").encode()))
    arrays = {}
    for name, run in runs.items():
        if isinstance(run, LoopRun):
            toe = np.asarray(setup.nlp.toe_position.map(len(run.t))(run.state.T)).T
            arrays.update({f"{name}/t": run.t, f"{name}/state": run.state, f"{name}/control": run.control,
                           f"{name}/target": run.target, f"{name}/toe": toe})
    _atomic_write(out / "trajectory.npz", lambda fh: _savez(fh, arrays))
    plans = runs["rti"].plans
    toe_fn = setup.nlp.toe_position.map(setup.nlp.N + 1)
    _atomic_write(out / "plans.npz", lambda fh: _savez(fh, {
        "t0": np.array([p.t0 for p in plans]), "remaining": np.array([p.T for p in plans]),
        "states": np.array([p.states for p in plans]), "controls": np.array([p.controls for p in plans]),
        "toe": np.array([np.asarray(toe_fn(p.states.T)).T for p in plans])}))
    from .figure import plot_run

    _atomic_write(out / "replan.png", lambda fh: plot_run(fh, setup, runs))
    animate(out / "replan.html", setup, runs, figures)


def leg_track(setup, run: LoopRun):
    """The closed loop's plant samples as the viewer's leg track (hip at the origin)."""
    from ..viz.kinematics import LegTrack

    n = len(run.t)
    knee = np.asarray(setup.problem.outputs["knee_position"].map(n)(run.state.T)).T
    foot = np.asarray(setup.problem.outputs["foot_position"].map(n)(run.state.T)).T
    return LegTrack(run.t, np.zeros_like(knee), knee, foot, setup.cfg.problem)


def animate(path: Path, setup, runs: dict, figures: dict, speed: float = 0.25):
    """DIR/replan.html: the real-time iteration's kick and the moving target, at ``speed``."""
    from ..viz.moving_target import write_replan_html

    rti = runs["rti"]
    caption = (f"{setup.cfg.problem} re-planned every {1e3 * setup.period:g} ms, target {runs['path'].description}: "
               f"miss {1e3 * rti.miss_m:.1f} mm at {rti.toe_speed:.2f} m/s (played at {speed:g}x)")
    return write_replan_html(path, leg_track(setup, rti), rti.target, caption, speed)


def _savez(fh, arrays):
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    fh.write(buffer.getvalue())


def replan(config, out=None, runs: int | None = None, workers: int | None = None, log=None) -> dict:
    cfg = load(config)
    check(cfg)
    runs = cfg["replan"]["runs"] if runs is None else runs
    if runs < 0:
        raise ConfigError(f"--runs must be at least 0 (got {runs})")
    if runs:
        from .study import study

        return study(cfg, runs, cfg["replan"]["workers"] if workers is None else workers, out, log=log)
    target_path(cfg, float(cfg["kick"]["final_time"][1]))  # bad target input refused before the slow part
    setup = build_setup(cfg)
    result = run_once(setup)
    figures = summary(setup, result)
    if out is not None:
        write(Path(out), setup, result, figures)
    return figures
