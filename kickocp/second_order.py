"""Second-order certificate of an NLP solution: the reduced Hessian on the active constraints.

At a KKT point ``x*`` with multipliers ``λ`` (Ipopt's: Lagrangian ``L = f + λᵀ g``, bound
multipliers ``λ_x``), the second-order sufficient condition with strict complementarity is that
``∇²L`` is positive definite on the tangent space of the active constraints,
``T = {d : A d = 0}``, A the rows of ``∂g/∂x`` of the equalities and of the strongly active
inequalities, and the unit rows of the strongly active variable bounds. With ``Z`` an
orthonormal basis of T, the verdict reads the eigenvalues of ``Zᵀ ∇²L Z``:

* all above ``+tol`` -> "strict local minimum" (SOSC holds: an isolated local minimiser);
* one below ``-tol`` -> "saddle" (the second-order *necessary* condition fails: moving along
  that eigenvector, corrected back onto the constraints, lowers the cost);
* otherwise "degenerate" (zero curvature to ``tol``: second order decides nothing).

``tol`` is relative to the largest |eigenvalue| of the reduced Hessian. A constraint is
strongly active when its multiplier exceeds ``active_tol`` (relative to the largest
multiplier, at least 1) and its value is within ``active_tol`` (relative to max(1, |bound|))
of the bound; an inequality at its bound with a smaller multiplier is *weakly* active, counted
(``weakly_active``) but not imposed: positive curvature on the larger space is still
sufficient, so the minimum verdict stays a sufficient condition.

Method (the dense one): a null-space basis from a dense QR factorisation of Aᵀ (numpy only),
after the active bound rows are eliminated by dropping their variables (a bound's tangent space
fixes that variable). Its cost grows like N³; results are certified first by the KKT inertia
(:mod:`kickocp.structured_certificate`, linear in N, dependent active rows included), and this
method decides where that one cannot (saddles, whose negative-curvature direction the escape
needs; degenerate points; dependent rows it cannot separate from a zero curvature) and is its test
oracle. LICQ is checked on the way: a rank-deficient A (|R_ii| below
1e-10 of the largest) is reported (``licq: false``) and the basis then comes from an SVD, whose
null space is exact.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .implied_bounds import active_set

@dataclass
class Certificate:
    verdict: str
    min_eigenvalue: float
    negative_directions: int
    tangent_dimension: int
    active_constraints: int
    active_bounds: int
    weakly_active: int
    licq: bool
    redundant_rows: int
    tolerance: float
    time_s: float
    direction: np.ndarray | None = None  # unit direction of most negative curvature, in x (saddles)
    method: str = "dense"  # "structured" (kickocp.structured_certificate) or "dense" (this module)
    proof: str = "null space"  # structured: "augmented Hessian" (one sparse Cholesky) or "KKT inertia"
    # active constraints (rows and bounds) that are combinations of the others: their number
    # minus the rank of their gradients (the zero rows and the rows restating bounds included)
    dependent_rows: int = 0

    def summary(self) -> dict:
        return {"verdict": self.verdict, "min_eigenvalue": self.min_eigenvalue,
                "negative_directions": self.negative_directions, "tangent_dimension": self.tangent_dimension,
                "active_constraints": self.active_constraints, "active_bounds": self.active_bounds,
                "weakly_active": self.weakly_active, "licq": self.licq,
                "redundant_rows": self.redundant_rows, "dependent_rows": self.dependent_rows, "tolerance": self.tolerance,
                "time_s": self.time_s, "method": self.method, "proof": self.proof}


class LagrangianDerivatives:
    """The NLP's constraint Jacobian and Lagrangian Hessian as numpy-evaluable functions: the
    interval-by-interval ones the solver uses (kickocp.derivatives) where the NLP has them,
    CasADi's AD of the whole NLP otherwise."""

    def __init__(self, nlp):
        staged = nlp.derivatives()
        if staged is not None:
            self._jac, self._hess = staged.jac_g, staged.hess_lag
        else:
            d = nlp.problem_dict()
            x, p = d["x"], d["p"]
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", d["g"].numel())
            self._jac = ca.Function("jac_g", [x, p], [d["g"], ca.jacobian(d["g"], x)], ["x", "p"], ["g", "jac_g_x"])
            H = ca.triu(ca.hessian(lam_f * d["f"] + ca.dot(lam_g, d["g"]), x)[0])
            self._hess = ca.Function("hess_l", [x, p, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"],
                                     ["triu_hess_gamma_x_x"])

    def jacobian(self, x, p) -> np.ndarray:
        return np.asarray(ca.densify(self._jac(x, p)[1]))

    def hessian(self, x, p, lam_g) -> np.ndarray:
        upper = np.asarray(ca.densify(self._hess(x, p, 1.0, lam_g)))
        return upper + np.triu(upper, 1).T


def null_space(A: np.ndarray, n: int, rank_tol: float = 1e-10) -> tuple[np.ndarray, bool]:
    """Orthonormal basis of {d in R^n : A d = 0} and whether A has full row rank."""
    m = A.shape[0]
    if m == 0:
        return np.eye(n), True
    if m < n:
        Q, R = np.linalg.qr(A.T, mode="complete")
        diag = np.abs(np.diag(R))
        if diag.min() > rank_tol * max(diag.max(), 1e-300):
            return Q[:, m:], True
    _, s, Vt = np.linalg.svd(A, full_matrices=True)
    rank = int(np.sum(s > rank_tol * max(s[0], 1e-300))) if s.size else 0
    return Vt[rank:].T, rank == m


def _triplets(matrix: ca.DM):
    rows, cols = matrix.sparsity().get_triplet()
    return np.asarray(rows, int), np.asarray(cols, int), np.asarray(matrix.nonzeros(), float)


def _dense(matrix: ca.DM) -> np.ndarray:
    """A sparse DM as a numpy array, through its nonzeros (CasADi's own conversion goes through
    a Python list of every element: seconds at these sizes)."""
    out = np.zeros(matrix.shape)
    rows, cols, values = _triplets(matrix)
    out[rows, cols] = values
    return out


def _sparse_times(triplets, n_rows: int, dense: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """(rows, cols, values) sparse matrix times ``dense``: 2 nnz k flops, in chunks of nonzeros."""
    rows, cols, values = triplets
    out = np.zeros((n_rows, dense.shape[1]))
    order = np.argsort(rows, kind="stable")
    rows, cols, values = rows[order], cols[order], values[order]
    for start in range(0, len(rows), chunk):
        r, c, v = rows[start:start + chunk], cols[start:start + chunk], values[start:start + chunk]
        heads = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
        out[r[heads]] += np.add.reduceat(dense[c] * v[:, None], heads, axis=0)
    return out


def tangent_basis(J: ca.DM, active_rows, fixed, dependent=None, determining=None):
    """A basis Z (not orthonormal) of {d : J[active_rows] d = 0, d[fixed] = 0}; whether the
    active rows are independent (LICQ); how many rows were redundant.

    With ``dependent`` (variables) and ``determining`` (active equality rows of as many), those
    rows are first solved for the dependent variables by a sparse LU (CasADi's csparse): the
    discrete dynamics give the states from the controls and t1, so ``Z1 = [-E_D⁻¹ E_I; I]``;
    the remaining rows (boundary, active inequalities and bounds) are then few, and their null
    space within Z1 is a small dense problem. Without that split: one dense QR of the rows.
    """
    n = J.size2()
    bound_rows = np.flatnonzero(fixed)
    if dependent is not None:
        D, E = np.flatnonzero(dependent), np.flatnonzero(determining)
        I = np.flatnonzero(~np.asarray(dependent))
        others = np.setdiff1d(np.flatnonzero(active_rows), E)
        JE = J[E.tolist(), :]
        # A dense LU (LAPACK) of E_D: faster here than CasADi's sparse one, whose dense result
        # crosses into numpy element by element.
        try:
            solved = np.linalg.solve(_dense(JE[:, D.tolist()]), _dense(JE[:, I.tolist()])) if len(D) == len(E) else None
        except np.linalg.LinAlgError:
            solved = None
        if solved is not None and np.all(np.isfinite(solved)):
            Z1 = np.zeros((n, len(I)))
            Z1[I, np.arange(len(I))] = 1.0
            Z1[D] = -solved
            JB = J[others.tolist(), :]
            B = np.vstack([_dense(JB) @ Z1, Z1[bound_rows]])
            keep = np.max(np.abs(B), axis=1, initial=0.0) > 1e-14 * max(1.0, float(np.max(np.abs(B), initial=0.0)))
            Z2, licq = null_space(B[keep], len(I))
            return Z1 @ Z2, licq, int((~keep).sum())
    A = _dense(J[np.flatnonzero(active_rows).tolist(), :])
    A = np.vstack([A, np.eye(n)[bound_rows]])
    keep = np.any(A != 0.0, axis=1)
    Z, licq = null_space(A[keep], n)
    return Z, licq, int((~keep).sum())


def certificate(derivatives: LagrangianDerivatives, x, p, lam_g, lam_x, bounds: dict, active_tol: float = 1e-6,
                curvature_tol: float = 1e-8, dependent=None, determining=None) -> Certificate:
    """The verdict at ``(x, λ)`` for the NLP with ``bounds`` (lbx, ubx, lbg, ubg); ``dependent``
    and ``determining`` (masks of variables and constraint rows) as :func:`tangent_basis`."""
    t0 = time.perf_counter()
    x, lam_g, lam_x = (np.asarray(v, float).ravel() for v in (x, lam_g, lam_x))
    g, J = derivatives._jac(x, p)
    g = np.asarray(g).ravel()
    rows, weak_g, fixed, weak_x = active_set(J, g, x, lam_g, lam_x, bounds, active_tol)  # kickocp.implied_bounds
    if determining is not None and not np.all(rows[np.asarray(determining)]):
        dependent = determining = None  # the split needs its rows active (equalities)
    Z, licq, redundant = tangent_basis(J, rows, fixed, dependent, determining)
    eigenvalues, L, W, scale = _reduced(derivatives, x, p, lam_g, Z)
    tol = curvature_tol * scale
    cone = None
    if np.any(eigenvalues < -tol) and (weak_g.any() or weak_x.any()):
        # Negative curvature on the space that leaves the weakly active constraints free need not
        # be a saddle (those constraints may forbid the direction): decided on the critical cone,
        # where each weakly active constraint may only be left toward its feasible side.
        G = _feasible_side_rows(J, g, x, bounds, weak_g, weak_x)
        cone = critical_cone_minimum(Z, L, W, G, tol)
        if cone is None:  # too many to enumerate: imposed too, no negative curvature left -> degenerate
            Zw, _, _ = tangent_basis(J, rows | weak_g, fixed | weak_x, dependent, determining)
            ew, _, _, sw = _reduced(derivatives, x, p, lam_g, Zw)
            if not np.any(ew < -curvature_tol * sw):
                eigenvalues = np.where(eigenvalues < -tol, 0.0, eigenvalues)  # reported as zero curvature
    if cone is not None:
        smallest, cone_direction = cone
        negative = int(smallest < -tol)
    else:
        negative = int(np.sum(eigenvalues < -tol))
        smallest = float(eigenvalues[0]) if eigenvalues.size else float("inf")
    if negative:
        verdict = "saddle"
    elif smallest > tol:
        verdict = "strict local minimum"  # an empty tangent space (or cone): an isolated feasible point
    else:
        verdict = "degenerate"
    direction = None
    if negative and cone is not None:
        direction = cone_direction
    elif negative:
        direction = Z @ np.linalg.solve(L.T, np.linalg.eigh(W)[1][:, 0])
        direction /= np.linalg.norm(direction)
    dependent_rows = int(rows.sum() + fixed.sum()) - (x.size - int(Z.shape[1]))  # minus the rank
    return Certificate(verdict, smallest, negative, int(Z.shape[1]), int(rows.sum()), int(fixed.sum()),
                       int(weak_g.sum() + weak_x.sum()), bool(licq), redundant, tol, time.perf_counter() - t0, direction,
                       dependent_rows=dependent_rows)


#: Weakly active constraints whose faces of the critical cone are enumerated (2^k faces).
MAX_CONE_FACES = 10


def _feasible_side_rows(J, g, x, bounds, weak_g, weak_x) -> np.ndarray:
    """The weakly active constraints' gradients, signed so that ``G d >= 0`` keeps each feasible
    to first order: +∇g at a lower bound, -∇g at an upper one (unit rows for variable bounds)."""
    parts = []
    for mask, values, lower, upper, rows_of in ((weak_g, g, bounds["lbg"], bounds["ubg"], lambda i: _dense(J[i.tolist(), :])),
                                                (weak_x, x, bounds["lbx"], bounds["ubx"], lambda i: np.eye(x.size)[i])):
        index = np.flatnonzero(mask)
        if index.size:
            at_upper = np.abs(np.asarray(upper)[index] - values[index]) < np.abs(values[index] - np.asarray(lower)[index])
            parts.append(np.where(at_upper[:, None], -1.0, 1.0) * rows_of(index))
    return np.vstack(parts) if parts else np.zeros((0, x.size))


def critical_cone_minimum(Z, L, W, G, tol: float):
    """``(min, direction)`` of the curvature d ᵀ∇²L d over unit d in the critical cone
    ``{d in span Z : G d >= 0}`` (the strongly active constraints' tangent space, each weakly
    active constraint left only toward its feasible side); None when G has more than
    ``MAX_CONE_FACES`` rows.

    The minimiser lies in the relative interior of some face {G_S d = 0, G_rest d > 0}, where it
    is the smallest eigenvector of the reduced Hessian on that face's subspace (a Rayleigh
    quotient on a subspace has no other local minima): so every face's smallest eigenvector, of
    either sign, strictly inside the other constraints is a candidate, and the least is the
    minimum. An empty cone ({0}) gives +inf. ``W`` is the reduced Hessian in the orthonormal
    basis ``Z L⁻ᵀ`` (:func:`_reduced`)."""
    if G.shape[0] > MAX_CONE_FACES:
        return None
    Q = np.linalg.solve(L, Z.T).T  # orthonormal basis of span Z
    B = G @ Q
    norms = np.maximum(np.linalg.norm(B, axis=1), 1e-300)
    best, best_v = np.inf, None
    for faces in range(2 ** len(B)):
        on = np.array([(faces >> i) & 1 for i in range(len(B))], bool)
        N = null_space(B[on], B.shape[1])[0] if on.any() else np.eye(B.shape[1])
        if N.shape[1] == 0:
            continue
        values, vectors = np.linalg.eigh(N.T @ W @ N)
        v = N @ vectors[:, 0]
        for sign in (1.0, -1.0):
            # strictly inside the others, to rounding (a point on one of them is another face's)
            if values[0] < best and np.all(sign * (B[~on] @ v) > -1e-12 * norms[~on]):
                best, best_v = float(values[0]), sign * v
    if best_v is None:
        return np.inf, None
    direction = Q @ best_v
    return best, direction / np.linalg.norm(direction)


def _reduced(derivatives, x, p, lam_g, Z):
    """Eigenvalues of the reduced Hessian on span(Z) (ascending), its factors, and their scale."""
    L = W = None
    if Z.shape[1]:
        r, c, v = _triplets(ca.DM(derivatives._hess(x, p, 1.0, lam_g)))
        off = r != c  # the full Hessian from its upper triangle
        S = Z.T @ _sparse_times((np.r_[r, c[off]], np.r_[c, r[off]], np.r_[v, v[off]]), x.size, Z)
        S = (S + S.T) / 2
        # Z is not orthonormal: the eigenvalues of the reduced Hessian in an orthonormal basis
        # of the same space are those of L⁻¹ S L⁻ᵀ, L L ᵀ = Zᵀ Z.
        L = np.linalg.cholesky(Z.T @ Z)
        W = np.linalg.solve(L, np.linalg.solve(L, S).T).T
        W = (W + W.T) / 2
        eigenvalues = np.linalg.eigvalsh(W)  # the vectors only for a saddle (below): 3x cheaper
        scale = max(float(np.max(np.abs(eigenvalues))), 1e-300)
    else:
        eigenvalues, scale = np.zeros(0), 1.0
    return eigenvalues, L, W, scale


# The transcription template's names (kickocp.transcriptions._template): node and collocation
# states, and the rows that determine them from the controls and t1 (start, discrete dynamics).
DEPENDENT_BLOCKS = ("state", "collocation_state")
DETERMINING_ROWS = ("initial", "collocation", "continuity")


def dynamics_split(nlp):
    """(dependent, determining) masks for :func:`tangent_basis`, or (None, None) when the NLP
    lacks those blocks or they do not pair up."""
    dependent = np.zeros(len(nlp.guess), bool)
    determining = np.zeros(len(nlp.bounds()["lbg"]), bool)
    for name in DEPENDENT_BLOCKS:
        if name in nlp.variables:
            dependent[nlp.variables[name].index] = True
    for name in DETERMINING_ROWS:
        if name in nlp.constraints:
            determining[nlp.constraints[name].index] = True
    if not dependent.any() or dependent.sum() != determining.sum():
        return None, None
    return dependent, determining
