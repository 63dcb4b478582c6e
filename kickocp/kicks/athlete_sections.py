"""Config sections of the athlete kick families (docs/model.md §7): [athlete], [strength], [kick].

Flat keys: ``athlete.thigh_mass``, ``strength.knee_extension_omega_max``. A value of 0 (or an
empty list) for a segment override or a strength coefficient means "the
docs/model.md §7 value for this athlete" (de Leva 1996 for the segments, Anderson et al. 2007 for c).
"""

from __future__ import annotations

import math

from ..schema import Key, non_negative, one_of, ordered, positive, positive_lower

OBJECTIVES = ("max_speed", "min_time", "time_effort")
#: Joint directions of docs/model.md §7's strength table (the roundhouse uses all, the planar kick the first four).
DIRECTIONS = ("hip_flexion", "hip_extension", "knee_extension", "knee_flexion", "hip_abduction", "hip_adduction",
              "hip_internal_rotation", "hip_external_rotation")
#: docs/model.md §7's ω_max per direction (rad/s).
OMEGA_MAX = {"hip_flexion": 8.9, "hip_extension": 6.5, "knee_extension": 20.0, "knee_flexion": 26.6,
             "hip_abduction": 8.9, "hip_adduction": 8.9, "hip_internal_rotation": 8.9, "hip_external_rotation": 8.9}


def _vector3(v):
    return None if len(v) == 3 else "must be a list of 3 numbers"


def _direction(v):
    if len(v) not in (0, 3):
        return "must be empty (the toe speed's magnitude) or a list of 3 numbers"
    return None if not v or math.fsum(c * c for c in v) > 1e-24 else "must be a non-zero vector"


def _radii(v):
    if len(v) not in (0, 3):
        return "must be empty (de Leva's) or three radii of gyration (fractions of the length)"
    return None if all(r > 0 for r in v) else "radii must be positive"


def _fraction(v):
    return None if 0 <= v < 1 else "must be from 0 (de Leva's) to below 1"


def _segment_overrides(name: str) -> dict:
    return {
        f"{name}_length": Key("float", 0.0, non_negative, f"{name} length in m (0: de Leva scaled by stature)"),
        f"{name}_mass": Key("float", 0.0, non_negative, f"{name} mass in kg (0: de Leva's fraction of body mass)"),
        f"{name}_com_fraction": Key("float", 0.0, _fraction, f"{name} CoM from the proximal end, fraction of length (0: de Leva)"),
        f"{name}_radii": Key("vector", [], _radii, f"{name} radii of gyration sagittal/transverse/longitudinal (empty: de Leva)"),
    }


def _strength(name: str) -> dict:
    return {
        f"{name}_c": Key("float", 0.0, non_negative, f"{name}: T0 = c M g H (0: docs/model.md §7's c for the athlete's sex)"),
        f"{name}_omega_max": Key("float", OMEGA_MAX[name], positive, f"{name}: joint speed where the concentric torque vanishes (rad/s)"),
    }


SECTIONS = {
    "athlete": {
        "sex": Key("str", "male", one_of("male", "female"), "de Leva's and Anderson's tables"),
        "mass": Key("float", 70.0, lambda v: None if 20 <= v <= 250 else "must be from 20 to 250 kg", "body mass M (kg)"),
        "stature": Key("float", 1.75, lambda v: None if 1.0 <= v <= 2.5 else "must be from 1.0 to 2.5 m", "stature H (m)"),
        "g": Key("float", 9.81, non_negative, "gravity (m/s^2)"),
        "hip_range": Key("range", [-0.5, 2.6], ordered, "planar hip angle from hanging, positive = flexion (rad)"),
        "knee_range": Key("range", [-2.4, 0.0], ordered, "knee angle, 0 straight, negative = flexion (rad)"),
        "thigh_cone": Key("float", 2.6, lambda v: None if 0 < v <= math.pi else "must be in (0, pi]",
                          "roundhouse: the thigh at most this angle from hanging (rad)"),
        **_segment_overrides("thigh"),
        **_segment_overrides("shank"),
        **_segment_overrides("foot"),
    },
    "strength": {
        "isometric": Key("bool", True, None, "enforce tau <= T0 per joint direction"),
        "velocity": Key("bool", True, None, "enforce tau <= T0 (1 - omega/omega_max) per joint direction"),
        "formulation": Key("str", "torque", one_of("torque", "activation"),
                           "torque: the controls are the torques, the limits constraints; activation: the controls are "
                           "activations in [-1, 1] of the limit envelope (the limits hold by construction)"),
        **{key: spec for name in DIRECTIONS for key, spec in _strength(name).items()},
    },
    "kick": {
        "objective": Key("str", "max_speed", one_of(*OBJECTIVES),
                         "max_speed: fastest toe at the target; min_time: soonest arrival; time_effort: t1 + effort"),
        "target": Key("vector", [-1.0, 0.0, 0.1], _vector3,
                      "toe at t1, world coordinates from the hip (m): e1 backward (forward is -e1), e2 right, e3 up"),
        "strike_direction": Key("vector", [], _direction,
                                "max_speed: maximise the toe velocity along it (empty: the speed |v|)"),
        "min_speed": Key("float", 0.0, non_negative, "min_time: the toe at least this fast at the target (m/s)"),
        "effort_weight": Key("float", 1e-3, non_negative, "epsilon of epsilon int sum (tau_i/T0_i)^2 dt"),
        "final_time": Key("range", [0.05, 0.5], positive_lower, "bounds on t1 (s): the time budget"),
        "guess_time": Key("float", 0.0, non_negative, "t1 of the initial guess (0: the strategy's own)"),
        "start": Key("str", "auto", one_of("auto", "guess"),
                     "auto: the measured start strategy (docs/athlete.md); guess: one solve from the plain guess"),
    },
}
