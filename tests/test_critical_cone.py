"""The second-order verdict on the critical cone (kickocp.second_order.critical_cone_minimum).

Small NLPs whose answer is known by hand, each at the origin with weakly active bounds (at the
bound, multiplier zero): the tangent space of the strongly active constraints leaves them free,
and the reduced Hessian there is indefinite in every case. Only the cone, where a weakly active
bound may be left toward its feasible side alone, tells them apart; imposing the bounds as
equalities (the earlier rule) called all three "degenerate".
"""

from __future__ import annotations

import numpy as np
import pytest

from kickocp.nlp import NLP
from kickocp.second_order import LagrangianDerivatives, certificate, critical_cone_minimum


def _nlp(objective):
    """min objective(x, y1, y2) s.t. y1 >= 0, y2 >= 0 (x free), at the origin with zero multipliers."""
    nlp = NLP()
    v = nlp.variable("v", 3, 1, lower=[-np.inf, 0.0, 0.0], upper=[np.inf, np.inf, np.inf])
    nlp.parameter("problem", [0.0])
    nlp.minimize(objective(v[0], v[1], v[2]))
    return certificate(LagrangianDerivatives(nlp), np.zeros(3), [0.0], np.zeros(0), np.zeros(3), nlp.bounds())


def test_copositive_on_the_cone_is_a_strict_local_minimum():
    # f = x² + y1² + y2² + 3 y1 y2: eigenvalue -1/2 along (0, 1, -1), which leaves y ≥ 0; on
    # y ≥ 0, f ≥ x² + y1² + y2² > 0 away from 0: a strict local minimum, the least curvature on the
    # cone 1 (along x, or y1 or y2 alone)
    cert = _nlp(lambda x, y1, y2: x**2 + y1**2 + y2**2 + 3 * y1 * y2)
    assert cert.weakly_active == 2 and cert.tangent_dimension == 3
    assert cert.verdict == "strict local minimum"
    assert cert.min_eigenvalue == pytest.approx(2.0)  # d ᵀ∇²f d = 2 at d = (1, 0, 0): the Hessian's, twice f's


def test_negative_curvature_toward_the_feasible_side_is_a_saddle():
    # f = x² - y1² + y2²: y1 > 0 is feasible and lowers f
    cert = _nlp(lambda x, y1, y2: x**2 - y1**2 + y2**2)
    assert cert.verdict == "saddle" and cert.min_eigenvalue == pytest.approx(-2.0)
    assert cert.direction == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)  # into the feasible side


def test_zero_curvature_on_the_cone_is_degenerate():
    # f = x² + y1 y2: negative along (0, 1, -1), but ≥ 0 on y ≥ 0 and 0 along either axis
    cert = _nlp(lambda x, y1, y2: x**2 + y1 * y2)
    assert cert.verdict == "degenerate" and cert.min_eigenvalue == pytest.approx(0.0, abs=1e-12)


def test_cone_minimum_against_sampled_directions():
    """Random quadratic forms on a random subspace and cone: the enumerated minimum against the
    least Rayleigh quotient of many sampled cone directions (never below it, and close)."""
    rng = np.random.default_rng(3)
    for trial in range(5):
        n, k, m = 6, 4, 3
        Z = rng.standard_normal((n, k))
        L = np.linalg.cholesky(Z.T @ Z)
        Q = np.linalg.solve(L, Z.T).T
        H = rng.standard_normal((n, n))
        H = H + H.T
        W = Q.T @ H @ Q
        G = rng.standard_normal((m, n))
        best, direction = critical_cone_minimum(Z, L, W, G, 1e-12)
        samples = Q @ rng.standard_normal((k, 200000))
        samples = samples[:, np.all(G @ samples >= 0, axis=0)]
        samples /= np.linalg.norm(samples, axis=0)
        sampled = np.min(np.einsum("ij,ik,kj->j", samples, H, samples))
        assert best <= sampled + 1e-12 and sampled - best < 0.05 * max(1.0, abs(best))
        assert direction @ H @ direction == pytest.approx(best) and np.all(G @ direction >= -1e-10)


def test_the_enumeration_has_a_cap():
    Z = np.eye(3)
    assert critical_cone_minimum(Z, np.eye(3), np.eye(3), np.ones((11, 3)), 1e-8) is None


def test_active_set_weighs_multipliers_by_their_bounds_and_reads_slack_against_them():
    from kickocp.implied_bounds import _active

    inf = np.inf
    lower = np.array([-inf, -inf, -inf, -inf])
    upper = np.array([90.0, 90.0, 1.0, 90.0])
    # a torque bound at 90 N m with 5e-7 s per N m (weighs 4.5e-5 s); one at 1.08e-6 of its
    # bound with 1.06e-3 / 90 (an interior point's s λ = μ: active, just outside active_tol);
    # a dimensionless row at its bound with 1e-2; a bound 1 % away with a multiplier of 1e-9
    values = np.array([90.0, 90.0 * (1 - 1.08e-6), 1.0, 89.1])
    multipliers = np.array([5e-7, 1.06e-3 / 90, 1e-2, 1e-9])
    strong, weak = _active(values, lower, upper, multipliers, 1e-6)
    assert strong.tolist() == [True, True, True, False] and not weak.any()
    # the same with the first variable in units ten times larger (bound 9, multiplier x 10): same sets
    scaled = _active(values * [0.1, 1, 1, 1], lower, upper * [0.1, 1, 1, 1], multipliers * [10, 1, 1, 1], 1e-6)
    assert [m.tolist() for m in scaled] == [strong.tolist(), weak.tolist()]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["athlete_front_kick", "athlete_front_kick_min_time", "athlete_roundhouse_kick",
                                  "athlete_roundhouse_kick_min_time"])
def test_the_four_athlete_defaults_are_decided(name, default_solve):
    """docs/athlete.md "The second-order verdict": each a strict local minimum (the roundhouse
    min_time was degenerate: 9 torque bounds weakly active in N m units)."""
    so = default_solve(name).summary["second_order"]
    assert so["verdict"] == "strict local minimum" and so["weakly_active"] == 0
    assert so["min_eigenvalue"] > so["tolerance"]
