"""A plain CasADi Opti script of the planar athlete max_speed problem (docs/model.md §7), for the benchmark.

What a user writes without kickocp: Radau-3 collocation with one torque per interval, the same
model equations (kickocp's CasADi dynamics, toe position and velocity), the same limits, target,
effort term and N; one solve from a plain guess (rest, t1 = 0.4 s, or --guess line: the joint
angles interpolated linearly from rest to the pose with the toe on the target). Prints one JSON
line: cost, toe speed, t1, iterations, status, solve time.

    python scripts/peers/opti_athlete_planar.py [N] [--guess rest|line]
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
from kickocp.kicks.athlete_limits import build_model, strength_limits


def main(N=40, guess="rest"):
    cfg = load_config("configs/athlete_front_kick.toml")
    model = build_model(cfg)
    lim = strength_limits(cfg)
    toe_p, toe_v = toe_functions(model)
    f = model.dynamics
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

    opti = ca.Opti()
    T = opti.variable()
    X = opti.variable(4, N + 1)
    Xc = [opti.variable(4, 3) for _ in range(N)]
    U = opti.variable(2, N)
    h = T / N
    T0 = {"hf": lim["hip_flexion"].T0, "he": lim["hip_extension"].T0, "ke": lim["knee_extension"].T0, "kf": lim["knee_flexion"].T0}
    effort = 0
    rows = []
    for k in range(N):
        Z = ca.horzcat(X[:, k], Xc[k])
        for j in range(1, 4):
            xj = Xc[k][:, j - 1]
            opti.subject_to(h * f(xj, U[:, k]) == ca.mtimes(Z, C[:, j]))
            effort += B[j - 1] * h * ((U[0, k] / T0["hf"]) ** 2 + (U[1, k] / T0["ke"]) ** 2)
        opti.subject_to(X[:, k + 1] == Xc[k][:, 2])  # Radau: the last point is the end
        for x in [X[:, k]] + [Xc[k][:, j] for j in range(3)]:
            w = model.velocities(x)
            rows += [U[0, k] / T0["hf"] + w[0] / lim["hip_flexion"].omega_max,
                     -U[0, k] / T0["he"] - w[0] / lim["hip_extension"].omega_max,
                     U[1, k] / T0["ke"] + w[1] / lim["knee_extension"].omega_max,
                     -U[1, k] / T0["kf"] - w[1] / lim["knee_flexion"].omega_max]
    opti.subject_to(ca.vertcat(*rows) <= 1)
    opti.subject_to(opti.bounded(-T0["he"], U[0, :], T0["hf"]))
    opti.subject_to(opti.bounded(-T0["kf"], U[1, :], T0["ke"]))
    for Y in [X] + Xc:  # the anatomical ranges at the nodes and the collocation points
        opti.subject_to(opti.bounded(-0.5, Y[0, :], 2.6))
        opti.subject_to(opti.bounded(-2.4, Y[1, :], 0.0))
    opti.subject_to(opti.bounded(0.05, T, 0.5))
    opti.subject_to(X[:, 0] == 0)
    opti.subject_to(toe_p(X[:, N]) == ca.DM(cfg["kick"]["target"]))
    v = toe_v(X[:, N])
    opti.minimize(-ca.sqrt(ca.dot(v, v) + 1e-12) + 1e-3 * effort)
    opti.set_initial(T, 0.4)
    if guess == "line":
        pose = end_pose(model, cfg)
        s = np.linspace(0, 1, N + 1)
        opti.set_initial(X[:2, :], np.outer(pose, s))
        for k in range(N):
            opti.set_initial(Xc[k][:2, :], np.outer(pose, (k + np.asarray(tau)) / N))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000, "tol": 1e-8})
    t = time.perf_counter()
    try:
        sol = opti.solve()
        status, get = "solved", sol.value
    except RuntimeError:
        status, get = "failed", opti.debug.value
    elapsed = time.perf_counter() - t
    stats = opti.stats()
    print(json.dumps({"cost": float(get(opti.f)), "toe_speed": float(get(ca.norm_2(v))), "t1": float(get(T)),
                      "iterations": int(stats.get("iter_count", -1)), "status": status,
                      "return_status": stats.get("return_status"), "solve_time_s": elapsed, "guess": guess, "N": N}))


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    g = sys.argv[sys.argv.index("--guess") + 1] if "--guess" in sys.argv else "rest"
    main(int(args[0]) if args and args[0] != g else 40, g)
