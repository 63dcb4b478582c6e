"""Quaternion rotors and the Lie-group calculus of docs/model.md §1, in CasADi.

Every function works on ``casadi.SX``, ``casadi.MX`` and ``casadi.DM`` alike (and on
numpy arrays, which CasADi turns into ``DM``). Conventions:

* A quaternion is a 4-vector ``(w, x, y, z)`` (Hamilton, scalar first).
* A rotor is a unit quaternion. With the dictionary ``i = -b1, j = -b2, k = -b3`` of docs/model.md §1,
  the thesis rotor ``cos(θ/2) - sin(θ/2) B̂`` is the Hamilton quaternion
  ``(cos θ/2, sin θ/2 â)`` with ``B̂ = I â``: a rotation by θ about the axis ``â``.
* Bivectors are stored by their components on ``(b1, b2, b3)``; since ``b_k = I e_k`` those
  components are the components of the dual axial vector. The body angular velocity of the
  right trivialization ``ẇ = -½ w e`` (quaternion ``q̇ = ½ q ⊗ (0, ω)``) therefore has
  ``ω = e`` componentwise: the rest of the package works with these axial components.
* ``exp(v)`` and ``cayley(v)`` take a rotation vector ``v`` (body frame) and return the rotor
  ``exp(-½ I v)``; both agree with the exponential to second order.

The right-trivialized derivative of docs/model.md §1, ``⟨a, δf/δw⟩ = d/dε f(w exp(-ε a/2))``, is
:func:`right_gradient`: an automatic-differentiation Jacobian in ε, never a hand derivation.

What this layer offers beyond what the package uses today, on purpose: :func:`cayley` and
:func:`cayley_inverse` (the rational alternative to exp for a chart; the group integrators use
exp), the bivector dictionary :func:`bivector_to_quaternion` / :func:`quaternion_to_bivector`,
the thesis's bracket :func:`commutator` and :func:`ad` (the kinematics are written with
:func:`qmul` and :func:`ad_star`). They are the calculus of the thesis's sections 2.1 and 2.3 that a
new model or chart would be written in, and each is tested against an independent statement
(tests/test_lie.py: Cayley against exp to second order, the dictionary against the quaternion
product, the bracket against its definition).
"""

from __future__ import annotations

import casadi as ca

E1 = ca.DM([1.0, 0.0, 0.0])
E2 = ca.DM([0.0, 1.0, 0.0])
E3 = ca.DM([0.0, 0.0, 1.0])
IDENTITY = ca.DM([1.0, 0.0, 0.0, 0.0])

# Below this squared angle the series of sin(θ/2)/θ is used; the guard keeps the exact branch
# (and its derivative) finite at θ = 0, which matters because AD evaluates both branches.
_SMALL_ANGLE_SQ = 1e-12


def _col(v):
    if isinstance(v, (ca.SX, ca.MX, ca.DM)):
        return v
    return ca.DM(v)


def qmul(p, q):
    """Hamilton product ``p ⊗ q``."""
    p, q = _col(p), _col(q)
    pw, pv = p[0], p[1:4]
    qw, qv = q[0], q[1:4]
    return ca.vertcat(pw * qw - ca.dot(pv, qv), pw * qv + qw * pv + ca.cross(pv, qv))


def qconj(q):
    """Conjugate (the inverse, for a rotor)."""
    q = _col(q)
    return ca.vertcat(q[0], -q[1:4])


def rotate(q, v):
    """The vector ``w v w̄`` of docs/model.md §1: the rotor ``q`` applied to the 3-vector ``v``."""
    q, v = _col(q), _col(v)
    qw, qv = q[0], q[1:4]
    # Expanded form of q ⊗ (0, v) ⊗ q̄ for a unit q; cheaper than two products.
    t = 2 * ca.cross(qv, v)
    return v + qw * t + ca.cross(qv, t)


def rotation_matrix(q):
    """The 3x3 matrix of :func:`rotate` (columns are the rotated basis vectors)."""
    return ca.horzcat(rotate(q, E1), rotate(q, E2), rotate(q, E3))


