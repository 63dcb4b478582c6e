"""The strict local minimum proven by one sparse Cholesky: the augmented Hessian ``H + ρAᵀA``.

Finsler's lemma, the easy direction: if ``M = H - s I + ρ AᵀA`` is positive definite for some
ρ ≥ 0, then ``dᵀ H d > s |d|²`` for every d with ``A d = 0`` (there ``dᵀ AᵀA d = 0``): every
eigenvalue of the reduced Hessian ``Zᵀ H Z`` is above s. And where the reduced Hessian is
positive definite, M is for every ρ above some threshold. So one LDLᵀ factorisation of the
sparse, positive definite M, which needs no pivoting (CasADi's "ldl" with its fill-reducing
ordering: a C loop, linear in N for these banded patterns, no Python per block), proves the
minimum; its count of negative pivots (``Linsol.neig``) is zero and none is zero. A
factorisation that runs to the end with positive pivots is backward stable whatever the matrix
(``|L| D |Lᵀ|`` is bounded by the diagonal of M), so the shift s is ``tol`` plus that rounding
bound (the factor's fill, from CasADi's symbolic LDLᵀ, times the unit round-off times the largest
diagonal entry): the proof is of ``λ_min(Zᵀ H Z) > tol``, the claim of the KKT inertia
(:mod:`kickocp.structured_certificate`). A failed test decides nothing (ρ too small, or no
minimum): that inertia, then the dense method, decide instead.

The rows of A are scaled to unit length (the same tangent space, a better conditioned A) and ρ
is each of ``PENALTIES`` in turn times ``|H| / |A|²`` (row-sum bounds of their norms): large
against the curvature, small enough that the rounding bound stays near tol.

LICQ: the active rows' Gram matrix ``A_I A_Iᵀ`` without the border columns (t1, in every row:
they would make it dense) factored at a shift of ``LICQ_TOL`` times its largest diagonal entry,
also with no negative and no zero pivot, proves the smallest singular value of A above
``sqrt(LICQ_TOL)`` of the largest (A's own Gram matrix adds the border's ``A_B A_Bᵀ ⪰ 0``):
full row rank with a margin, as the inertia's nonsingular K proves. Where it has negative
pivots, the rows are dependent (LICQ fails) and the proof by M stands: those pivots count them
(:meth:`AugmentedCertifier.prove`), and the projection below is by the Gram matrix shifted by
``PROJECTION_SHIFT``, applied ``PROJECTION_PASSES`` times. The same Gram matrix, with
the border columns back by the Woodbury formula, projects onto the tangent space ``{A d = 0}``
exactly: the smallest eigenvalue is the Rayleigh-Ritz value of H on P times a block Krylov
space of M⁻¹ (P that projection), an upper bound (the Ritz vectors are in the tangent space),
converging to it first (shift-invert: on the tangent space M⁻¹ is ``Z (Zᵀ H Z - s I)⁻¹ Zᵀ`` up
to O(1/ρ), and it damps the other directions by about 1/ρ).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

PENALTIES = (1e4, 1e5)  # ρ |A|² / |H|, tried in turn (the threshold grows with N: 1e5 from about N = 480)
LICQ_TOL = 1e-12  # A A_Iᵀ above this x its largest diagonal entry: singular values of A above 1e-6 of the largest
KRYLOV_BLOCK = 4  # start vectors of the block Krylov space
KRYLOV_STEPS = 3  # solves (each with KRYLOV_BLOCK right-hand sides)
PROJECTION_SHIFT = 1e-14  # with dependent rows: A Aᵀ + this x its largest diagonal entry, far below LICQ_TOL
PROJECTION_PASSES = 3  # ... applied this many times: a row direction counted independent keeps < 1e-6 of itself
EPS = np.finfo(float).eps


def hashed(rows: int, cols: int) -> np.ndarray:
    """Uniform pseudo-random numbers in [-1/2, 1/2) from an integer hash of the positions
    (deterministic; numpy.random would be imported for them: 10 ms in a process's first certificate)."""
    x = (np.arange(rows, dtype=np.uint64)[:, None] * np.uint64(cols) + np.arange(cols, dtype=np.uint64)[None, :]
         + np.uint64(1))
    mask, k = np.uint64(0xFFFFFFFF), np.uint64(0x45D9F3B)
    for _ in range(2):
        x = (((x >> np.uint64(16)) ^ x) * k) & mask
    x = (x >> np.uint64(16)) ^ x
    return x.astype(float) / 2.0**32 - 0.5


def orthonormal(block: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the columns' span, without the directions of (numerically) zero
    length (a QR's |R_jj| below 1e-10 of the largest)."""
    Q, R = np.linalg.qr(block)
    diagonal = np.abs(np.diag(R))
    return Q[:, diagonal > 1e-10 * max(float(diagonal.max(initial=0.0)), 1e-300)]


def triplet(sparsity: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """The pattern's (rows, columns), as ``get_triplet`` gives them: from its column pointers and
    one list of row indices (``get_triplet``'s two Python lists took twice the conversion time)."""
    colind = np.asarray(sparsity.colind(), np.int64)
    rows = np.fromiter(sparsity.row(), np.int64, sparsity.nnz())
    return rows, np.repeat(np.arange(sparsity.size2(), dtype=np.int64), np.diff(colind))


def _fill_bound(sparsity: ca.Sparsity) -> float:
    """A bound on |E|₂ / max diag(M) for the LDLᵀ's backward error E (positive pivots: |E| ≤
    γ_k |L| D |Lᵀ|, entries at most γ_k sqrt(m_ii m_jj) on the pattern P of L + Lᵀ): γ_k times
    |P|₂ ≤ (the largest row count without the dense rows) + |dense rows' part|_F, k the longest
    inner product (row count of L); the dense rows' own diagonal (longer products) adds γ_n."""
    n = sparsity.size1()
    upper, _ = sparsity.ldl(True)
    rows, cols = triplet(upper)
    rows, cols = np.r_[rows, cols, np.arange(n)], np.r_[cols, rows, np.arange(n)]
    count = np.bincount(rows, minlength=n)
    dense = count > max(64.0, 8.0 * float(np.median(count)))
    in_dense = dense[rows] | dense[cols]
    inner = int(np.max(np.bincount(rows[~in_dense], minlength=n), initial=0))
    k = int(np.max(count[~dense], initial=1)) + 1
    gamma = lambda m: m * EPS / (1 - m * EPS)  # noqa: E731
    return gamma(k) * (inner + float(np.sqrt(in_dense.sum()))) + (gamma(n) if dense.any() else 0.0)


class AugmentedCertifier:
    """The symbolic part for one NLP's Jacobian and Hessian sparsities: one CasADi function from
    their values and the active set to M, the Gram matrices and the Rayleigh-Ritz matrices of the
    block Krylov space (all in CasADi's virtual machine: numpy arrays never cross into it), and
    the LDLᵀ solvers' orderings."""

    def __init__(self, jac_sparsity: ca.Sparsity, hess_sparsity: ca.Sparsity, border: np.ndarray):
        n, ng = jac_sparsity.size2(), jac_sparsity.size1()
        self.n, self.ng = n, ng
        J, H = ca.MX.sym("J", jac_sparsity), ca.MX.sym("H", hess_sparsity)
        free, coupled = ca.MX.sym("free", n), ca.MX.sym("coupled", ng)
        tol, penalty = ca.MX.sym("tol"), ca.MX.sym("penalty")
        inner, outer = np.flatnonzero(~border).tolist(), np.flatnonzero(border).tolist()
        Jm = ca.mtimes(ca.mtimes(ca.diag(coupled), J), ca.diag(free))
        # rows scaled to unit length: the same tangent space, a better conditioned A (the
        # collocation rows' scale follows h and the dynamics'), so a smaller ρ suffices
        length = ca.sqrt(ca.sum2(Jm * Jm))
        Jm = ca.mtimes(ca.diag(ca.if_else(length > 0, 1 / ca.fmax(length, 1e-300), 0)), Jm)
        Hf = H + ca.triu(H, False).T
        Hm = ca.mtimes(ca.mtimes(ca.diag(free), Hf), ca.diag(free))
        h_scale = ca.fmax(ca.mmax(ca.sum2(ca.fabs(Hm))), 1e-300)
        a_scale = ca.mmax(ca.sum2(ca.fabs(Jm))) * ca.mmax(ca.sum1(ca.fabs(Jm)))
        rho = ca.if_else(a_scale > 0, penalty * h_scale / ca.fmax(a_scale, 1e-300), 0)
        M0 = Hm + rho * ca.mtimes(Jm.T, Jm)
        Ji = Jm[:, inner]
        G0 = ca.mtimes(Ji, Ji.T)
        g_scale = ca.fmax(ca.mmax(ca.diag(G0)), 1e-300)
        msp = (M0 + ca.diag(free)).sparsity()
        # the shift: tol, the LDLᵀ's rounding bound and that of forming M (2 ε its row sums)
        shift = tol + _fill_bound(msp) * ca.mmax(ca.diag(M0)) + 4 * EPS * h_scale * (1 + penalty)
        M = M0 + ca.diag((1 - free) - shift * free)
        G = G0 + ca.diag(1 - coupled)
        G_licq = G - LICQ_TOL * g_scale * ca.diag(coupled)
        self._values = ca.Function("augmented_kkt", [J, H, free, coupled, tol, penalty], [M, G, G_licq, Jm, Hm],
                                   ["J", "H", "free", "coupled", "tol", "penalty"], ["M", "G", "G_licq", "Jm", "Hm"])
        self._m_solver = ca.Linsol("augmented_hessian", "ldl", msp)
        self._g_solver = ca.Linsol("row_gram", "ldl", G_licq.sparsity())
        self._sparsities = M.sparsity(), G.sparsity(), Jm.sparsity(), Hm.sparsity()
        self._outer = outer
        # The Krylov space, evaluated only once M and G_licq passed (a singular G would make
        # CasADi's LDLᵀ warn on stderr); with dependent rows, from a shifted G and projected
        # PROJECTION_PASSES times (built on the first such point, once per solver)
        self._krylov = self._krylov_function(1)
        self._krylov_dependent = None
        # No evaluation at set-up (it had one at identity matrices, for the work memory and the
        # orderings): measured, a first certificate without it is no slower than the next, and
        # build + first certificate 33.0 -> 28.9 ms CPU (planar N = 60, interleaved A/B, loaded)

    def _krylov_function(self, passes: int) -> ca.Function:
        """From M, G, Jm, Hm and the free mask to the Gram and Rayleigh-Ritz matrices of the
        block Krylov space of M⁻¹, projected ``passes`` times onto the tangent space."""
        msp, gsp, jmsp, hmsp = self._sparsities
        n, outer = self.n, self._outer
        Mk, Gk = ca.MX.sym("M", msp), ca.MX.sym("G", gsp)
        Jk, Hk, fk = ca.MX.sym("Jm", jmsp), ca.MX.sym("Hm", hmsp), ca.MX.sym("free", n)
        Jb = ca.densify(Jk[:, outer])
        nb = len(outer)
        woodbury = {}

        def project(V):
            """``V - Aᵀ (A Aᵀ)⁻¹ A V`` on the free variables."""
            V = V * ca.repmat(fk, 1, V.size2())
            rhs = ca.mtimes(Jk, V)
            if nb and not woodbury:
                # Woodbury: (G + Jb Jbᵀ)⁻¹ = G⁻¹ - W C⁻¹ Wᵀ, W = G⁻¹ Jb, C = I + Jbᵀ W; W solved
                # with the first projection's right-hand sides (an MX solve factors G each time)
                both = self._g_solver.solve(Gk, ca.horzcat(Jb, rhs))
                woodbury["W"], z = both[:, :nb], both[:, nb:]
                woodbury["C"] = ca.DM.eye(nb) + ca.mtimes(Jb.T, woodbury["W"])
            else:
                z = self._g_solver.solve(Gk, rhs)
            if nb:
                W, C = woodbury["W"], woodbury["C"]
                z = z - ca.mtimes(W, ca.solve(C, ca.mtimes(Jb.T, z)))
            return V - ca.mtimes(Jk.T, z)

        def normalised(V):
            # the column norms spread over the rows by an outer product with ones (exact: 1 x v),
            # not repmat: an MX repmat down the rows is a vertcat of n nodes (a third of the
            # function's build and its instructions)
            norms = ca.fmax(ca.sqrt(ca.sum1(V * V)), 1e-300)
            return V / ca.mtimes(ca.DM.ones(V.size1(), 1), norms)

        # M⁻¹ damps the directions out of the tangent space by about 1/ρ already: the space is
        # built by M⁻¹ alone and projected once, exactly
        block = ca.DM(hashed(n, KRYLOV_BLOCK)) * ca.repmat(fk, 1, KRYLOV_BLOCK)
        spaces = []
        for _ in range(KRYLOV_STEPS):
            block = normalised(self._m_solver.solve(Mk, block))
            spaces.append(block)
        S = ca.horzcat(*spaces)
        for _ in range(passes):
            S = project(S)
        return ca.Function("augmented_krylov", [Mk, Gk, Jk, Hk, fk],
                           [ca.mtimes(S.T, S), ca.mtimes(S.T, ca.mtimes(Hk, S))],
                           ["M", "G", "Jm", "Hm", "free"], ["gram", "ritz"])

    def smallest(self, J: ca.DM, H: ca.DM, free: np.ndarray, coupled: np.ndarray, tol: float) -> float | None:
        """The smallest Ritz value where :meth:`prove` proves the minimum, else None."""
        proof = self.prove(J, H, free, coupled, tol)
        return None if proof is None else proof[0]

    def prove(self, J: ca.DM, H: ca.DM, free: np.ndarray, coupled: np.ndarray, tol: float) -> tuple[float, int] | None:
        """``(smallest Ritz value, dependent rows)`` where M is positive definite at the shift;
        None where this test decides nothing.

        The proof (Finsler's lemma) needs no rank of A. The dependent rows: the eigenvalues of
        the unit rows' Gram matrix below ``LICQ_TOL`` of its largest (singular values of A
        below ``sqrt(LICQ_TOL)``), counted as the negative pivots of the same LDLᵀ of ``G_licq``
        that proves LICQ where there are none, corrected for the border columns by the
        Haynsworth inertia of ``[[G_licq, J_B], [J_Bᵀ, -I]]``: the full Gram matrix's count is
        that of ``G_licq`` less the eigenvalues of ``J_Bᵀ G_licq⁻¹ J_B`` below -1."""
        # the masks converted to CasADi once (0.1 µs an entry), for every call below
        free_dm, coupled_dm = ca.DM(free.astype(float)), ca.DM(coupled.astype(float))
        dependent = shifted = 0
        for penalty in PENALTIES:
            M, G, G_licq, Jm, Hm = self._values(J, H, free_dm, coupled_dm, tol, penalty)
            if penalty == PENALTIES[0]:
                self._g_solver.nfact(G_licq)
                if self._g_solver.rank(G_licq) != self.ng:
                    return None  # a pivot exactly zero: nothing counts the rows
                dependent = shifted = int(self._g_solver.neig(G_licq))
                if dependent and self._outer:
                    Jb = ca.densify(Jm[:, self._outer])
                    C = np.asarray(ca.mtimes(Jb.T, self._g_solver.solve(G_licq, Jb)))
                    dependent -= int(np.sum(np.linalg.eigvalsh((C + C.T) / 2) < -1.0))
            self._m_solver.nfact(M)
            if self._m_solver.neig(M) == 0 and self._m_solver.rank(M) == self.n:
                break
        else:
            return None
        krylov = self._krylov
        if shifted:  # (A Aᵀ + ε I)⁻¹ projects the rows' directions out by ε/(s² + ε) a pass
            diagonal = np.asarray(ca.diag(G)).ravel()
            G = G + ca.diag(PROJECTION_SHIFT * float(np.max(diagonal[coupled], initial=1.0)) * coupled.astype(float))
            if self._krylov_dependent is None:
                self._krylov_dependent = self._krylov_function(PROJECTION_PASSES)
            krylov = self._krylov_dependent
        gram, ritz = (np.asarray(v) for v in krylov(M, G, Jm, Hm, free_dm))
        if not (np.all(np.isfinite(gram)) and np.all(np.isfinite(ritz))):
            return None
        # Rayleigh-Ritz on the span, from its Gram matrix: the directions of singular value above
        # 1e-6 of the largest (the columns are normalised, not orthogonal)
        beta, U = np.linalg.eigh((gram + gram.T) / 2)
        keep = beta > 1e-12 * max(float(beta.max(initial=0.0)), 1e-300)
        if not keep.any():
            return None
        T = U[:, keep] / np.sqrt(beta[keep])
        return float(np.linalg.eigvalsh(T.T @ ((ritz + ritz.T) / 2) @ T)[0]), max(dependent, 0)
