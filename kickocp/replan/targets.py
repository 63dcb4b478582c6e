"""Target motions (``replan.target_motion``): where the target is at each time.

* ``jump``: at rest, moved by ``replan.jump_offset`` at ``replan.jump_time`` (a feint);
* ``constant_velocity``: ``target + replan.velocity · t``;
* ``random``: an Ornstein–Uhlenbeck process per coordinate about the nominal target,
  ``dX = -X/τ dt + σ √(2/τ) dW`` (stationary standard deviation σ = ``replan.ou_sigma``,
  correlation time τ = ``replan.ou_time``), sampled exactly on a fine grid from ``replan.seed``
  (``replan.ou_state = "position"``, the default); with ``replan.ou_state = "velocity"`` the OU
  process is the target's velocity (σ in m/s, stationary from the start) and its position the
  integral: a continuous, differentiable path (an integrated OU / Singer-type manoeuvre model),
  the pair sampled exactly (jointly Gaussian over a step);
* ``csv``: times and positions read from ``replan.target_csv`` (columns t, x, y, z; linear
  interpolation, held constant outside the table).

The planar front kick's target stays in its plane: its e2 offsets are zero whatever the motion.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..schema import ConfigError
from ..spec import as_spec

MOTIONS = ("jump", "constant_velocity", "random", "csv")
PREDICTIONS = ("none", "ou_mean", "velocity")
OU_STATES = ("position", "velocity")
OU_STEP = 1e-3  # s: the grid the random path is sampled on (exactly: the OU transition is Gaussian)


@dataclass(frozen=True)
class TargetPath:
    """Piecewise-linear target positions ``positions[i]`` at ``times[i]`` (held outside)."""

    times: np.ndarray
    positions: np.ndarray  # (len(times), 3)
    description: str

    def __call__(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.times, self.positions[:, i]) for i in range(3)])

    def sampled(self, times) -> np.ndarray:
        return np.column_stack([np.interp(times, self.times, self.positions[:, i]) for i in range(3)])


def jump(target, offset, at: float, horizon: float) -> TargetPath:
    target, offset = np.asarray(target, float), np.asarray(offset, float)
    eps = 1e-9  # a step: the new position from t = at on
    times = np.array([0.0, max(at - eps, 0.0), at, max(horizon, at) + 1.0])
    positions = np.array([target, target, target + offset, target + offset])
    return TargetPath(times, positions, f"jump by ({_text(offset)}) m at t = {at:g} s")


def constant_velocity(target, velocity, horizon: float) -> TargetPath:
    target, velocity = np.asarray(target, float), np.asarray(velocity, float)
    times = np.array([0.0, horizon + 1.0])
    return TargetPath(times, np.array([target, target + velocity * times[1]]),
                      f"constant velocity ({_text(velocity)}) m/s")


def ornstein_uhlenbeck(target, sigma, tau: float, horizon: float, seed: int, planar: bool) -> TargetPath:
    """Exact OU samples: ``X_{k+1} = a X_k + σ √(1 - a²) ξ``, ``a = exp(-Δ/τ)``, ``X_0 = 0``."""
    target, sigma = np.asarray(target, float), np.broadcast_to(np.asarray(sigma, float), (3,)).copy()
    if planar:
        sigma[1] = 0.0
    n = int(math.ceil((horizon + 1.0) / OU_STEP)) + 1
    rng = np.random.default_rng(seed)
    a = math.exp(-OU_STEP / tau)
    noise = rng.standard_normal((n - 1, 3)) * sigma * math.sqrt(1 - a * a)
    x = np.zeros((n, 3))
    for k in range(n - 1):  # the AR(1) recursion (a kick's path: about 1500 steps)
        x[k + 1] = a * x[k] + noise[k]
    return TargetPath(OU_STEP * np.arange(n), target + x, f"Ornstein–Uhlenbeck σ = ({_text(sigma)}) m, τ = {tau:g} s, seed {seed}")


def integrated_ou_step(tau: float, dt: float) -> tuple[float, float, np.ndarray]:
    """One exact step of ``dV = -V/τ dt + σ √(2/τ) dW``, ``dX = V dt`` for σ = 1:
    ``V' = a V + ξ_v``, ``X' = X + τ (1 - a) V + ξ_x``, ``a = exp(-Δ/τ)``; returns ``a``,
    ``τ (1 - a)`` and the covariance of ``(ξ_x, ξ_v)`` (scale it by σ²)."""
    a = math.exp(-dt / tau)
    var_x = 2 * tau * (dt - 2 * tau * (1 - a) + 0.5 * tau * (1 - a * a))
    cov = tau * (1 - a) ** 2
    return a, tau * (1 - a), np.array([[var_x, cov], [cov, 1 - a * a]])


def integrated_ornstein_uhlenbeck(target, sigma, tau: float, horizon: float, seed: int,
                                  planar: bool) -> tuple[TargetPath, np.ndarray]:
    """The position of a target whose velocity is an OU process (stationary sd ``sigma`` m/s,
    correlation time ``tau``): ``X_0 = 0``, ``V_0`` drawn from the stationary law, then the exact
    joint Gaussian step of :func:`integrated_ou_step`. Returns the path and the velocities."""
    target, sigma = np.asarray(target, float), np.broadcast_to(np.asarray(sigma, float), (3,)).copy()
    if planar:
        sigma[1] = 0.0
    n = int(math.ceil((horizon + 1.0) / OU_STEP)) + 1
    rng = np.random.default_rng(seed)
    a, b, cov = integrated_ou_step(tau, OU_STEP)
    chol = np.linalg.cholesky(cov)
    noise = np.einsum("ij,kcj->kci", chol, rng.standard_normal((n - 1, 3, 2))) * sigma[None, :, None]
    x, v = np.zeros((n, 3)), np.zeros((n, 3))
    v[0] = sigma * rng.standard_normal(3)
    for k in range(n - 1):  # a kick's path: about 1500 steps
        x[k + 1] = x[k] + b * v[k] + noise[k, :, 0]
        v[k + 1] = a * v[k] + noise[k, :, 1]
    return (TargetPath(OU_STEP * np.arange(n), target + x,
                       f"OU velocity σ = ({_text(sigma)}) m/s, τ = {tau:g} s (position its integral), seed {seed}"), v)


def from_csv(path) -> TargetPath:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"replan.target_csv: cannot read {path}: {exc.strerror or exc}") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
    if rows and not _numeric(rows[0]):
        rows = rows[1:]  # a header line
    try:
        table = np.array([[float(v) for v in r] for r in rows], float)
    except ValueError:
        raise ConfigError(f"replan.target_csv: {path} must hold numbers: t, x, y, z per line") from None
    if table.ndim != 2 or table.shape[1] != 4 or len(table) < 1:
        raise ConfigError(f"replan.target_csv: {path} needs lines of 4 columns (t, x, y, z), got {table.shape}")
    if not np.all(np.isfinite(table)) or np.any(np.diff(table[:, 0]) <= 0):
        raise ConfigError(f"replan.target_csv: {path}: the times must be finite and increasing")
    return TargetPath(table[:, 0], table[:, 1:], f"table {path.name} ({len(table)} points)")


def target_path(cfg, horizon: float, seed: int | None = None) -> TargetPath:
    """The target path of a run spec (or its resolved dict; ``seed`` overrides ``replan.seed``:
    the study's runs)."""
    spec = as_spec(cfg)
    r, target = spec.replan, spec.kick.target
    planar = spec.problem == "athlete_front_kick"
    motion = r.target_motion
    if motion == "jump":
        path = jump(target, r.jump_offset, r.jump_time, horizon)
    elif motion == "constant_velocity":
        path = constant_velocity(target, r.velocity, horizon)
    elif motion == "random" and r.ou_state == "velocity":
        path = integrated_ornstein_uhlenbeck(target, r.ou_sigma, r.ou_time, horizon,
                                             r.seed if seed is None else seed, planar)[0]
    elif motion == "random":
        path = ornstein_uhlenbeck(target, r.ou_sigma, r.ou_time, horizon, r.seed if seed is None else seed, planar)
    else:
        if not r.target_csv:
            raise ConfigError("replan.target_motion = 'csv' needs replan.target_csv (a file of t, x, y, z lines)")
        path = from_csv(r.target_csv)
    if planar and np.any(np.abs(path.positions[:, 1]) > 0):
        raise ConfigError("replan: the planar front kick's target moves in the e1-e3 plane; its e2 must stay 0")
    return path


class TargetPredictor:
    """Where the controller aims: the target's predicted position at the plan's impact time.

    ``none``: where the target is now (no model of its motion). ``ou_mean``: the conditional mean
    of the Ornstein–Uhlenbeck model the random motion is drawn from, ``m + (X_t - m) e^{-T/τ}``
    (the controller knows the nominal target m and the correlation time τ: an assumption, the
    best predictor in the mean-square sense for that process); for the OU-velocity model
    (``state = "velocity"``) the conditional mean is ``X_t + V_t τ (1 - e^{-T/τ})``, with ``V_t``
    estimated from the last two measured positions (one period apart; zero at the first).
    ``velocity``: the latest position
    moved on by the velocity estimated from the last two measurements (one period apart), for
    ``T``: exact for a constant velocity, noise for a path that is not differentiable.
    """

    def __init__(self, kind: str, nominal, tau: float, state: str = "position"):
        self.kind, self.nominal, self.tau, self.state = kind, np.asarray(nominal, float), tau, state
        self.last: tuple[float, np.ndarray] | None = None

    def reset(self):
        self.last = None

    def __call__(self, t: float, seen, remaining: float) -> np.ndarray:
        seen = np.asarray(seen, float)
        previous, self.last = self.last, (t, seen)
        if self.kind == "ou_mean" and self.state == "velocity":
            if previous is None or t <= previous[0]:
                return seen
            velocity = (seen - previous[1]) / (t - previous[0])
            return seen + velocity * self.tau * -math.expm1(-max(remaining, 0.0) / self.tau)
        if self.kind == "ou_mean":
            return self.nominal + (seen - self.nominal) * math.exp(-max(remaining, 0.0) / self.tau)
        if self.kind == "velocity" and previous is not None and t > previous[0]:
            return seen + (seen - previous[1]) / (t - previous[0]) * max(remaining, 0.0)
        return seen


def predictor(cfg) -> TargetPredictor:
    spec = as_spec(cfg)
    r = spec.replan
    return TargetPredictor(r.predict, spec.kick["target"], r.ou_time, r.ou_state)


def _numeric(row) -> bool:
    try:
        [float(v) for v in row]
        return True
    except ValueError:
        return False


def _text(v) -> str:
    return ", ".join(f"{c:g}" for c in np.asarray(v, float))
