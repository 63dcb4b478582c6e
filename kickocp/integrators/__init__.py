"""The one integration layer: every scheme the transcriptions, the defect check, the
simulation and the shooting use, each a small class that declares its ``order``, whether it
``preserves_group`` and its ``uses`` (see :mod:`._base`).

==========  =====  ===============  =========================================================
name        order  preserves group  used for
==========  =====  ===============  =========================================================
rk4         4      no               simulation; multiple-shooting intervals (:func:`rk4_step`)
midpoint    2      yes (|q|²)       simulation (Gauss–Legendre, 1 stage)
gauss4      4      yes (|q|²)       simulation (2 stages)
gauss6      6      yes (|q|²)       simulation (3 stages; ``simulate.integrator`` default)
gbs         12     no               extremal flow (``indirect.integrator`` default); simulation
cvodes      tol    no               simulation; extremal flow; the defect check's reference
rkmk4       4      yes (chart)      multiple-shooting intervals on SO(3) (:class:`RKMK4`)
==========  =====  ===============  =========================================================

:data:`INTEGRATORS` is the registry; the config's choices (``simulate.integrator``,
``indirect.integrator``) are :func:`choices` of it. Adding an integrator: write its class in a
module here (a :class:`OneStepMethod` needs only ``step_expression``), list it in
:data:`INTEGRATORS`; tests/test_integrators.py then checks its declared order and group property.
"""

from __future__ import annotations

import casadi as ca

from ._base import USES, Integrator, SteppingError
from ._cvodes import CVODES, ReferenceIntegrator
from ._extrapolation import GBS, gbs_step
from ._gauss import Gauss4, Gauss6, GaussLegendre, ImplicitMidpoint, gauss_legendre_tableau
from ._group import RKMK4, RotorChart
from ._polynomials import lagrange_basis
from ._runge_kutta import RK4, rk4_step
from ._steppers import OneStepMethod, Stepper
from ._variational import VariationalFlow

INTEGRATORS: dict[str, type[Integrator]] = {
    cls.name: cls for cls in (RK4, ImplicitMidpoint, Gauss4, Gauss6, GBS, CVODES, RKMK4)
}


def choices(use: str) -> tuple[str, ...]:
    """The registered integrators with ``use`` (one of :data:`USES`), in registry order."""
    if use not in USES:
        raise ValueError(f"unknown integrator use {use!r} (known: {', '.join(USES)})")
    return tuple(name for name, cls in INTEGRATORS.items() if use in cls.uses)


def make_stepper(name: str, rhs: ca.Function, tol: float = 1e-12) -> Stepper:
    """The simulation stepper called ``name``; ``tol`` is CVODES's tolerance (unused by the others)."""
    if name not in choices("simulate"):
        raise ValueError(f"unknown integrator {name!r} (known: {', '.join(choices('simulate'))})")
    cls = INTEGRATORS[name]
    return cls(rhs, tol) if cls is CVODES else cls(rhs)


__all__ = ["CVODES", "GBS", "INTEGRATORS", "RK4", "RKMK4", "USES", "Gauss4", "Gauss6", "GaussLegendre",
           "ImplicitMidpoint", "Integrator", "OneStepMethod", "ReferenceIntegrator", "RotorChart", "Stepper",
           "SteppingError", "VariationalFlow", "choices", "gauss_legendre_tableau", "gbs_step", "lagrange_basis",
           "make_stepper", "rk4_step"]