def _half_angle_terms(theta_sq):
    """cos(θ/2) and sin(θ/2)/θ as functions of θ², smooth at θ = 0."""
    small = theta_sq < _SMALL_ANGLE_SQ
    safe = ca.if_else(small, 1.0, theta_sq)
    theta = ca.sqrt(safe)
    cos_half = ca.if_else(small, 1 - theta_sq / 8, ca.cos(theta / 2))
    sinc_half = ca.if_else(small, 0.5 - theta_sq / 48, ca.sin(theta / 2) / theta)
    return cos_half, sinc_half


def exp(v):
    """Rotor of the rotation vector ``v``: ``(cos |v|/2, sin(|v|/2) v/|v|)``."""
    v = _col(v)
    cos_half, sinc_half = _half_angle_terms(ca.dot(v, v))
    return ca.vertcat(cos_half, sinc_half * v)


def log(q):
    """Rotation vector of the rotor ``q``, the inverse of :func:`exp` for angles in [0, π].

    ``q`` and ``-q`` give the same rotation; the branch with a non-negative scalar part is
    taken, so the result has norm at most π.
    """
    q = _col(q)
    sign = ca.if_else(q[0] < 0, -1.0, 1.0)
    qw, qv = sign * q[0], sign * q[1:4]
    s_sq = ca.dot(qv, qv)
    small = s_sq < _SMALL_ANGLE_SQ
    s = ca.sqrt(ca.if_else(small, 1.0, s_sq))
    # θ = 2 atan2(s, qw); θ/s -> 2/qw (1 - s²/(3 qw²)) as s -> 0.
    factor = ca.if_else(small, 2 / qw * (1 - s_sq / (3 * qw**2)), 2 * ca.atan2(s, qw) / s)
    return factor * qv


def cayley(v):
    """The Cayley map of SU(2), scaled to agree with :func:`exp` to second order.

    ``(1 + u)(1 - u)⁻¹`` for the pure quaternion ``u = (0, v/4)``: a rational map, so it is
    exactly unit (to rounding) with no trigonometry; a rotation by ``4 atan(|v|/4)``.
    """
    v = _col(v)
    r = ca.dot(v, v) / 16
    return ca.vertcat(1 - r, v / 2) / (1 + r)


def cayley_inverse(q):
    """Inverse of :func:`cayley` (defined away from rotations by π)."""
    q = _col(q)
    return 4 * q[1:4] / (1 + q[0])


def bivector_to_quaternion(b):
    """Pure quaternion of the bivector with components ``b`` on (b1, b2, b3): ``(0, -b)``."""
    b = _col(b)
    return ca.vertcat(0, -b)


def quaternion_to_bivector(q):
    """Bivector part of the quaternion ``q`` on (b1, b2, b3) (the inverse dictionary)."""
    q = _col(q)
    return -q[1:4]


def commutator(a, b):
    """The geometric-algebra bracket ``½(AB - BA)`` of two bivectors, in components.

    By the dictionary this is ``-(a × b)``: the thesis's brackets (2.13, 2.14) carry this
    sign. :func:`ad` and :func:`ad_star` below use the Lie bracket of body angular velocities
    instead, which is what the quaternion kinematics ``q̇ = ½ q ⊗ (0, ω)`` integrate.
    """
    return -ca.cross(_col(a), _col(b))


def ad(xi, m):
    """``ad_ξ m`` on so(3) in body-velocity components: ``ξ × m``."""
    return ca.cross(_col(xi), _col(m))


def ad_star(xi, mu):
    """``ad*_ξ μ``, defined by ``⟨ad*_ξ μ, m⟩ = ⟨μ, ad_ξ m⟩``: ``μ × ξ``."""
    return ca.cross(_col(mu), _col(xi))


def _sym_like(x, name, n):
    return (ca.MX if isinstance(x, ca.MX) else ca.SX).sym(name, n)


