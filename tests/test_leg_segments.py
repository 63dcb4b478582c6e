"""General segments in the leg models (docs/model.md §7), each checked against numpy formulas written here.

* the thesis's thin-rod leg (LegParameters) is the general leg with thin-rod segments, to 1e-12;
* planar G and V of a general two-segment leg against their closed form (CoM c, inertia about CoM);
* the roundhouse kinetic energy of general segments (three different principal inertias each)
  against Newton–Euler velocities computed here with scipy's rotations; the toe at the distal end.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kickocp.models import LegParameters, PlanarFrontKick, RoundhouseKick, SegmentParameters
from kickocp.models.anthropometry import Segment, athlete_leg

RNG = np.random.default_rng(7)
THESIS = LegParameters(l1=1.3, l2=0.4, m1=1.7, m2=0.9, g=0.98, radius=0.15)
ATHLETE = SegmentParameters(*athlete_leg("male", 70.0, 1.75), g=9.81)
LOPSIDED = SegmentParameters(Segment(0.45, 9.0, 0.2, (0.21, 0.19, 0.05)), Segment(0.7, 4.0, 0.3, (0.15, 0.12, 0.01)), g=9.81)


def _random_state(model):
    x = RNG.normal(size=model.nx)
    if model.nq == 5:
        x[:4] /= np.linalg.norm(x[:4])
    return x


@pytest.mark.parametrize("cls", [PlanarFrontKick, RoundhouseKick])
def test_thin_rod_leg_is_the_general_leg_with_thin_rod_segments(cls):
    thin = SegmentParameters(Segment.thin_rod(THESIS.l1, THESIS.m1, THESIS.radius),
                             Segment.thin_rod(2 * THESIS.l2, THESIS.m2, THESIS.radius), g=THESIS.g)
    a, b = cls(THESIS), cls(thin)
    for _ in range(20):
        x, u = _random_state(a), RNG.normal(size=a.nu)
        for f, args in (("dynamics", (x, u)), ("metric", (x[: a.nq],)), ("hamiltonian", (x,))):
            va, vb = np.asarray(getattr(a, f)(*args)), np.asarray(getattr(b, f)(*args))
            assert np.max(np.abs(va - vb)) <= 1e-12 * max(1.0, np.max(np.abs(va))), f


def planar_metric(beta, p):
    t, s = p.thigh, p.distal
    I1 = t.inertia[1] + t.mass * t.com**2  # about the hip
    I2 = s.inertia[1]
    c = s.mass * t.length * s.com * np.cos(beta)
    G22 = I2 + s.mass * s.com**2
    return np.array([[I1 + G22 + s.mass * t.length**2 + 2 * c, G22 + c], [G22 + c, G22]])


def planar_potential(alpha, beta, p):
    t, s = p.thigh, p.distal
    return -p.g * (np.cos(alpha) * (t.mass * t.com + s.mass * t.length) + np.cos(alpha + beta) * s.mass * s.com)


@pytest.mark.parametrize("params", [ATHLETE, LOPSIDED])
def test_planar_metric_and_potential_of_general_segments(params):
    model = PlanarFrontKick(params)
    for _ in range(20):
        a, b = RNG.uniform(-3, 3, size=2)
        assert np.allclose(np.asarray(model.metric([a, b])), planar_metric(b, params), rtol=1e-13, atol=1e-14)
        H = float(model.hamiltonian([a, b, 0.0, 0.0]))
        assert H == pytest.approx(planar_potential(a, b, params), rel=1e-13, abs=1e-13)


def knee_rotation(model, beta):
    """The knee's rotation about e2, its sense read off the model's toe (a position, not T)."""
    L1, L2 = model.params.thigh.length, model.params.distal.length
    toe = np.asarray(model.world_points([1.0, 0, 0, 0, beta])[1]).ravel()
    for sense in (1.0, -1.0):
        Rb = Rotation.from_rotvec(sense * beta * np.array([0.0, 1.0, 0.0])).as_matrix()
        if np.allclose(toe, np.array([0, 0, -L1]) + Rb @ np.array([0, 0, -L2]), atol=1e-12):
            return Rb, sense
    raise AssertionError("the knee does not turn about e2")


def newton_euler_kinetic_energy(model, x, v):
    """T from body rates and the shank CoM velocity (König), in the thigh frame."""
    beta, e, n = x[4], v[:3], v[3]
    Rb, sense = knee_rotation(model, beta)
    t, s = model.params.thigh, model.params.distal
    e2 = np.array([0.0, 1.0, 0.0])
    c2 = np.array([0, 0, -s.com])
    omega_shank = Rb.T @ e + sense * n * e2  # body rate of R R_b
    v_com = np.cross(e, np.array([0, 0, -t.length]) + Rb @ c2) + Rb @ np.cross(sense * n * e2, c2)
    return (0.5 * e @ np.diag(t.inertia_about_proximal()) @ e + 0.5 * omega_shank @ np.diag(s.inertia) @ omega_shank
            + 0.5 * s.mass * v_com @ v_com)


@pytest.mark.parametrize("params", [ATHLETE, LOPSIDED])
def test_roundhouse_kinetic_energy_of_general_segments_against_newton_euler(params):
    model = RoundhouseKick(params)
    for _ in range(20):
        x = _random_state(model)
        v = np.asarray(model.velocities(x)).ravel()
        T_model = 0.5 * x[5:] @ v  # T = ½ πᵀ G⁻¹ π
        assert T_model == pytest.approx(newton_euler_kinetic_energy(model, x, v), rel=1e-12)


@pytest.mark.parametrize("cls", [PlanarFrontKick, RoundhouseKick])
def test_toe_is_the_distal_end_of_the_distal_segment(cls):
    model = cls(ATHLETE)
    hanging = [0.0, 0.0] if cls is PlanarFrontKick else [1.0, 0, 0, 0, 0.0]
    _, toe = model.world_points(hanging)
    assert np.allclose(np.asarray(toe).ravel(), [0, 0, -(ATHLETE.thigh.length + ATHLETE.distal.length)], atol=1e-15)
