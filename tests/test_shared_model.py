"""A process builds one model per problem and model sections (kickocp.kicks._family.shared_model),
and the collocation coefficients once per set of points: what a solve and its saved replay share."""

import casadi as ca
import numpy as np
import pytest

from kickocp.config import load_spec
from kickocp.kicks import build_model
from kickocp.transcriptions.collocation import _coefficients, collocation_coefficients

CONFIGS = "configs/{}.toml"


@pytest.mark.parametrize("name", ["planar_front_kick", "roundhouse_kick", "athlete_front_kick"])
def test_one_model_per_model_sections(name):
    spec, _ = load_spec(CONFIGS.format(name))
    other_solve, _ = load_spec(CONFIGS.format(name), ["method.N=7", "verify.max_defect=0.5"])  # the same leg
    section = "athlete.mass=61.0" if name.startswith("athlete") else "model.m2=1.3"
    other_leg, _ = load_spec(CONFIGS.format(name), [section])
    model = build_model(spec)
    assert build_model(other_solve) is model
    changed = build_model(other_leg)
    assert changed is not model
    # ... and that one is the other leg's: its dynamics differ where the masses matter
    x = np.linspace(0.1, 0.7, model.nx)
    u = np.full(model.nu, 0.2)
    if name == "roundhouse_kick":
        x[:4] = np.array([0.5, 0.5, -0.5, 0.5])  # a unit quaternion
    assert not np.allclose(np.asarray(model.dynamics(x, u)), np.asarray(changed.dynamics(x, u)))


def test_collocation_coefficients_derived_once_and_read_only():
    tau = ca.collocation_points(3, "radau")
    first, again = collocation_coefficients(tau), collocation_coefficients(np.array(tau))
    fresh = _coefficients.__wrapped__(tuple(tau))
    for a, b, c in zip(first, again, fresh):
        assert a is b and np.array_equal(a, c)
        with pytest.raises(ValueError):
            a[0] = 1.0  # shared: written by nobody