def _perturbed(rotors, axes, eps):
    """Rotors moved along the body directions: ``w_i ⊗ exp(A_i ε_i)``.

    A quaternion rotor (4 components) moves along the columns of its 3xk matrix ``axes[i]``;
    a unit complex rotor (2 components, SO(2)) along its single direction (``axes[i]`` is 1x1).
    """
    out, start = [], 0
    for w, a in zip(rotors, axes):
        a = _col(a)
        k = a.shape[1]
        step = ca.mtimes(a, eps[start:start + k])
        out.append(cmul(w, complex_rotor(step)) if w.shape[0] == 2 else qmul(w, exp(step)))
        start += k
    return out


def right_gradient(fun, rotors, axes):
    """Right-trivialized gradient ``δf/δw`` (docs/model.md §1) of ``fun(*rotors)``, by AD.

    ``rotors`` is a sequence of rotor expressions and ``axes`` a matching sequence of 3xk
    matrices whose columns span each factor's Lie algebra (the identity for SO(3), the single
    column ``e2`` for the knee's SO(2)). Returns the stacked components of
    ``d/dε fun(w_i ⊗ exp(A_i ε_i))`` at ``ε = 0``.
    """
    n = sum(_col(a).shape[1] for a in axes)
    eps = _sym_like(rotors[0], "eps", n)
    value = fun(*_perturbed(rotors, axes, eps))
    grad = ca.jacobian(value, eps).T
    return ca.substitute(grad, eps, ca.DM.zeros(n))


def right_derivative(fun, rotors, axes, velocity):
    """Directional derivative of a (vector) ``fun(*rotors)`` along the body ``velocity``.

    ``d/dt fun(w(t))`` for ``ẇ_i = ½ w_i ⊗ (0, A_i v_i)``: how positions move when the
    joints turn at the rates ``velocity``; used to build kinetic energies from rotors.
    """
    eps = _sym_like(rotors[0], "eps", 1)
    value = fun(*_perturbed(rotors, axes, eps * velocity))
    return ca.substitute(ca.jacobian(value, eps), eps, ca.DM.zeros(1))


# --- SO(2) as unit complex numbers ------------------------------------------------------------
# The planar kick's own specialisation: a rotation by θ of the plane is the unit complex number
# (cos θ, sin θ) acting on plane vectors by complex multiplication (no double cover is needed on
# SO(2)). It is the quaternion ``planar_rotor(θ)`` squared, read in the plane it rotates, and it
# makes the planar model's expression graphs several times smaller.


def complex_rotor(angle):
    """The unit complex number of a rotation of the plane by ``angle``."""
    return ca.vertcat(ca.cos(angle), ca.sin(angle))


def cmul(z, w):
    """Complex product, i.e. composition of plane rotations."""
    z, w = _col(z), _col(w)
    return ca.vertcat(z[0] * w[0] - z[1] * w[1], z[0] * w[1] + z[1] * w[0])


def cconj(z):
    z = _col(z)
    return ca.vertcat(z[0], -z[1])


def crotate(z, v):
    """The plane vector ``v`` rotated by the unit complex ``z`` (counterclockwise for θ > 0)."""
    return cmul(z, v)


def body_rate(rotor, rotor_rate):
    """Body angular velocity of a moving rotor: ``2 vec(w̄ ẇ)`` (SU(2)) or ``Im(z̄ ż)`` (SO(2))."""
    if rotor.shape[0] == 2:
        return cmul(cconj(rotor), rotor_rate)[1]
    return 2 * qmul(qconj(rotor), rotor_rate)[1:4]


def planar_rotor(angle, axis=E2):
    """A quaternion rotor of a rotation by ``angle`` about a fixed unit ``axis``.

    The SO(2) factors inside SO(3) x SO(2): the roundhouse knee, and the maximal torus (docs/model.md §3)
    in tests and guesses. It is ``exp(angle * axis)``, written without exp's small-angle branch.
    (The planar kick itself uses :func:`complex_rotor`.)
    """
    axis = _col(axis)
    return ca.vertcat(ca.cos(angle / 2), ca.sin(angle / 2) * axis)
