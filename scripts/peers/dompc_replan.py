"""The peer of kickocp replan: the same closed loop with do-mpc's MPC (pip install do-mpc).

do-mpc (CasADi-based, Ipopt) transcribes by orthogonal collocation over a horizon of fixed
steps, and has no terminal equality constraints. So, as close as it allows to kickocp's NLP:
the kick in normalised time τ ∈ [0, 1] (the dynamics scaled by the remaining time T, a
time-varying parameter set each step to the offline plan's arrival minus the clock: the
remaining time is not free here), N collocation intervals, the same torque box and the
torque-velocity rows (``set_nl_cons``), the same effort term, and ``-speed + W |toe - target|²``
at the end (W = 1e5 per m²: 1 mm costs 0.1 m/s of speed). Each step is ``mpc.make_step(x)``: Ipopt to
convergence, warm-started by do-mpc from its last solution. The plant and the target path are
kickocp's (:class:`kickocp.replan.loop.Plant`), torques held over the period.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

MISS_WEIGHT = 1e5


def build_mpc(setup):
    import do_mpc

    problem, N = setup.problem, setup.nlp.N
    nx, nu = problem.nx, problem.nu
    model = do_mpc.model.Model("continuous")
    x = model.set_variable("_x", "x", (nx, 1))
    u = model.set_variable("_u", "u", (nu, 1))
    T = model.set_variable("_tvp", "T")
    target = model.set_variable("_tvp", "target", (3, 1))
    model.set_rhs("x", T * problem.dynamics(x, u))
    params = problem.parameters
    where, _ = params._slices["kick.target"]
    pvec = ca.vertcat(ca.DM(params.values)[: where.start], target, ca.DM(params.values)[where.stop:])
    running = problem.with_parameters("running_cost")(x, u, pvec) * T
    toe_miss = problem.outputs["toe_position"](x) - target
    speed_cost = problem.with_parameters("terminal_cost")(x, pvec)
    model.set_expression("running", running)
    model.set_expression("terminal", speed_cost + MISS_WEIGHT * ca.sumsqr(toe_miss))
    for pc in problem.mixed_path_constraints:
        model.set_expression("torque_velocity", pc.function(x, u))
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = 1.0 / N
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0, "ipopt.tol": 1e-8,
                                "ipopt.bound_relax_factor": 0.0}
    mpc.set_objective(mterm=model.aux["terminal"], lterm=model.aux["running"])
    mpc.set_rterm(u=0.0)
    box = problem.control_bounds
    mpc.bounds["lower", "_u", "u"] = box.lower
    mpc.bounds["upper", "_u", "u"] = box.upper
    xb = problem.state_bounds
    mpc.bounds["lower", "_x", "x"] = np.where(np.isfinite(xb.lower), xb.lower, -1e20)
    mpc.bounds["upper", "_x", "x"] = np.where(np.isfinite(xb.upper), xb.upper, 1e20)
    for pc in problem.mixed_path_constraints:
        mpc.set_nl_cons("torque_velocity", model.aux["torque_velocity"], ub=pc.bounds.upper)
    state = {"T": 0.3, "target": np.zeros(3)}
    template = mpc.get_tvp_template()

    def tvp(_t):
        for k in range(N + 1):
            template["_tvp", k, "T"] = state["T"]
            template["_tvp", k, "target"] = state["target"]
        return template

    mpc.set_tvp_fun(tvp)
    mpc.setup()
    return mpc, state


def run_peer(setup, path) -> dict:
    """The closed loop with do-mpc: per-step wall and CPU times, the miss at impact."""
    mpc, state = build_mpc(setup)
    period = setup.period
    _, _, T_plan = setup.nlp.layout.unpack(setup.w0)
    x, t = setup.x_start.copy(), 0.0
    mpc.x0 = x
    state["T"], state["target"] = T_plan, path(0.0)
    mpc.set_initial_guess()
    steps, cpu = [], []
    while True:
        remaining = T_plan - t
        state["T"], state["target"] = max(remaining, 1e-3), path(t)
        start, start_cpu = time.perf_counter(), time.thread_time()
        u = np.asarray(mpc.make_step(x)).ravel()
        steps.append(time.perf_counter() - start)
        cpu.append(time.thread_time() - start_cpu)
        hold = min(period, remaining)
        _, states = setup.plant.hold(x, t, hold, u)
        x, t = states[-1], t + hold
        if remaining <= period * (1 + 1e-9):
            break
    toe = np.asarray(setup.nlp.toe_position(x)).ravel()
    return {"step_s": np.array(steps), "cpu_s": np.array(cpu), "miss_m": float(np.linalg.norm(toe - path(t))),
            "toe_speed": float(np.linalg.norm(np.asarray(setup.nlp.toe_velocity(x)).ravel()))}
