"""The Lie layer against scipy's rotations (an independent implementation) and finite differences."""

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kickocp import lie


def to_scipy(q):
    q = np.asarray(q, float).ravel()
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])  # scipy is scalar-last


def random_rotor(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def num(x):
    return np.asarray(ca.DM(x)).ravel()


def test_product_and_rotation_match_scipy(rng):
    for _ in range(20):
        p, q, v = random_rotor(rng), random_rotor(rng), rng.normal(size=3)
        np.testing.assert_allclose(num(lie.rotate(q, v)), to_scipy(q).apply(v), rtol=1e-12, atol=1e-13)
        composed = to_scipy(lie.qmul(p, q).full())
        np.testing.assert_allclose(composed.as_matrix(), (to_scipy(p) * to_scipy(q)).as_matrix(), atol=1e-13)
        np.testing.assert_allclose(np.asarray(lie.rotation_matrix(q)), to_scipy(q).as_matrix(), atol=1e-13)
        np.testing.assert_allclose(num(lie.qmul(q, lie.qconj(q))), [1, 0, 0, 0], atol=1e-15)


def test_exp_and_log_match_scipy(rng):
    for _ in range(20):
        v = rng.normal(size=3) * rng.uniform(0, 1)
        q = num(lie.exp(v))
        np.testing.assert_allclose(to_scipy(q).as_matrix(), Rotation.from_rotvec(v).as_matrix(), atol=1e-13)
        np.testing.assert_allclose(num(lie.log(q)), v, rtol=1e-12, atol=1e-14)
        w = random_rotor(rng)
        back = num(lie.exp(lie.log(w)))
        assert min(np.max(np.abs(back - w)), np.max(np.abs(back + w))) < 1e-13  # double cover
    # The small-angle branches are continuous with the exact ones.
    for tiny in (1e-9, 1e-7, 1e-5):
        v = np.array([tiny, -2 * tiny, 0.5 * tiny])
        np.testing.assert_allclose(num(lie.exp(v)), to_scipy(num(lie.exp(v))).as_quat()[[3, 0, 1, 2]], atol=1e-16)
        np.testing.assert_allclose(num(lie.log(lie.exp(v))), v, rtol=1e-9)


def test_cayley_is_unit_and_agrees_with_exp_to_second_order(rng):
    for _ in range(50):
        v = rng.normal(size=3) * 3
        q = num(lie.cayley(v))
        assert abs(np.linalg.norm(q) - 1) < 1e-15
        np.testing.assert_allclose(num(lie.cayley_inverse(q)), v, rtol=1e-12)
    v = rng.normal(size=3)
    errors = [np.linalg.norm(num(lie.cayley(s * v)) - num(lie.exp(s * v))) for s in (1e-1, 1e-2)]
    assert errors[1] / errors[0] < 1.2e-3  # third order: the maps agree to second order


def test_dictionary_of_spec_section_1():
    b1, b2, b3 = (lie.bivector_to_quaternion(e) for e in (lie.E1, lie.E2, lie.E3))
    # b1 b2 = e2e3 e3e1 = e2e1 = -b3 and b_k^2 = -1, as in the geometric algebra.
    np.testing.assert_allclose(num(lie.qmul(b1, b2)), num(-b3))
    np.testing.assert_allclose(num(lie.qmul(b2, b2)), [-1, 0, 0, 0])
    # The rotor cos(θ/2) - sin(θ/2) b2 rotates by θ about e2: -e3 turns towards -e1.
    theta = 0.7
    w = ca.DM([np.cos(theta / 2), 0, 0, 0]) - np.sin(theta / 2) * b2
    np.testing.assert_allclose(num(w), num(lie.exp(theta * lie.E2)), atol=1e-16)
    np.testing.assert_allclose(num(lie.rotate(w, [0, 0, -1])), [-np.sin(theta), 0, -np.cos(theta)], atol=1e-15)
    # docs/model.md §3's terminal hip rotor exp(-π/2 b2) exp(π/4 b1) = -(b3 + b2)/√2.
    target = lie.qmul(lie.exp(np.pi * lie.E2), lie.exp(-np.pi / 2 * lie.E1))
    np.testing.assert_allclose(num(target), num(-(b3 + b2) / np.sqrt(2)), atol=1e-15)


def test_brackets(rng):
    a, b, m = rng.normal(size=(3, 3))
    A, B = lie.bivector_to_quaternion(a), lie.bivector_to_quaternion(b)
    commutator = 0.5 * (lie.qmul(A, B) - lie.qmul(B, A))
    np.testing.assert_allclose(num(lie.quaternion_to_bivector(commutator)), num(lie.commutator(a, b)), atol=1e-14)
    assert abs(float(commutator[0])) < 1e-15
    # ad* is the dual of ad.
    assert abs(np.dot(num(lie.ad_star(a, b)), m) - np.dot(b, num(lie.ad(a, m)))) < 1e-13


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_right_gradient_against_finite_differences(rng, sym):
    c = rng.normal(size=3)
    f_numpy = lambda R: R.apply(c)[2] ** 2 + R.apply(c)[0]  # noqa: E731
    f_casadi = lambda w: lie.rotate(w, c)[2] ** 2 + lie.rotate(w, c)[0]  # noqa: E731
    w = sym.sym("w", 4)
    grad = ca.Function("g", [w], [lie.right_gradient(f_casadi, [w], [ca.DM.eye(3)])])
    for _ in range(5):
        q = random_rotor(rng)
        fd = []
        for k in range(3):
            step = 1e-6 * np.eye(3)[k]
            plus = f_numpy(to_scipy(q) * Rotation.from_rotvec(step))
            minus = f_numpy(to_scipy(q) * Rotation.from_rotvec(-step))
            fd.append((plus - minus) / 2e-6)
        np.testing.assert_allclose(num(grad(q)), fd, rtol=1e-8, atol=1e-9)


def test_right_derivative_is_the_time_derivative(rng):
    w = ca.SX.sym("w", 4)
    omega = rng.normal(size=3)
    r = ca.DM([0.1, -0.3, -1.0])
    rate = ca.Function("r", [w], [lie.right_derivative(lambda q: lie.rotate(q, r), [w], [ca.DM.eye(3)], omega)])
    q = random_rotor(rng)
    # d/dt R(t) r with body velocity ω: R (ω × r).
    np.testing.assert_allclose(num(rate(q)), to_scipy(q).apply(np.cross(omega, np.asarray(r).ravel())), atol=1e-13)
