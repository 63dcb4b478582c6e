"""The athlete kicks' reach: a target the toe cannot touch is refused before any solve.

The toe's distance from the hip depends on the knee angle β alone (the hip only turns the leg):
``r² = L1² + L2² + 2 L1 L2 cos β`` (L1 the thigh, L2 the shank with the pointed foot; β = 0
straight). Over ``athlete.knee_range`` r spans ``[r(cos β smallest), r(cos β largest)]``; a
target outside that shell is unreachable whatever the time budget or the strength, and a solve
would only end, seconds later, in "Infeasible_Problem_Detected". This is a necessary condition
only (the hip range may still exclude the target's direction).
"""

from __future__ import annotations

import math

from ..schema import ConfigError
from ..spec import as_spec
from .athlete_limits import segment_parameters

# The target exactly at full reach (the knee straight) is reachable: rounding of r is not a refusal.
REACH_RTOL = 1e-9


def _cos_extremes(lo: float, hi: float) -> tuple[float, float]:
    """(min, max) of cos β over ``lo <= β <= hi``."""
    contains = lambda a: math.ceil((lo - a) / (2 * math.pi)) <= math.floor((hi - a) / (2 * math.pi))  # noqa: E731
    ends = (math.cos(lo), math.cos(hi))
    return (-1.0 if contains(math.pi) else min(ends)), (1.0 if contains(0.0) else max(ends))


def reach_shell(thigh: float, distal: float, knee_range) -> tuple[float, float]:
    """``(r_min, r_max)``: the toe's nearest and farthest distance from the hip over the knee range."""
    c_min, c_max = _cos_extremes(*knee_range)
    r = lambda c: math.sqrt(max(0.0, thigh**2 + distal**2 + 2 * thigh * distal * c))  # noqa: E731
    return r(c_min), r(c_max)


def check_reach(cfg: dict) -> None:
    """A ConfigError, one line that says the reach, if ``kick.target`` lies outside the leg's reach."""
    legs = segment_parameters(cfg)
    l1, l2 = legs.thigh.length, legs.distal.length
    knee = as_spec(cfg).athlete["knee_range"]
    r_min, r_max = reach_shell(l1, l2, knee)
    target = as_spec(cfg).kick["target"]
    distance = math.sqrt(math.fsum(c * c for c in target))
    if r_min * (1 - REACH_RTOL) <= distance <= r_max * (1 + REACH_RTOL):
        return
    where = ", ".join(f"{c:g}" for c in target)
    side = "too far" if distance > r_max else "too near"
    raise ConfigError(f"kick.target ({where}) m is {distance:.3f} m from the hip, out of the leg's reach ({side}): the toe reaches "
                      f"{r_min:.3f} to {r_max:.3f} m from the hip (thigh {l1:.3f} m, shank and foot {l2:.3f} m, "
                      f"athlete.knee_range [{knee[0]:g}, {knee[1]:g}] rad)")
