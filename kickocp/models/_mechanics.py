"""Hamiltonian mechanics on a product of rotor groups, generated from T and V by AD.

A model names its configuration coordinates, how they map to rotors, the Lie-algebra directions
of each group factor, its kinetic energy as a function of rotors and body velocities, and its
potential. Everything else (the metric G, the Hamiltonian, Hamilton's equations on the group,
with the coadjoint term on non-abelian factors) is derived here by automatic differentiation.

State layout: ``x = (q, π)`` with ``q`` the configuration coordinates and ``π`` the body-frame
momenta stacked factor by factor; controls ``u`` enter through :meth:`generalized_force`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cached_property

import casadi as ca

from .. import lie


class HamiltonianModel(ABC):
    """Base class: subclasses describe mechanics, this class derives the equations."""

    name: str
    configuration_names: tuple[str, ...]
    momentum_names: tuple[str, ...]
    control_names: tuple[str, ...]

    # --- what a model must describe -------------------------------------------------------
    @property
    @abstractmethod
    def algebra_axes(self) -> list[ca.DM]:
        """One 3xk matrix per group factor; its columns span the factor's Lie algebra."""

    @abstractmethod
    def rotors(self, q) -> list:
        """Rotors of the group factors for configuration coordinates ``q``."""

    @abstractmethod
    def configuration_rate(self, q, velocity):
        """``q̇`` for the body velocities ``velocity`` (the kinematic half of the flow)."""

    @abstractmethod
    def kinetic_energy(self, rotors, velocity):
        """Kinetic energy for rotors and body velocities (stacked per factor)."""

    @abstractmethod
    def potential(self, rotors):
        """Potential energy."""

    @abstractmethod
    def generalized_force(self, q, u):
        """The torques' contribution to ``π̇`` (the torque convention lives here)."""

    # --- derived quantities ----------------------------------------------------------------
    @property
    def nq(self) -> int:
        return len(self.configuration_names)

    @property
    def nv(self) -> int:
        return len(self.momentum_names)

    @property
    def nx(self) -> int:
        return self.nq + self.nv

    @property
    def nu(self) -> int:
        return len(self.control_names)

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.configuration_names + self.momentum_names

    def metric_of(self, rotors):
        """G: the Hessian of the kinetic energy in the body velocities (docs/model.md §3)."""
        return self._rotor_metric(*rotors)

    @cached_property
    def _rotor_metric(self) -> ca.Function:
        """G as a function of the rotors, derived once per model and inlined wherever G is
        needed (dynamics, H, velocities, momenta) instead of re-deriving T's Hessian each time."""
        shapes = [r.shape for r in self.rotors(ca.SX.sym("q", self.nq))]
        rotors = [ca.SX.sym(f"w{i}", *shape) for i, shape in enumerate(shapes)]
        v = ca.SX.sym("v", self.nv)
        G = ca.hessian(self.kinetic_energy(rotors, v), v)[0]
        # T is exactly quadratic in v, so its Hessian has no v left in it.
        return ca.Function("rotor_metric", rotors, [ca.substitute(G, v, ca.DM.zeros(self.nv))])

    def hamiltonian_of(self, rotors, momentum):
        G = self.metric_of(rotors)
        return 0.5 * ca.dot(momentum, ca.solve(G, momentum)) + self.potential(rotors)

    def vector_field(self, x, u):
        """Hamilton's equations on the group (docs/model.md §1), the torques of ``u`` added."""
        q, momentum = x[: self.nq], x[self.nq :]
        rotors = self.rotors(q)
        velocity = ca.solve(self.metric_of(rotors), momentum)
        # H(w, π) = ⟨π, v⟩ - T(w, v) + V(w) at v = G⁻¹π, stationary in v, so at fixed π
        # δH/δw = -δT/δw (at fixed v) + δV/δw: the same AD derivative as differentiating H
        # through G⁻¹, with a far smaller expression graph.
        v = (ca.MX if isinstance(x, ca.MX) else ca.SX).sym("v", self.nv)
        dT_dw = lie.right_gradient(lambda *w: self.kinetic_energy(list(w), v), rotors, self.algebra_axes)
        dV_dw = lie.right_gradient(lambda *w: self.potential(list(w)), rotors, self.algebra_axes)
        dH_dw = -ca.substitute(dT_dw, v, velocity) + dV_dw
        momentum_rate = -dH_dw + self._coadjoint(velocity, momentum) + self.generalized_force(q, u)
        return ca.vertcat(self.configuration_rate(q, velocity), momentum_rate)

    def _coadjoint(self, velocity, momentum):
        """``ad*_v π`` factor by factor; it vanishes on the abelian (one-axis) factors."""
        parts, start = [], 0
        for axes in self.algebra_axes:
            k = axes.shape[1]
            v, mu = velocity[start : start + k], momentum[start : start + k]
            if k == 1:
                parts.append(ca.DM.zeros(1))
            else:
                parts.append(ca.mtimes(axes.T, lie.ad_star(ca.mtimes(axes, v), ca.mtimes(axes, mu))))
            start += k
        return ca.vertcat(*parts)

    # --- named CasADi functions: what problems, transcriptions and tests call ---------------
    def _symbols(self):
        return ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu)

    @cached_property
    def dynamics(self) -> ca.Function:
        x, u = self._symbols()
        return ca.Function("dynamics", [x, u], [self.vector_field(x, u)], ["x", "u"], ["xdot"])

    @cached_property
    def hamiltonian(self) -> ca.Function:
        x, _ = self._symbols()
        H = self.hamiltonian_of(self.rotors(x[: self.nq]), x[self.nq :])
        return ca.Function("hamiltonian", [x], [H], ["x"], ["H"])

    @cached_property
    def velocities(self) -> ca.Function:
        """Body velocities ``(e, n) = G⁻¹ π``."""
        x, _ = self._symbols()
        v = ca.solve(self.metric_of(self.rotors(x[: self.nq])), x[self.nq :])
        return ca.Function("velocities", [x], [v], ["x"], ["v"])

    @cached_property
    def metric(self) -> ca.Function:
        q = ca.SX.sym("q", self.nq)
        return ca.Function("metric", [q], [self.metric_of(self.rotors(q))], ["q"], ["G"])

    @cached_property
    def momenta(self) -> ca.Function:
        """The Legendre map ``π = G(q) v``, body velocities to momenta: the inverse of
        :attr:`velocities`. Called with samples as columns (``q`` nq x n, ``v`` nv x n), it
        maps over them."""
        q, v = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nv)
        return ca.Function("momenta", [q, v], [ca.mtimes(self.metric_of(self.rotors(q)), v)], ["q", "v"], ["pi"])

    @cached_property
    def power(self) -> ca.Function:
        """Power of the torques, ``⟨v, force⟩``: dH/dt along a controlled flow."""
        x, u = self._symbols()
        v = self.velocities(x)
        return ca.Function("power", [x, u], [ca.dot(v, self.generalized_force(x[: self.nq], u))], ["x", "u"], ["P"])
