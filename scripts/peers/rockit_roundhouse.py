"""The roundhouse kick as a plain rockit script (multiple shooting, RK4 x4): scripts/bench.py's peer.

The model equations are kickocp's (the same CasADi function). rockit's RK4 integrates the
quaternion in the ambient space (it does not stay exactly unit), kickocp's RKMK4 on the group;
the guess is kickocp's lift guess written as expressions in t. Usage: python rockit_roundhouse.py N
"""

import json
import math
import sys
import time

t_start = time.perf_counter()
import casadi as ca  # noqa: E402
from rockit import FreeTime, MultipleShooting, Ocp  # noqa: E402

from kickocp.models import RoundhouseKick  # noqa: E402

N = int(sys.argv[1])
model = RoundhouseKick()
axis, angle = ca.DM([0.0, 1.0, 1.0]) / math.sqrt(2), math.pi
target = ca.vertcat(math.cos(angle / 2), math.sin(angle / 2) * axis)

t_build = time.perf_counter()
ocp = Ocp(T=FreeTime(2.0))
states = [ocp.state() for _ in range(model.nx)]
x = ca.vertcat(*states)
u = ocp.control(model.nu)
xdot = model.dynamics(x, u)
for k, state in enumerate(states):
    ocp.set_der(state, xdot[k])
v = model.velocities(x)
ocp.add_objective(ocp.integral(1 + 0.5 * ca.sumsqr(u[0:3]) + 0.25 * u[3] ** 2))
q = x[0:4]
rest = [1, 0, 0, 0, 0, 0, 0, 0, 0]
ocp.subject_to(ocp.at_t0(x) == ca.DM(rest))
target_conj = ca.vertcat(target[0], -target[1:4])
w0, wv, qv = target_conj[0], target_conj[1:4], q[1:4]
orientation_error = w0 * qv + q[0] * wv + ca.cross(wv, qv)  # vec(target⁻¹ ⊗ q)
ocp.subject_to(ocp.at_tf(orientation_error) == 0)
ocp.subject_to(ocp.at_tf(x[4]) == 0)
ocp.subject_to(ocp.at_tf(v[0:3]) == 0)
ocp.subject_to(ocp.at_tf(v[3]) >= 0)
ocp.subject_to(-math.pi <= (states[4] <= 0))
ocp.subject_to(0.1 <= (ocp.T <= 20.0))
s = ocp.t / ocp.T
sigma = s**2 * (3 - 2 * s)
guess_q = ca.vertcat(ca.cos(sigma * angle / 2), ca.sin(sigma * angle / 2) * axis)
guess_knee = -ca.sin(math.pi * s) ** 2
for k in range(4):
    ocp.set_initial(states[k], guess_q[k])
ocp.set_initial(states[4], guess_knee)
ocp.solver("ipopt", {"ipopt": {"tol": 1e-10, "print_level": 0, "sb": "yes", "max_iter": 1000,
                               "honor_original_bounds": "yes"}, "print_time": False})
ocp.method(MultipleShooting(N=N, M=4, intg="rk"))
t_solve = time.perf_counter()
sol = ocp.solve()
t_end = time.perf_counter()
stats = sol.stats
_, qs = sol.sample(ca.vertcat(*states[0:4]), grid="control")
unit = float(max(abs(math.sqrt(sum(c * c for c in row)) - 1) for row in qs.tolist()))
print(json.dumps({"cost": float(sol.value(ocp.objective)), "final_time": float(sol.value(ocp.T)),
                  "iterations": int(stats["iter_count"]), "success": bool(stats["success"]),
                  "declare_time_s": t_solve - t_build, "build_and_solve_time_s": t_end - t_solve,
                  "unit_norm_error": unit, "script_time_s": t_end - t_start}))
