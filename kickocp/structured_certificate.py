"""The second-order certificate in O(N): the inertia of the KKT matrix on the active set.

First the one sparse Cholesky factorisation of the augmented Hessian
(:mod:`kickocp.augmented_certificate`), which proves the same claim where it succeeds; the
inertia below where it does not; the dense method where neither decides.

With A the active constraint rows (equalities and strongly active inequalities) restricted to the
variables that no active bound fixes, of full row rank m, and Z an orthonormal basis of its null
space, the KKT matrix ``K(σ) = [[H - σ I, Aᵀ], [A, 0]]`` has the inertia of ``Zᵀ H Z - σ I`` plus
``(m, m, 0)`` (Sylvester's law of inertia with the Haynsworth inertia additivity of the Schur
complement). So ``K(tol)`` nonsingular with exactly m negative eigenvalues proves every
eigenvalue of the reduced Hessian above ``tol``: the strict local minimum, from one sparse
factorisation (:mod:`kickocp.block_ldl`), linear in N. Nonsingular K also proves that A has full
row rank (LICQ on those rows).

Bound-fixed variables and inactive rows are decoupled by value, not by changing the pattern:
their off-diagonal entries are zeroed and their diagonal set to +1 (each adds one known positive
eigenvalue), so the sparsity and the block ordering are those of the NLP, built once
(:class:`StructuredCertifier`) and reused by every re-solve. An active row that only touches
fixed variables is redundant with those bounds (an initial-state row of a variable at its
bound); it is decoupled too and counted in ``redundant_rows``, which also clears ``licq``.
Collocation intervals' states and rows are pivot groups (:func:`interval_groups`), eliminated
first in one batch (:class:`kickocp.block_ldl.GroupedStructure`).

Dependent active rows (LICQ fails) make K singular whatever the curvature. The augmented
Hessian needs no rank (Finsler's lemma) and counts them; where it fails, the rows that K's null
vectors show dependent are decoupled and K refactored (:meth:`StructuredCertifier.without_dependent_rows`):
decoupling rows only enlarges the tangent space, so the claim stays the claim on all the rows.

``tol`` is ``curvature_tol`` times a bound on the reduced Hessian's norm (the largest absolute
row sum of H on the free variables, at least the largest |eigenvalue| the dense method scales
by), so a "strict local minimum" here is one of the dense method too. Any other count (an
eigenvalue below ``tol``: a saddle or a degenerate point, or a K still singular) is decided by the
dense method (:func:`kickocp.second_order.certificate`), which also gives the saddle's
negative-curvature direction that the escape needs; the certificate says which method decided.

The smallest eigenvalue: the Rayleigh-Ritz values of H on a block Krylov space of the
shift-inverted reduced Hessian, ``T = Z (Zᵀ H Z - tol I)⁻¹ Zᵀ``, applied by solves with the
stored factors (``K(tol) [x; y] = [v; 0]`` gives ``x = T v``). Those Ritz vectors lie in the
tangent space, so the smallest Ritz value is an upper bound on the smallest eigenvalue, and the
shift-invert space converges to it first: its sign is proven (positive), its size an estimate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from .augmented_certificate import KRYLOV_BLOCK, KRYLOV_STEPS, AugmentedCertifier, hashed, orthonormal, triplet
from .block_ldl import GroupedStructure, LevelStructure
from .implied_bounds import active_set
from .second_order import Certificate

ZERO_ROW = 1e-14  # an active row below this (relative) on the free variables is redundant (as the dense method)
NULL_CURVATURE = 1.0  # a null vector of K whose x part exceeds this x its y part is a zero curvature, no dependency
NULL_PIVOT = 1e-6  # a pivot below this (an orthonormal basis of the null vectors' y parts) picks no row
NULL_SUPPORT = 1e-10  # ... and rows whose weights are all below this x the largest take no part
NULL_ROUNDS = 3  # K refactored after decoupling, while its null space still shows dependent rows


@dataclass
class ActiveKKT:
    """The active set's KKT values: H and J nonzeros with decoupled entries zeroed, the free
    variables, the coupled (active, not redundant) rows, counts, and the curvature tolerance."""

    hv: np.ndarray
    jv: np.ndarray
    free: np.ndarray
    coupled: np.ndarray
    active_rows: int
    redundant: int
    weakly_active: int
    tol: float
    J: ca.DM | None = None  # the Jacobian and the Hessian's upper triangle as evaluated (all entries)
    H: ca.DM | None = None
    dependent: int = 0  # active rows that fix a variable another active row fixes alone (decoupled)


def _border(n_var: int, degree: np.ndarray) -> np.ndarray:
    """Variables coupled to a large part of the NLP (the free final time): ordered last."""
    threshold = max(64.0, 16.0 * float(np.median(degree)))
    border = degree > threshold
    border[n_var:] = False
    return border


class StructuredCertifier:
    """The symbolic part (the KKT pattern's block ordering) for one NLP's derivative functions."""

    def __init__(self, derivatives, groups=None, min_block: int = 48):
        t0 = time.perf_counter()
        jac, hess = derivatives._jac, derivatives._hess
        jsp, hsp = jac.sparsity_out(1), hess.sparsity_out(0)
        # g, J and H in one call: the point and the parameters converted to CasADi once, not per function
        x, p = ca.MX.sym("x", jac.sparsity_in(0)), ca.MX.sym("p", jac.sparsity_in(1))
        lam = ca.MX.sym("lam_g", hess.sparsity_in(3))
        g, J = jac(x, p)
        self._kkt_values = ca.Function("certificate_kkt_values", [x, p, lam], [g, J, hess(x, p, 1.0, lam)])
        self.n, self.ng = jsp.size2(), jsp.size1()
        self._jr, self._jc = triplet(jsp)
        self._hr, self._hc = triplet(hsp)
        n = self.n
        rows = np.r_[self._hr, self._jr + n]
        cols = np.r_[self._hc, self._jc]
        degree = np.bincount(np.r_[rows, cols], minlength=n + self.ng)
        border = _border(n, degree)
        self._pattern = (n + self.ng, rows, cols, groups, border, min_block)
        self._structure = None
        self._off = self._hr != self._hc
        self.augmented = AugmentedCertifier(jsp, hsp, border[:n])
        self.build_time_s = time.perf_counter() - t0

    @property
    def structure(self):
        """The block ordering, built on the first use (only where the augmented Hessian did not
        decide), then kept: its time is added to ``build_time_s``."""
        if self._structure is None:
            t0 = time.perf_counter()
            size, rows, cols, groups, border, min_block = self._pattern
            if groups is not None and len(groups):
                try:
                    self._structure = GroupedStructure(size, rows, cols, groups, border, min_block)
                except ValueError:  # the groups are coupled: not pivot groups of this pattern
                    self._structure = None
            if self._structure is None:
                self._structure = LevelStructure(size, rows, cols, border, min_block)
            self.build_time_s += time.perf_counter() - t0
        return self._structure

    def active_kkt(self, x, p, lam_g, lam_x, bounds: dict, active_tol: float = 1e-6,
                   curvature_tol: float = 1e-8) -> "ActiveKKT":
        """The KKT matrix's values on the active set at ``(x, λ)`` (the numeric part)."""
        x, lam_g, lam_x = (np.asarray(v, float).ravel() for v in (x, lam_g, lam_x))
        g, J, H = self._kkt_values(x, p, lam_g)
        g = np.asarray(g).ravel()
        jv = np.asarray(J.nonzeros(), float)
        hv = np.asarray(H.nonzeros(), float)
        rows, weak_g, fixed, weak_x = active_set(J, g, x, lam_g, lam_x, bounds, active_tol, (self._jr, self._jc, jv))
        free = ~fixed
        jv = np.where(rows[self._jr] & free[self._jc], jv, 0.0)
        # A row whose entries on the free variables are rounding noise (a Radau end-point row
        # of a variable at its bound has weights ~1e-16 on the others) only restates bounds.
        significant = np.abs(jv) > ZERO_ROW * max(1.0, float(np.max(np.abs(jv), initial=0.0)))
        count = np.bincount(self._jr[significant], minlength=self.ng)
        touches_free = count > 0
        # Rows that fix one and the same free variable alone (the terminal knee angle: its own
        # row, and the continuity row from the Radau end point at its bound) are dependent: one
        # is kept, the others restate it (LICQ fails, as the dense method finds).
        single = np.flatnonzero(significant & (rows & (count == 1))[self._jr])
        _, first = np.unique(self._jc[single], return_index=True)
        dependent = np.zeros(self.ng, bool)
        dependent[self._jr[single]] = True
        dependent[self._jr[single[first]]] = False
        jv = np.where(dependent[self._jr], 0.0, jv)
        coupled = rows & touches_free & ~dependent
        hv = np.where(free[self._hr] & free[self._hc], hv, 0.0)
        # |row| sums of the symmetric H on the free variables: a bound on its 2-norm
        absolute = np.abs(hv)
        row_sums = np.bincount(self._hr, absolute, self.n) + np.bincount(self._hc[self._off], absolute[self._off], self.n)
        scale = max(float(np.max(row_sums, initial=0.0)), 1e-300)
        return ActiveKKT(hv, jv, free, coupled, int(rows.sum()), int(np.sum(rows & ~touches_free)),
                         int(weak_g.sum() + weak_x.sum()), curvature_tol * scale, J, H, int(dependent.sum()))

    def factor(self, kkt: "ActiveKKT", shift: float):
        """The factors of ``K(shift)`` and ``#{reduced-Hessian eigenvalues < shift}``, the count
        None where K(shift) is singular (LICQ fails, or an eigenvalue at the shift)."""
        diagonal = np.r_[np.where(kkt.free, -shift, 1.0), np.where(kkt.coupled, 0.0, 1.0)]
        try:
            factors = self.structure.factor_entries(np.r_[kkt.hv, kkt.jv], diagonal)
        except np.linalg.LinAlgError:  # eigh did not converge on a front (non-finite values)
            return None, None
        return factors, self._count(kkt, factors)

    def _dependent_candidates(self, kkt: "ActiveKKT", factors) -> list:
        """Coupled rows, one per null vector of K, picked from the vectors' row weights by
        elimination with pivoting (the largest weight first); none where a vector is no dependency."""
        V = factors.null_vectors()
        rows = np.flatnonzero(kkt.coupled)
        Y = V[self.n:][rows]
        if not (Y.size and np.all(np.isfinite(Y))):
            return []
        # a dependency is (0, y); a zero curvature at the shift has x parts: then nothing is picked
        if np.any(np.linalg.norm(V[:self.n], axis=0) > NULL_CURVATURE * np.linalg.norm(Y, axis=0)):
            return []
        largest = float(np.max(np.abs(Y)))
        # only the rows the null space weighs (the arc's): an elimination never picks the others
        weighed = np.max(np.abs(Y), axis=1) > NULL_SUPPORT * largest
        rows, picked = rows[weighed], []
        # an orthonormal basis of the y parts, then partial pivoting column by column (LU of
        # its rows): each picked row has weight 1 in a combination of the null vectors that has
        # weight 0 on the rows picked before
        work = np.linalg.qr(Y[weighed])[0]
        for j in range(work.shape[1]):
            i = int(np.argmax(np.abs(work[:, j])))
            if not abs(work[i, j]) > NULL_PIVOT:
                break
            picked.append(int(rows[i]))
            work[:, j + 1:] -= np.outer(work[:, j] / work[i, j], work[i, j + 1:])
        return picked

    @staticmethod
    def _count(kkt: "ActiveKKT", factors) -> int | None:
        m = int(kkt.coupled.sum())
        if factors.inertia.zero or factors.inertia.negative < m:
            return None
        return factors.inertia.negative - m

    def certificate(self, x, p, lam_g, lam_x, bounds: dict, active_tol: float = 1e-6,
                    curvature_tol: float = 1e-8, dense=None) -> Certificate:
        """The verdict; ``dense()`` (no arguments) computes the dense certificate where this one
        cannot decide."""
        t0 = time.perf_counter()
        kkt = self.active_kkt(x, p, lam_g, lam_x, bounds, active_tol, curvature_tol)
        tangent = int(kkt.free.sum()) - int(kkt.coupled.sum())
        if kkt.free.any():  # first the one sparse Cholesky of the augmented Hessian (kickocp.augmented_certificate)
            proof = self.augmented.prove(kkt.J, kkt.H, kkt.free, kkt.coupled, kkt.tol)
            # dependent rows (LICQ fails) leave the proof as it is and the tangent space larger
            if proof is not None and proof[0] > kkt.tol and tangent + proof[1] > 0:
                return self._minimum(replace(kkt, dependent=kkt.dependent + proof[1]), proof[0], tangent + proof[1],
                                     t0, "augmented Hessian")
        factors, below = self.factor(kkt, kkt.tol)
        if factors is not None and factors.inertia.zero:
            # K singular: where its null vectors are dependent active rows (LICQ fails), those
            # rows are decoupled and the rest proves the claim on the same tangent space
            reduced = self.without_dependent_rows(kkt, factors)
            if reduced is not None:
                kkt, factors = reduced
                below = self._count(kkt, factors)
                tangent = int(kkt.free.sum()) - int(kkt.coupled.sum())
        smallest = float("inf")
        if below == 0 and tangent:
            # a Ritz value at or below tol would contradict the count: rounding decided it, so
            # the dense method decides instead
            smallest = self._smallest(factors, kkt.hv, kkt.free, tangent)
            if not smallest > kkt.tol:
                below = None
        if below != 0:  # a saddle, a degenerate point, or K singular: the dense method decides
            if dense is None:
                raise np.linalg.LinAlgError("the structured certificate cannot decide and no dense method was given")
            cert = dense()
            cert.method = "dense"
            cert.time_s = time.perf_counter() - t0
            return cert
        return self._minimum(kkt, smallest, tangent, t0, "KKT inertia")

    def without_dependent_rows(self, kkt: "ActiveKKT", factors):
        """``(kkt, factors)`` with the active rows that K's numerical null space shows dependent
        decoupled (counted in ``dependent``) and K refactored; None where that null space is not
        one of dependent rows, or K is still singular after ``NULL_ROUNDS`` rounds.

        A null vector (x, y) of K has A x = 0 and Aᵀ y = -(H - σ I) x: for dependent rows x = 0
        and Aᵀ y = 0, for an eigenvalue of the reduced Hessian at σ x ≠ 0 (then nothing is
        picked). The rows are picked from the vectors' y parts by elimination with pivoting (the
        largest weight first: each picked row is a combination of the others), one per null
        vector. Decoupling rows only enlarges the tangent space, so what the refactored
        K then proves holds on the tangent space of all the rows, whatever was picked, and by
        Cauchy's interlacing a reduced eigenvalue at or below σ stays so on the larger space:
        nothing is proven that is not true. Which rows count as dependent (the tangent dimension
        reported) is K's numerical rank: its zero threshold (:mod:`kickocp.block_ldl`)."""
        original, drop = kkt, np.zeros(self.ng, bool)
        for _ in range(NULL_ROUNDS):
            picked = self._dependent_candidates(kkt, factors)
            if not picked:
                return None
            drop[picked] = True
            kkt = replace(original, jv=np.where(drop[self._jr], 0.0, original.jv), coupled=original.coupled & ~drop,
                          dependent=original.dependent + int(drop.sum()))
            factors, _ = self.factor(kkt, kkt.tol)
            if factors is None:
                return None
            if not factors.inertia.zero:
                break
        else:
            return None
        return kkt, factors

    @staticmethod
    def _minimum(kkt: "ActiveKKT", smallest: float, tangent: int, t0: float, proof: str) -> Certificate:
        return Certificate("strict local minimum", smallest, 0, tangent, kkt.active_rows, int((~kkt.free).sum()),
                           kkt.weakly_active, kkt.redundant == 0 and kkt.dependent == 0, kkt.redundant, kkt.tol, time.perf_counter() - t0,
                           None, "structured", proof, kkt.redundant + kkt.dependent)

    def _smallest(self, factors, hv, free, tangent: int) -> float:
        """The smallest Ritz value of H on the shift-invert block Krylov space (an upper bound on
        the smallest eigenvalue of the reduced Hessian)."""
        n, total = self.n, self.n + self.ng
        width = min(KRYLOV_BLOCK, tangent)
        # Deterministic pseudo-random start vectors: an integer hash of the indices (numpy.random
        # would be imported for them: 10 ms in the first certificate of a process).
        count = int(free.sum())
        block = np.zeros((total, width))
        block[:n][free] = hashed(count, width)
        spaces = []
        for _ in range(min(KRYLOV_STEPS, max(1, tangent // width))):
            block = factors.solve(block)
            block[n:] = 0.0  # the multiplier part: the next right-hand side is [v; 0]
            block = orthonormal(block)
            if not block.shape[1]:
                break
            spaces.append(block[:n])
        # Only directions the solves produced (in the tangent space): a rank-deficient block's
        # QR would add rounding noise from outside it, where H may curve down.
        S = orthonormal(np.hstack(spaces)) if spaces else np.zeros((n, 0))
        if not S.shape[1]:
            return -np.inf  # nothing to bound the eigenvalue with: the dense method decides
        HS = self._hessian_times(hv, S)
        ritz = np.linalg.eigvalsh((S.T @ HS + HS.T @ S) / 2)
        return float(ritz[0])

    def _hessian_times(self, hv, V):
        """Full (symmetric) H, from its upper triangle's values, times V."""
        off = self._off
        rows, cols, values = np.r_[self._hr, self._hc[off]], np.r_[self._hc, self._hr[off]], np.r_[hv, hv[off]]
        return np.column_stack([np.bincount(rows, values * V[cols, j], self.n) for j in range(V.shape[1])])


def interval_groups(nlp) -> np.ndarray | None:
    """KKT nodes (variables, then n + rows) of each collocation interval's states and the
    collocation rows that determine them: pivot groups (:class:`kickocp.block_ldl.GroupedStructure`),
    or None where the NLP has no such blocks."""
    states, rows = nlp.variables.get("collocation_state"), nlp.constraints.get("collocation")
    nodes = nlp.variables.get("state")
    if states is None or rows is None or nodes is None or states.shape != rows.shape:
        return None
    N = nodes.shape[1] - 1
    if N < 1 or states.shape[1] % N:
        return None
    d = states.shape[1] // N
    n = len(nlp.guess)
    var = states.index.reshape(states.shape, order="F")
    row = rows.index.reshape(rows.shape, order="F") + n
    return np.stack([np.r_[var[:, k * d:(k + 1) * d].ravel(), row[:, k * d:(k + 1) * d].ravel()] for k in range(N)])
