"""The planar front kick as a plain rockit script: the peer that scripts/bench.py times.

The model equations are kickocp's own (the same CasADi function), so the comparison is about the
toolkits, not the physics. Usage: python rockit_planar.py METHOD N  (METHOD: collocation | ms)
"""

import json
import math
import sys
import time

t_start = time.perf_counter()
import casadi as ca  # noqa: E402
from rockit import MultipleShooting, Ocp, FreeTime, DirectCollocation  # noqa: E402

from kickocp.models import PlanarFrontKick  # noqa: E402

method, N = sys.argv[1], int(sys.argv[2])
a, b = (float(sys.argv[3]), float(sys.argv[4])) if len(sys.argv) > 4 else (1.0, 0.5)
model = PlanarFrontKick()

t_build = time.perf_counter()
ocp = Ocp(T=FreeTime(2.0))
hip_angle, knee_angle, hip_momentum, knee_momentum = (ocp.state() for _ in range(4))
x = ca.vertcat(hip_angle, knee_angle, hip_momentum, knee_momentum)
u = ocp.control(2)
xdot = model.dynamics(x, u)
for k, state in enumerate((hip_angle, knee_angle, hip_momentum, knee_momentum)):
    ocp.set_der(state, xdot[k])
v = model.velocities(x)
ocp.add_objective(ocp.integral(1 + a / 2 * u[0] ** 2 + b / 2 * u[1] ** 2))
ocp.subject_to(ocp.at_t0(x) == 0)
ocp.subject_to(ocp.at_tf(x[0]) == math.pi / 2)
ocp.subject_to(ocp.at_tf(x[1]) == 0)
ocp.subject_to(ocp.at_tf(v[0]) == 0)
ocp.subject_to(ocp.at_tf(v[1]) >= 0)
ocp.subject_to(-math.pi <= (knee_angle <= 0))
ocp.subject_to(0.1 <= (ocp.T <= 20.0))
s = ocp.t / ocp.T
ocp.set_initial(hip_angle, math.pi / 2 * s**2 * (3 - 2 * s))
ocp.set_initial(knee_angle, -ca.sin(math.pi * s) ** 2)
ocp.solver("ipopt", {"ipopt": {"tol": 1e-10, "print_level": 0, "sb": "yes", "max_iter": 1000,
                               "honor_original_bounds": "yes"}, "print_time": False})
if method == "ms":
    ocp.method(MultipleShooting(N=N, M=4, intg="rk"))
else:
    ocp.method(DirectCollocation(N=N, M=1, degree=3, scheme="radau"))
t_solve = time.perf_counter()
sol = ocp.solve()  # rockit transcribes and builds the NLP inside solve(), then runs Ipopt
t_end = time.perf_counter()
stats = sol.stats
function_time = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp"))
print(json.dumps({"cost": float(sol.value(ocp.objective)), "final_time": float(sol.value(ocp.T)),
                  "iterations": int(stats["iter_count"]), "success": bool(stats["success"]),
                  "declare_time_s": t_solve - t_build, "build_and_solve_time_s": t_end - t_solve,
                  "function_time_s": function_time, "script_time_s": t_end - t_start}))
