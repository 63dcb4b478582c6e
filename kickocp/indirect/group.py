"""The costate space of a state with unit-quaternion (rotor) blocks: SO(3) factors, right-trivialized.

A rotor block ``q`` (4 components of the state) moves by ``q̇ = ½ q ⊗ (0, ω)`` with ``ω`` the
body angular velocity. Its costate is the right-trivialized ``p ∈ so(3)*`` (3 components), so for
the roundhouse kick (state ``(q, β, η, ν)``, 9 coordinates) the costate is ``(p_α, p_β, p_η, p_ν)``:
8 components. With the minimum-form Hamiltonian ``𝓗 = l + ⟨p, ω⟩ + ⟨λ_r, ṙ⟩`` (``r`` the other
coordinates) Pontryagin's costate equation on the group is

    ṗ = -δ𝓗/δq + ad*_ω p,        λ̇_r = -∂𝓗/∂r,

``δ𝓗/δq`` the right-trivialized derivative ``d/dε 𝓗(q ⊗ exp(ε a))`` (``lie.right_gradient``, AD)
at fixed costate and ``ad*_ω p = p × ω`` (``lie.ad_star``, body-velocity bracket ``ad_ω m = ω × m``).
The sign of the coadjoint term is fixed by ``tests/test_indirect_roundhouse.py``: the same
problem written in ambient quaternion coordinates (the Euclidean costate ``λ_q ∈ R⁴``) gives
``p = Eᵀ λ_q`` along the flow, ``E = ∂(q ⊗ exp(ε))/∂ε`` (columns ``½ q ⊗ (0, e_i)``), and only
``+ad*`` reproduces it. The same ``E`` maps the direct method's multipliers of the quaternion rows
(which are Euclidean) to ``p`` (:meth:`RotorStates.from_ambient`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import lie


class RotorStates:
    """Costates of a state whose ``rotor_blocks`` (start indices) are unit quaternions."""

    def __init__(self, nx: int, rotor_blocks):
        self.nx = nx
        self.blocks = tuple(int(b) for b in rotor_blocks)
        rotor = {i for b in self.blocks for i in range(b, b + 4)}
        self.other_index = [i for i in range(nx) if i not in rotor]
        # Costate layout: the state's order, each 4-component rotor block replaced by 3.
        self.layout = []  # ("rotor", block start) or ("other", state index), in costate order
        i = 0
        while i < nx:
            if i in self.blocks:
                self.layout.append(("rotor", i))
                i += 4
            else:
                self.layout.append(("other", i))
                i += 1

    @property
    def costate_size(self) -> int:
        return self.nx - len(self.blocks)

    def costate_names(self, state_names) -> list[str]:
        out = []
        for kind, i in self.layout:
            if kind == "rotor":
                stem = state_names[i].rsplit("_q", 1)[0] if "_q" in state_names[i] else f"rotor{i}"
                out += [f"{stem}_body_{c}" for c in "xyz"]
            else:
                out.append(state_names[i])
        return out

    def _split(self, lam):
        """Costate -> ({block: p (3)}, {state index: λ_i})."""
        rotor, other, k = {}, {}, 0
        for kind, i in self.layout:
            if kind == "rotor":
                rotor[i] = lam[k : k + 3]
                k += 3
            else:
                other[i] = lam[k]
                k += 1
        return rotor, other

    @staticmethod
    def body_rate(q, qdot):
        """``ω = 2 vec(q̄ ⊗ q̇)``, the body angular velocity of a (unit) rotor."""
        return lie.body_rate(q, qdot)

    def pairing(self, x, lam, xdot):
        """``Σ ⟨p_b, ω_b⟩ + Σ λ_i ṙ_i``."""
        rotor, other = self._split(lam)
        out = sum(ca.dot(rotor[b], self.body_rate(x[b : b + 4], xdot[b : b + 4])) for b in self.blocks)
        return out + sum(other[i] * xdot[i] for i in self.other_index)

    def jacobian(self, expr, x):
        """Rows: each component's gradient in costate coordinates (right-trivialized on rotors)."""
        rows = {}
        for b in self.blocks:
            def moved(qb, b=b):
                return ca.substitute(expr, x, ca.vertcat(x[:b], qb, x[b + 4 :]))
            rows[b] = lie.right_gradient(moved, [x[b : b + 4]], [ca.DM.eye(3)]).T  # (m, 3)
        cols = [rows[i] if kind == "rotor" else ca.jacobian(expr, x[i]) for kind, i in self.layout]
        return ca.horzcat(*cols)

    def gradient(self, expr, x):
        return self.jacobian(expr, x).T

    def costate_rate(self, hamiltonian, x, lam, xdot):
        """``ṗ_b = -δ𝓗/δq_b + ad*_{ω_b} p_b``, ``λ̇_i = -∂𝓗/∂x_i``."""
        grad = self.gradient(hamiltonian, x)
        rotor, _ = self._split(lam)
        coadjoint = {b: lie.ad_star(self.body_rate(x[b : b + 4], xdot[b : b + 4]), rotor[b]) for b in self.blocks}
        rates, k = [], 0
        for kind, i in self.layout:
            if kind == "rotor":
                rates.append(-grad[k : k + 3] + coadjoint[i])
                k += 3
            else:
                rates.append(-grad[k])
                k += 1
        return ca.vertcat(*rates)

    def continuity(self, x_end, lam_end, x_start, lam_start):
        """Node mismatch, ``nx + costate_size`` components (square with the raw node unknowns):
        per rotor block ``vec(q_s⁻¹ ⊗ q_e)`` (3, the rotation between them) and ``|q_s|² - 1``
        (the start on the group), the other coordinates and the costates by difference."""
        parts = [x_end[i] - x_start[i] for i in self.other_index]
        for b in self.blocks:
            qs, qe = x_start[b : b + 4], x_end[b : b + 4]
            parts = [lie.qmul(lie.qconj(qs), qe)[1:4], ca.sumsqr(qs) - 1] + parts
        return ca.vertcat(*parts, lam_end - lam_start)

    def project(self, x) -> np.ndarray:
        """``x`` with each rotor block normalised (an interpolated node state onto the group)."""
        x = np.asarray(x, float).ravel().copy()
        for b in self.blocks:
            x[b : b + 4] /= np.linalg.norm(x[b : b + 4])
        return x

    # --- maps between the ambient (Euclidean, 4 per rotor) costate and this one -------------

    def tangent_basis(self, x) -> np.ndarray:
        """``E(x)`` (nx × costate_size): the state's velocity per unit costate-coordinate motion.

        Columns ``½ q ⊗ (0, e_i)`` in the rotor blocks (``∂(q ⊗ exp(ε))/∂ε`` at 0), unit vectors elsewhere.
        """
        x = np.asarray(x, float).ravel()
        E = np.zeros((self.nx, self.costate_size))
        k = 0
        for kind, i in self.layout:
            if kind == "rotor":
                for j in range(3):
                    e = np.zeros(4)
                    e[1 + j] = 1.0
                    E[i : i + 4, k + j] = 0.5 * np.asarray(lie.qmul(x[i : i + 4], e)).ravel()
                k += 3
            else:
                E[i, k] = 1.0
                k += 1
        return E

    def from_ambient(self, x, lam_ambient) -> np.ndarray:
        """``Eᵀ λ``: a Euclidean costate of the ambient coordinates read as a group costate."""
        return self.tangent_basis(x).T @ np.asarray(lam_ambient, float).ravel()

    def unit_norm_error(self, states) -> float:
        """``max | |q| - 1 |`` over the rotor blocks of the rows of ``states``."""
        states = np.atleast_2d(np.asarray(states, float))
        if not self.blocks:
            return 0.0
        return float(max(np.max(np.abs(np.linalg.norm(states[:, b : b + 4], axis=1) - 1)) for b in self.blocks))
