"""Shared fixtures: a real planar result (solved once per session), the shipped configs' default
solves (each once per session), and a synthetic spatial one.

Every test process does its dense linear algebra on one BLAS thread: the athlete optima differ in
the sixth digit between one and two OpenBLAS threads (roundhouse at 1.050 m: t1 0.302433 s against
0.303212 s), and docs/ quote the one-thread figures. The variables are set before numpy is imported
here, so they also reach every subprocess a test starts (CLI runs, scripts, Dask workers, pytest-xdist
workers); threadpoolctl covers a BLAS that a plugin loaded earlier.
"""

from __future__ import annotations

import fcntl
import math
import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from kickocp import load, load_config, resolve, solve  # noqa: E402
from kickocp.folders import digest  # noqa: E402
from kickocp.result import Result  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def one_blas_thread():
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="session")
def shared_solve(tmp_path_factory):
    """``shared_solve(config)``: ``kickocp.solve(config)`` (any method), solved on first use and
    shared for the session by every test and every pytest-xdist worker. Read-only: a test that
    changes the result copies it.

    The first worker to ask solves and saves the result in the run's common temporary folder,
    under a lock and a name hashed from the resolved config; the others wait for it and load it (a
    saved result loads bit for bit: summary.json's floats round-trip, trajectory.npz is binary)."""
    run_temp = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):  # each worker's folder sits in the run's
        run_temp = run_temp.parent
    shared = run_temp / "shared_solves"
    shared.mkdir(exist_ok=True)
    solved = {}

    def shared_solve(config: dict) -> Result:
        cfg = resolve(config)
        key = digest(cfg)  # the result folders' hash of a resolved config
        if key not in solved:
            folder = shared / key
            with open(shared / f"{key}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
                if not (folder / "summary.json").is_file():
                    # saved without the dense replay (kickocp.replay: 0.1-0.25 s a result): a test
                    # that exports one replays it then, as for a result of an earlier kickocp
                    result = solve(cfg)
                    result.deferred = None
                    result.save(folder)
            solved[key] = load(folder)
        return solved[key]

    return shared_solve


@pytest.fixture(scope="session")
def default_solve(shared_solve):
    """``default_solve(name)``: :func:`shared_solve` of configs/<name>.toml as shipped (the default
    start strategy included)."""
    return lambda name: shared_solve(load_config(ROOT / "configs" / f"{name}.toml"))


@pytest.fixture(scope="session")
def planar_dir(tmp_path_factory):
    """The shipped planar front kick, solved by the direct method (N = 30 keeps it fast)."""
    from kickocp.config import apply_override

    cfg = apply_override(load_config("configs/planar_front_kick.toml"), "method.N=30")
    result = solve(cfg)
    assert result.solved
    return result.save(tmp_path_factory.mktemp("planar"))


@pytest.fixture(scope="session")
def planar_result(planar_dir):
    return load(planar_dir)


def _slerp(q0, q1, s):
    dot = float(np.dot(q0, q1))
    theta = math.acos(min(1.0, abs(dot)))
    q1 = q1 if dot >= 0 else -q1
    if theta < 1e-12:
        return q0
    return (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)


@pytest.fixture(scope="session")
def roundhouse_dir(tmp_path_factory):
    """A roundhouse-like result file: not a solution, a smooth spatial motion with the same
    arrays a roundhouse solve writes (hip quaternion, knee angle, world knee/foot positions).

    The hip turns from the identity to the terminal rotor of docs/model.md §3 while twisting, the knee
    flexes and re-extends; positions come from the shared leg model.
    """
    from kickocp import lie
    from kickocp.models.leg import Leg, LegParameters

    leg = Leg(LegParameters())
    n, t1 = 41, 1.7
    t = np.linspace(0.0, t1, n)
    s = t / t1
    smooth = s**2 * (3 - 2 * s)
    target = np.array([0.0, 0.0, 1.0, 1.0]) / math.sqrt(2)
    hip, knee_angle, knee, foot = [], [], [], []
    for sk, mk in zip(s, smooth):
        twist = np.asarray(lie.exp(np.array([0.0, 0.0, 0.8 * math.sin(math.pi * sk)]))).ravel()
        q = np.asarray(lie.qmul(_slerp(np.array([1.0, 0, 0, 0]), target, mk), twist)).ravel()
        beta = -1.3 * math.sin(math.pi * sk) ** 2
        qb = np.asarray(lie.planar_rotor(beta)).ravel()
        hip.append(q)
        knee_angle.append(beta)
        knee.append(np.asarray(leg.knee(q)).ravel())
        foot.append(np.asarray(leg.foot(q, qb)).ravel())
    hip = np.array(hip)
    state = np.column_stack([hip, knee_angle, np.zeros((n, 4))])
    state_names = ["hip_qw", "hip_qx", "hip_qy", "hip_qz", "knee_angle",
                   "hip_momentum_1", "hip_momentum_2", "hip_momentum_3", "knee_momentum"]
    control_names = ["hip_torque_1", "hip_torque_2", "hip_torque_3", "knee_torque"]
    t_control = t[:-1]
    control = np.column_stack([np.sin(3 * t_control), np.cos(2 * t_control), 0.3 * t_control, -np.sin(t_control)])
    from kickocp.kicks.geometry import leg_geometry
    from kickocp.models import RoundhouseKick

    summary = {"status": "solved", "message": "synthetic roundhouse-like motion (test fixture)",
               "cost": 3.0, "final_time": t1, "problem": "roundhouse_kick", "method": "synthetic", "config": {},
               "geometry": leg_geometry(RoundhouseKick(LegParameters()), si=False), "kickocp_version": "test"}
    arrays = {"t": t, "state": state, "t_control": t_control, "control": control,
              "state_names": np.array(state_names), "control_names": np.array(control_names),
              "hamiltonian": np.cos(t).reshape(-1, 1), "knee_position": np.array(knee),
              "foot_position": np.array(foot)}
    return Result(summary, arrays).save(tmp_path_factory.mktemp("roundhouse"))


@pytest.fixture(scope="session")
def roundhouse_result(roundhouse_dir):
    return load(roundhouse_dir)


@pytest.fixture(scope="session", autouse=True)
def summaries_follow_the_schema():
    """Every summary.json any test writes (through Result.save) is validated against the shipped
    JSON Schema (tests/result_schema.py): a writer that drifts from it fails the test that ran it."""
    from result_schema import validating_saves

    with validating_saves():
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
