"""de Leva segments scaled to an athlete (docs/model.md §7): check values, scaling, female table, combination."""

import math

import pytest

from kickocp.models.anthropometry import Segment, athlete_leg, combine_in_line, default_limits


def test_reference_athlete_reproduces_spec_check_values():
    thigh, distal = athlete_leg("male", 70.0, 1.75)
    assert thigh.length == pytest.approx(0.42438, abs=5e-6)
    assert thigh.mass == pytest.approx(9.912, abs=5e-4)
    assert thigh.com == pytest.approx(0.17378, abs=5e-6)
    assert thigh.inertia[1] == pytest.approx(0.19323, abs=5e-6)  # flexion: the transverse radius
    assert distal.length == pytest.approx(0.69568, abs=5e-6)
    assert distal.mass == pytest.approx(3.990, abs=5e-4)
    assert distal.com == pytest.approx(0.28015, abs=5e-6)
    assert distal.inertia[1] == pytest.approx(0.13210, abs=5e-6)


def test_reference_torque_limits_match_spec_table():
    limits = default_limits("male", 70.0, 1.75)
    for name, T0 in [("hip_flexion", 135.8), ("hip_extension", 193.5), ("knee_extension", 195.9),
                     ("knee_flexion", 104.6), ("hip_abduction", 90), ("hip_internal_rotation", 50)]:
        assert limits[name].T0 == pytest.approx(T0, abs=0.6), name
    assert limits["knee_extension"].omega_max == 20.0 and limits["hip_extension"].omega_max == 6.5


@pytest.mark.parametrize("sex", ["male", "female"])
def test_scaling_lengths_with_stature_masses_with_mass_limits_with_MgH(sex):
    base = athlete_leg(sex, 70.0, 1.75)
    k_h, k_m = 1.9 / 1.75, 85.0 / 70.0
    scaled = athlete_leg(sex, 85.0, 1.9)
    for a, b in zip(base, scaled):
        assert b.length == pytest.approx(a.length * k_h, rel=1e-12)
        assert b.com == pytest.approx(a.com * k_h, rel=1e-12)
        assert b.mass == pytest.approx(a.mass * k_m, rel=1e-12)
        for ia, ib in zip(a.inertia, b.inertia):
            assert ib == pytest.approx(ia * k_m * k_h**2, rel=1e-12)
    la, lb = default_limits(sex, 70.0, 1.75), default_limits(sex, 85.0, 1.9)
    for name in la:
        assert lb[name].T0 == pytest.approx(la[name].T0 * k_m * k_h, rel=1e-12)
        assert lb[name].omega_max == la[name].omega_max


def test_female_athlete_uses_the_female_table():
    M, H = 60.0, 1.65
    thigh, distal = athlete_leg("female", M, H)
    L = 0.3685 * H / 1.735
    assert thigh.length == pytest.approx(L, rel=1e-12)
    assert thigh.mass == pytest.approx(0.1478 * M, rel=1e-12)
    assert thigh.com == pytest.approx(0.3612 * L, rel=1e-12)
    assert thigh.inertia == pytest.approx(tuple(0.1478 * M * (r * L) ** 2 for r in (0.369, 0.364, 0.162)), rel=1e-12)
    assert distal.length == pytest.approx((0.4323 + 0.2283) * H / 1.735, rel=1e-12)
    assert distal.mass == pytest.approx((0.0481 + 0.0129) * M, rel=1e-12)
    limits = default_limits("female", M, H)
    for name, c in [("hip_flexion", 0.1812), ("hip_extension", 0.1266), ("knee_extension", 0.1586), ("knee_flexion", 0.0803)]:
        assert limits[name].T0 == pytest.approx(c * M * 9.81 * H, rel=1e-12)
    assert limits["hip_abduction"].T0 == pytest.approx(0.075 * M * 9.81 * H, rel=1e-12)


def test_combining_two_uniform_rods_gives_the_uniform_rod_of_their_length():
    # Independent of the parallel-axis code: a uniform rod cut in two and put back together.
    density, radius = 2.0, 0.05
    a, b = Segment.thin_rod(0.3, 0.3 * density, radius), Segment.thin_rod(0.5, 0.5 * density, radius)
    whole = Segment.thin_rod(0.8, 0.8 * density, radius)
    combined = combine_in_line(a, b)
    assert combined.length == pytest.approx(whole.length, rel=1e-14)
    assert combined.mass == pytest.approx(whole.mass, rel=1e-14)
    assert combined.com == pytest.approx(whole.com, rel=1e-14)
    assert combined.inertia == pytest.approx(whole.inertia, rel=1e-13)


def test_overrides_replace_one_segment_value():
    thigh, distal = athlete_leg("male", 70.0, 1.75, {"thigh": {"length": 0.5}, "foot": {"mass": 1.5}})
    assert thigh.length == 0.5 and thigh.com == pytest.approx(0.4095 * 0.5)
    assert distal.mass == pytest.approx(0.0433 * 70 + 1.5)
    with pytest.raises(ValueError, match="no segment"):
        athlete_leg("male", 70.0, 1.75, {"pelvis": {"mass": 1.0}})


def test_non_physical_segments_are_refused():
    with pytest.raises(ValueError):
        Segment(1.0, 1.0, 1.5, (1.0, 1.0, 0.1))  # CoM beyond the segment
    with pytest.raises(ValueError):
        Segment(1.0, 1.0, 0.5, (1.0, 0.1, 0.1)).check_rigid()  # not a rigid body's principal moments
    with pytest.raises(ValueError):
        athlete_leg("other", 70.0, 1.75)
    assert math.isfinite(athlete_leg("female", 50.0, 1.5)[1].inertia[0])
