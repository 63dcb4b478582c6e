"""A plain CasADi Opti script of the planar athlete max_speed problem (docs/model.md §7), for the benchmark.

What a user writes without kickocp: Radau-3 collocation with one torque per interval, the same
model equations (kickocp's CasADi dynamics, toe position and velocity), the same limits, target,
effort term and N; one solve from a plain guess (rest, t1 = 0.4 s, or --guess line: the joint
angles interpolated linearly from rest to the pose with the toe on the target). Prints one JSON
line: cost, toe speed, t1, iterations, status, solve time.

    python scripts/peers/opti_athlete.py [N] [--guess rest|line] [--roundhouse]

``--roundhouse``: configs/athlete_roundhouse_kick.toml, the quaternion collocated as four numbers
(no group chart: what a plain script does), kept unit at the nodes by |q|² = 1, the thigh cone at
the nodes, the speed along the strike direction.
"""

from __future__ import annotations

import json
import sys
import time

import casadi as ca
import numpy as np

from kickocp.config import load_config
from kickocp.kicks.athlete import toe_functions
from kickocp.kicks.athlete_guess import end_pose
from kickocp.kicks.athlete_limits import build_model, joints_of, strength_limits, velocity_terms


def main(N=40, guess="rest", roundhouse=False):
    cfg = load_config("configs/athlete_roundhouse_kick.toml" if roundhouse else "configs/athlete_front_kick.toml")
    model = build_model(cfg)
    lim = strength_limits(cfg)
    joints = joints_of(cfg["problem"])
    toe_p, toe_v = toe_functions(model)
    f = model.dynamics
    nx, nu = model.nx, model.nu
    tau = ca.collocation_points(3, "radau")
    nodes = [0.0] + list(tau)
    C = np.zeros((4, 4))
    for j in range(4):
        p = np.poly1d([1.0])
        for r in range(4):
            if r != j:
                p *= np.poly1d([1.0, -nodes[r]]) / (nodes[j] - nodes[r])
        C[j] = np.polyder(p)(nodes)
    B = [np.polyint(np.poly1d(np.poly([t for t in tau if t != tj])) / np.prod([tj - t for t in tau if t != tj]))(1.0) for tj in tau]
    T0 = {j.control: lim[j.positive].T0 for j in joints}  # effort scales: the positive directions
    upper = [lim[j.positive].T0 for j in sorted(joints, key=lambda j: j.control)]
    lower = [-lim[j.negative].T0 for j in sorted(joints, key=lambda j: j.control)]

    opti = ca.Opti()
    T = opti.variable()
    X = opti.variable(nx, N + 1)
    Xc = [opti.variable(nx, 3) for _ in range(N)]
    U = opti.variable(nu, N)
    h = T / N
    effort = 0
    rows = []
    for k in range(N):
        Z = ca.horzcat(X[:, k], Xc[k])
        for j in range(1, 4):
            xj = Xc[k][:, j - 1]
            opti.subject_to(h * f(xj, U[:, k]) == ca.mtimes(Z, C[:, j]))
            effort += B[j - 1] * h * sum((U[i, k] / T0[i]) ** 2 for i in range(nu))
        opti.subject_to(X[:, k + 1] == Xc[k][:, 2])  # Radau: the last point is the end
        for x in [X[:, k]] + [Xc[k][:, j] for j in range(3)]:
            rows += velocity_terms(joints, lim, x, U[:, k], model.velocities(x))[1]
    opti.subject_to(ca.vertcat(*rows) <= 1)
    for i in range(nu):
        opti.subject_to(opti.bounded(lower[i], U[i, :], upper[i]))
    a = cfg["athlete"]
    knee = model.nq - 1
    for Y in [X] + Xc:  # the anatomical ranges at the nodes and the collocation points
        opti.subject_to(opti.bounded(a["knee_range"][0], Y[knee, :], a["knee_range"][1]))
        if not roundhouse:
            opti.subject_to(opti.bounded(a["hip_range"][0], Y[0, :], a["hip_range"][1]))
    lo, hi = cfg["kick"]["final_time"]
    opti.subject_to(opti.bounded(lo, T, hi))
    start = np.zeros(nx)
    if roundhouse:
        start[0] = 1.0
        for k in range(1, N + 1):
            q = X[:4, k]
            opti.subject_to(ca.sumsqr(q) == 1)
            opti.subject_to(1 - 2 * (q[1] ** 2 + q[2] ** 2) >= np.cos(a["thigh_cone"]))
    opti.subject_to(X[:, 0] == start)
    opti.subject_to(toe_p(X[:, N]) == ca.DM(cfg["kick"]["target"]))
    v = toe_v(X[:, N])
    d = cfg["kick"]["strike_direction"]
    speed = ca.dot(v, ca.DM(d) / np.linalg.norm(d)) if d else ca.sqrt(ca.dot(v, v) + 1e-12)
    opti.minimize(-speed + 1e-3 * effort)
    opti.set_initial(T, 0.4)
    rest = np.tile(start[:, None], (1, N + 1))
    opti.set_initial(X, rest)
    for k in range(N):
        opti.set_initial(Xc[k], rest[:, :3])
    if guess == "line":
        pose = end_pose(model, cfg)
        s = np.linspace(0, 1, N + 1)
        q0 = start[: model.nq]
        opti.set_initial(X[: model.nq, :], q0[:, None] + np.outer(pose - q0, s))
        for k in range(N):
            opti.set_initial(Xc[k][: model.nq, :], q0[:, None] + np.outer(pose - q0, (k + np.asarray(tau)) / N))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000, "tol": 1e-8})
    t = time.perf_counter()
    try:
        sol = opti.solve()
        status, get = "solved", sol.value
    except RuntimeError:
        status, get = "failed", opti.debug.value
    elapsed = time.perf_counter() - t
    stats = opti.stats()
    print(json.dumps({"cost": float(get(opti.f)), "toe_speed": float(get(speed)), "t1": float(get(T)),
                      "iterations": int(stats.get("iter_count", -1)), "status": status,
                      "return_status": stats.get("return_status"), "solve_time_s": elapsed, "guess": guess, "N": N,
                      "problem": cfg["problem"]}))


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    g = sys.argv[sys.argv.index("--guess") + 1] if "--guess" in sys.argv else "rest"
    args = [x for x in args if x != g]
    main(int(args[0]) if args else 40, g, "--roundhouse" in sys.argv)
