"""One episode: a target path drawn from the config (and a seed), the loops that face it."""

from __future__ import annotations

import numpy as np

from ..spec import as_spec
from .loop import LoopRun, closed_loop, open_loop
from .targets import target_path


def torque_noise(setup, seed: int, periods: int) -> np.ndarray | None:
    """Per period, Gaussian torque noise of ``replan.torque_noise`` × T0 per component (seeded)."""
    level = as_spec(setup.cfg).replan.torque_noise
    if level <= 0:
        return None
    box = setup.problem.control_bounds
    scale = np.where(np.isfinite(box.upper), np.abs(box.upper), 1.0)
    return level * scale * np.random.default_rng([seed, 1]).standard_normal((periods, len(scale)))


def horizon(setup) -> float:
    return float(setup.problem.final_time.upper[0])


def run_once(setup, seed: int | None = None, baselines: bool | None = None) -> dict[str, LoopRun]:
    """The real-time iteration on one target path, and (if asked) the two baselines."""
    spec = as_spec(setup.cfg)
    seed = spec.replan.seed if seed is None else seed
    path = target_path(spec, horizon(setup), seed)
    periods = int(np.ceil(horizon(setup) / setup.period)) + 2
    noise = torque_noise(setup, seed, periods)
    runs = {"rti": closed_loop(setup, path, "rti", noise), "open_loop": open_loop(setup, path, noise)}
    if spec.replan.baselines if baselines is None else baselines:
        runs["full_resolve"] = closed_loop(setup, path, "full_resolve", noise)
    runs["path"] = path
    return runs
