"""kickocp.implied_bounds: a bound on a variable that an equality row fixes alone is set aside
before the certificate reads the active set (the athlete kicks' knee at rest)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from kickocp.config import load_config, with_values
from kickocp.implied_bounds import singly_fixed, without_implied_bounds
from kickocp.direct import solve


def test_singly_fixed_finds_the_rows_with_one_nonzero():
    J = ca.DM([[1.0, 0.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 3.0]])
    assert singly_fixed(ca.sparsify(J), [True, True, True]).tolist() == [True, False, True]
    assert singly_fixed(ca.sparsify(J), [False, True, True]).tolist() == [False, False, True]  # an inequality fixes nothing
    J[0, 1] = 0.0  # a structural zero stored as a value is no coupling
    assert singly_fixed(J, [True, False, False]).tolist() == [True, False, False]
    bounds = {"lbx": [0.0, 0.0, 0.0], "ubx": [1.0, 1.0, 1.0], "lbg": [0.0, 0.0, 0.0], "ubg": [0.0, 1.0, 0.0]}
    out, lam = without_implied_bounds(ca.sparsify(J), bounds, [5.0, 6.0, 7.0])
    assert out["ubx"].tolist() == [np.inf, 1.0, np.inf] and lam.tolist() == [0.0, 6.0, 0.0]


def test_athlete_front_kick_is_certified_a_strict_minimum():
    # Measured before: "degenerate", 51 weakly active bounds (the knee bound at t = 0 carried a
    # multiplier of 1764 and set the threshold for all of them).
    cfg = with_values(load_config("configs/athlete_front_kick_min_time.toml"),
                      {"mesh": {"refine": False}, "kick": {"start": "guess"}, "verify": {"max_defect": 1e-2}})
    result = solve(cfg)
    so = result.summary["second_order"]
    assert result.solved and so["verdict"] == "strict local minimum"
    assert so["weakly_active"] == 0 and so["min_eigenvalue"] > 100 * so["tolerance"]


def test_equality_multipliers_set_no_scale_for_the_inequalities():
    from kickocp.implied_bounds import inequality_scale

    assert inequality_scale([1e4, 3e-3, -2.0], [True, False, False]) == 2.0
    assert inequality_scale([1e4, 3e-3], [True, False]) == 1.0  # at least 1
    # the torque formulation's front min_time: the torque-velocity rows on the bang-bang arcs were
    # all weakly active against the dynamics' multipliers (31, "degenerate")
    cfg = with_values(load_config("configs/athlete_front_kick_min_time.toml"),
                      {"mesh": {"refine": False}, "strength": {"formulation": "torque"}, "kick": {"start": "guess"}})
    so = solve(cfg).summary["second_order"]
    assert so["verdict"] == "strict local minimum" and so["weakly_active"] == 0
