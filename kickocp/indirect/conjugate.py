"""Conjugate points along an extremal: Jacobi fields and the first conjugate time (as HamPath).

The Jacobi fields are solutions of the variational system of the extremal flow, ``δy' = A δy``
(``A = ∂F/∂y``, the linearised Pontryagin system), started in the initial Lagrangian subspace:
the initial state is fixed, so ``δx(0) = 0`` and ``δλ(0)`` is arbitrary. Their state parts are
``δx(t) = (∂x(t)/∂λ(0)) δλ(0)``, taken in the tangent coordinates of the costate space (on a rotor
block, the body rotation ``2 vec(q̄ ⊗ δq)``: ``T(x)``, read off the space's pairing).

**The test (free final time, 𝓗 ≡ 0).** The candidate trajectories of the fixed-endpoint problem
near the extremal are the images of the exponential map ``(λ(0), t) ↦ x(t; x0, λ(0))``
restricted to the level set ``{λ(0) : 𝓗(x0, λ(0)) = 0}`` (the free final time makes 𝓗 vanish):
``nl - 1`` directions ``δλ(0) ∈ B``, the tangent of the level set (``⟨δλ(0), ∂𝓗/∂λ⟩ = 0``,
``∂𝓗/∂λ`` the velocity ``T ẋ(0)``), and the time. ``t_c`` is conjugate when that map is
singular, i.e. when

    D(t) = det [ T δx_1(t), …, T δx_{nl-1}(t), T ẋ(t) ] = 0,          δx_i from δλ_i(0) ∈ B,

the rank of the state part of the Jacobi fields, modulo the field along the flow, drops
(Bonnard, Caillau, Trélat, ESAIM COCV 13 (2007), the normal free-final-time case). With the
strengthened Legendre condition (checked by :mod:`.pmp`) the extremal is locally optimal for the
fixed-endpoint problem (free t1, L∞-close controls) up to its first conjugate time and not
beyond it. ``fixed_final_time=True`` gives the classical test
``det T δx(t) = 0`` over all ``nl`` fields (the textbook Jacobi equation; tested on ẍ = -x).

**The end manifold.** The problem's end is in general a manifold, not a point (the roundhouse's
hard end leaves the knee rate free, a soft end all of state space; the planar hard end with
tangential arrival fixes all four states, a point). Every trajectory with the extremal's end point is admissible for it, so a conjugate time
inside (0, t1) means the extremal is not a local minimum of the problem either (it is beaten
already among trajectories with its own end point): "none" is a necessary condition. It is not
sufficient for the manifold problem: that needs also no *focal* point (the Jacobi fields
compared with the terminal Lagrangian subspace at t1), which is not tested here.

Numerics: the fields are integrated with the flow by Gragg–Bulirsch–Stoer extrapolation
(:func:`kickocp.integrators.gbs_step`) on ``points`` equal steps over [0, t1], with the sequence
2, 4, 6 (order 6, 15 right-hand sides a step) rather than the shooting's 2, …, 12 (order 12, 48):
only the sign of D is read off the fields, and at the default 1000 steps order 6 already leaves
them about 1e-14 relative from order 12's (measured on the roundhouse, 1.5e-10 at 200 steps),
while the step's expression is a third as long; D is evaluated on
column-normalised matrices (scale-free, |d| ≤ 1 by Hadamard); a sign change of ``d`` between
two grid points is refined by bisection with a single step from the left grid point. Only sign
changes are detected: a conjugate point of even multiplicity (no sign change) would be missed.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..integrators import gbs_step
from .pmp import PMPSystem


#: GBS step sequence of the Jacobi fields: order 6 (see the module's "Numerics").
JACOBI_SEQUENCE = (2, 4, 6)


@dataclass
class ConjugateReport:
    time: float | None  # first conjugate time in (0, t1), or None
    test: str  # which determinant
    points: int  # grid steps over [0, t1]

    def summary(self):
        return {"conjugate_time": self.time, "conjugate_test": self.test}


#: Jacobi steps already built in this process, by the extremal flow's serialized expression: a
#: solve's conjugate check, a second check of the same extremal (to 3 t1, scripts/indirect_trust.py)
#: and another kick with the same flow (another end, another start) rebuild the same step, 1.4 s of
#: CSE on the roundhouse. The same expression gives the same Function: the same values bit for bit.
_STEPS: dict[tuple, ca.Function] = {}
_STEPS_KEPT = 16
_ACCUMULATED: dict[tuple, ca.Function] = {}  # the steps' mapaccum over a grid, by (step key, points)


def _flow_key(pmp: PMPSystem):
    try:
        text = pmp.flow.serialize()
    except Exception:  # a flow CasADi cannot serialize: built every time
        return None
    return (hashlib.sha256(text.encode()).hexdigest(), pmp.nx, pmp.nl, JACOBI_SEQUENCE)


def _jacobi_step(pmp: PMPSystem) -> ca.Function:
    nx, nl, ny = pmp.nx, pmp.nl, pmp.ny
    y, Y, P, H = ca.SX.sym("y", ny), ca.SX.sym("Y", ny, nl), ca.SX.sym("P"), ca.SX.sym("H")
    F = pmp.flow(y)
    A = ca.jacobian(F, y)
    v = ca.vertcat(y, ca.vec(Y))
    rhs = ca.Function("jacobi_rhs", [v, P], [ca.vertcat(P * F, ca.vec(P * ca.mtimes(A, Y)))], {"cse": True})
    return ca.Function("jacobi_step", [v, P, H], [gbs_step(lambda w: rhs(w, P), v, H, JACOBI_SEQUENCE)], {"cse": True})


class JacobiFields:
    """The flow ``y = (x, λ)`` with ``Y = ∂y/∂λ(0)`` (``ny × nl``), stepped by extrapolation."""

    def __init__(self, pmp: PMPSystem):
        self.pmp = pmp
        nx, nl = pmp.nx, pmp.nl
        self._key = _flow_key(pmp)
        step = _STEPS.get(self._key) if self._key is not None else None
        if step is None:
            step = _jacobi_step(pmp)
            if self._key is not None:
                if len(_STEPS) >= _STEPS_KEPT:  # the oldest out (dicts keep insertion order)
                    oldest = next(iter(_STEPS))
                    del _STEPS[oldest]
                    for k in [k for k in _ACCUMULATED if k[0] == oldest]:
                        del _ACCUMULATED[k]
                _STEPS[self._key] = step
        self.step = step
        # T(x): tangent coordinates of a state variation, from the pairing ⟨λ, T(x) δx⟩.
        x, lam, xd = ca.SX.sym("x", nx), ca.SX.sym("lam", nl), ca.SX.sym("xd", nx)
        T = ca.jacobian(ca.gradient(pmp.space.pairing(x, lam, xd), lam), xd)
        self.tangent = ca.Function("tangent_map", [x], [T])

    def start(self, x0, lam0) -> np.ndarray:
        nx, nl = self.pmp.nx, self.pmp.nl
        Y0 = np.vstack([np.zeros((nx, nl)), np.eye(nl)])
        return np.concatenate([np.asarray(x0, float), np.asarray(lam0, float), Y0.ravel(order="F")])

    def split(self, v):
        ny, nl = self.pmp.ny, self.pmp.nl
        return v[:ny], v[ny:].reshape(ny, nl, order="F")

    def grid(self, v0, t1, points):
        """The extended state at ``s = k / points`` (rows), ``k = 0..points``."""
        acc = _ACCUMULATED.get((self._key, points)) if self._key is not None else None
        if acc is None:
            acc = self.step.mapaccum(points)
            if self._key is not None and self._key in _STEPS:
                _ACCUMULATED[self._key, points] = acc
        vs = np.asarray(acc(v0, t1, 1.0 / points)).T
        return np.vstack([v0, vs])


def _level_set_basis(velocity0) -> np.ndarray:
    """Orthonormal basis of ``{δλ : ⟨δλ, v0⟩ = 0}``: the tangent of the level set 𝓗 = 0."""
    v = np.asarray(velocity0, float).reshape(1, -1)
    _, _, vt = np.linalg.svd(v)
    return vt[1:].T


class JacobiDeterminant:
    """``d(s)``: the column-normalised determinant of the test, from the extended state."""

    def __init__(self, fields: JacobiFields, v0, fixed_final_time: bool):
        self.fields, self.fixed = fields, fixed_final_time
        pmp = fields.pmp
        y0, _ = fields.split(v0)
        self.B = np.eye(pmp.nl) if fixed_final_time else _level_set_basis(self.velocity(y0))

    def velocity(self, y):
        pmp = self.fields.pmp
        T = np.asarray(self.fields.tangent(y[: pmp.nx]))
        return T @ np.asarray(pmp.flow(y)).ravel()[: pmp.nx]

    def __call__(self, v) -> float:
        return float(self.along(np.asarray(v, float)[None, :])[0])

    def along(self, vs) -> np.ndarray:
        """``d`` at every row of ``vs``: ``det [T δx_1 … T δx_k (, T ẋ)]`` with unit columns, for all
        rows in one call of each CasADi Function (their ``map``) and stacked NumPy products, not a
        Python loop of per-point calls (which took most of the test's time on the roundhouse's
        1000 points)."""
        pmp, fields = self.fields.pmp, self.fields
        n, nx, nl = len(vs), pmp.nx, pmp.nl
        y = vs[:, :pmp.ny]
        T = np.asarray(fields.tangent.map(n)(y[:, :nx].T)).reshape(nl, n, nx).transpose(1, 0, 2)
        Y = vs[:, pmp.ny:].reshape(n, nl, pmp.ny).transpose(0, 2, 1)
        cols = T @ Y[:, :nx] @ self.B
        if not self.fixed:
            xdot = np.asarray(pmp.flow.map(n)(y.T)).T[:, :nx]
            cols = np.concatenate([cols, T @ xdot[:, :, None]], axis=2)
        norms = np.linalg.norm(cols, axis=1, keepdims=True)
        return np.linalg.det(cols / np.where(norms > 0, norms, 1.0))


def first_conjugate_time(pmp: PMPSystem, x0, lam0, t1: float, points: int = 1000,
                         fixed_final_time: bool = False) -> ConjugateReport:
    """The first conjugate time of the extremal from ``(x0, λ(0))`` in (0, t1), or ``None``."""
    fields = JacobiFields(pmp)
    v0 = fields.start(x0, lam0)
    det = JacobiDeterminant(fields, v0, fixed_final_time)
    vs = fields.grid(v0, t1, points)
    d = det.along(vs[1:]) if np.all(np.isfinite(vs)) else np.full(1, np.nan)
    test = ("det T ∂x/∂λ(0) (fixed final time)" if fixed_final_time
            else "det [T ∂x/∂λ(0) B, T ẋ] (B: tangent of 𝓗(x0, λ(0)) = 0; free final time)")
    report = ConjugateReport(None, test, points)
    if not np.all(np.isfinite(d)):  # s = 1/points ... 1 (D(0) = 0: δx(0) = 0)
        report.test = "not computed (the Jacobi fields overflow)"
        return report
    for k in range(len(d) - 1):
        if d[k] == 0.0 or np.sign(d[k]) == np.sign(d[k + 1]):
            continue
        # a sign change between s_a = (k+1)/points and s_b = (k+2)/points; one step from s_a
        s_a, s_b = (k + 1) / points, (k + 2) / points
        va, da = vs[k + 1], d[k]
        lo, hi = 0.0, s_b - s_a
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            dm = det(np.asarray(fields.step(va, t1, mid)).ravel())
            if np.sign(dm) == np.sign(da):
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-15:
                break
        s_c = s_a + 0.5 * (lo + hi)
        if s_c < 1 - 1e-9:  # inside (0, t1): a zero at t1 itself is not an interior conjugate point
            report.time = float(s_c * t1)
        return report
    return report
