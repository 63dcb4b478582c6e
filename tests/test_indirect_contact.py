"""End contacts: the knee ends on its bound, so the rate at t1 must point inward."""

import numpy as np
import pytest

import kickocp
from kickocp.indirect.contact import pinned_bounds, with_tangential_arrival, wrong_way
from kickocp.indirect.pmp import PMPRefused
from kickocp.indirect.warmstart import check_interior_activity
from kickocp.kicks import build_problem
from kickocp.methods import solve


def planar_problem(path="configs/planar_front_kick.toml"):
    cfg = kickocp.load_config(path)
    problem = build_problem(cfg)
    return cfg, problem


def end_state(problem, knee_rate):
    """alpha = pi/2, beta = 0, e = 0 and the given knee rate n, as momenta pi = G (e, n)."""
    from kickocp.kicks.planar import build_model

    model = build_model(kickocp.load_config("configs/planar_front_kick.toml"))
    q = np.array([np.pi / 2, 0.0])
    return np.concatenate([q, np.asarray(model.metric(q)) @ [0.0, knee_rate]])


def test_the_knee_is_pinned_on_its_upper_bound_at_t1():
    _, problem = planar_problem()
    x1 = end_state(problem, 0.3)
    contacts = pinned_bounds(problem, x1)
    assert [(c.name, c.side) for c in contacts] == [("knee_angle", "upper")]
    # hip_angle is pinned too but has no finite bound there.
    assert not wrong_way(problem, contacts[0], x1)  # n > 0: arrives from below
    assert wrong_way(problem, contacts[0], end_state(problem, -0.3))  # n < 0: came from beta > 0
    touched = with_tangential_arrival(problem, contacts)
    assert touched.terminal.size == problem.terminal.size + 1
    assert touched.terminal.violation(end_state(problem, 0.0)) < 1e-15
    assert touched.terminal.violation(end_state(problem, 0.3)) == pytest.approx(0.3)


def test_contact_in_the_last_interval_is_allowed_but_not_inside():
    cfg, problem = planar_problem("configs/planar_front_kick_thesis.toml")
    direct = solve(cfg)
    t1, N = direct.final_time, direct.summary["N"]
    mult = direct["bound_multiplier:collocation_state"][1]
    tau = np.array([0.155051025721682, 0.644948974278318, 1.0])
    times = ((np.arange(N)[:, None] + tau) * t1 / N).ravel()
    active = times[np.abs(mult) > 1e-6]
    assert active.size and np.all(active > t1 - t1 / N)  # the knee touches its bound just before t1
    check_interior_activity(problem, direct)  # ... which is the end contact, not a constrained arc
    # The same multiplier a little earlier would be a constrained arc: refused.
    moved = kickocp.Result(direct.summary, dict(direct.arrays))
    shifted = np.array(mult)
    shifted[len(shifted) // 2] = 1.0
    bm = np.array(direct["bound_multiplier:collocation_state"])
    bm[1] = shifted
    moved.arrays["bound_multiplier:collocation_state"] = bm
    with pytest.raises(PMPRefused, match="knee_angle is active inside"):
        check_interior_activity(problem, moved)


def test_tangential_arrival_reaches_the_nlp_of_a_kick_with_a_parametric_target():
    """The roundhouse terminal set depends on its target (an NLP parameter): the appended
    ``d/dt knee_angle(t1) = 0`` must reach the NLP too, and be met by its solution."""
    from kickocp.indirect.contact import EndContact
    from kickocp.indirect.method import direct_config

    cfg = kickocp.resolve({"problem": "roundhouse_kick", "method": {"N": 12, "refine_from": 0}})
    problem = build_problem(cfg)
    first = solve(direct_config(cfg), problem=problem)
    assert first.solved and first["velocities"][-1, -1] > 0.5  # the free end: the knee still turning
    knee = problem.state_names.index("knee_angle")
    touched = with_tangential_arrival(problem, [EndContact(knee, "knee_angle", "upper")])
    second = solve(direct_config(cfg), init=first, problem=touched)
    assert second.solved and second["multiplier:terminal"].size == touched.terminal.size
    assert abs(second["velocities"][-1, -1]) < 1e-9
    assert touched.terminal.violation(second["state"][-1]) < 1e-9
    assert second.summary["boundary_residual"] < 1e-9
