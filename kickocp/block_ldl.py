"""Inertia and solves of a sparse symmetric (indefinite) matrix by block elimination in level order.

A KKT matrix of an optimal-control NLP is a chain of stages: each stage's variables and rows
couple only to the next stage's, apart from a few global columns (the free final time) that
couple to all of them. Ordered by the levels of a breadth-first search of its graph (the
Cuthill-McKee level structure: edges join a level only to itself and its neighbours), with the
global columns moved to a border at the end, the matrix is block tridiagonal plus a border:

    [D_0  C_0              E_0]
    [C_0ᵀ D_1  C_1         E_1]
    [     ...  ...   ...   ...]
    [E_0ᵀ E_1ᵀ ...         B  ]

:class:`LevelStructure` finds that ordering once from the sparsity (the symbolic part), and
:meth:`LevelStructure.factor` eliminates the blocks in order (the numeric part). Each front (a
block, plus the directions delayed from the one before) is diagonalised by ``eigh``, an
orthogonal congruence (Sylvester's law: inertia unchanged); its eigen-directions with an
eigenvalue of safe size are pivots, eliminated into the next front and the border by their
Schur complement; directions whose eigenvalue is tiny against the front's norm are not pivoted
on but delayed into the next front, where coupling to the next block may make them safe. So a
singular stage block (a saddle-point block always has some) is harmless; only what is still
tiny in the last front (with the border) makes the matrix numerically singular. The inertia is
the count of the pivots' signs. The cost is linear in the number of blocks, cubic in their size.

Numpy only (``eigh`` and matrix products on small blocks); no sparse symmetric-indefinite
factorisation with inertia is available here (CasADi's "ldl" does not pivot, MUMPS' inertia is
not exposed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DELAY_TOL = 1e-9  # an eigen-direction of a front with |eigenvalue| below this x the front's norm is delayed
PIVOT_THRESHOLD = 1e-2  # ... and one whose |eigenvalue| is below this x its largest coupling to the rest


def _csr(n: int, rows, cols):
    """Adjacency lists (indptr, indices) of the symmetric graph with edges (rows, cols), no loops."""
    rows, cols = np.asarray(rows, int), np.asarray(cols, int)
    off = rows != cols
    r, c = np.r_[rows[off], cols[off]], np.r_[cols[off], rows[off]]
    key = np.unique(r * n + c)
    r, c = np.divmod(key, n)
    indptr = np.zeros(n + 1, int)
    np.add.at(indptr, r + 1, 1)
    return np.cumsum(indptr), c


def _bfs_levels(indptr, indices, start: int, allowed: np.ndarray) -> list[np.ndarray]:
    """Breadth-first levels from ``start`` over the ``allowed`` nodes."""
    seen = ~allowed.copy()
    seen[start] = True
    levels, frontier = [], np.array([start])
    while frontier.size:
        levels.append(frontier)
        counts = indptr[frontier + 1] - indptr[frontier]
        base = np.repeat(indptr[frontier] - np.cumsum(counts) + counts, counts)
        neighbours = indices[base + np.arange(counts.sum())]
        neighbours = np.unique(neighbours[~seen[neighbours]])
        seen[neighbours] = True
        frontier = neighbours
    return levels


def level_order(n: int, rows, cols, border: np.ndarray) -> list[np.ndarray]:
    """Cuthill-McKee levels of the graph without the ``border`` nodes, every component in turn,
    each from a pseudo-peripheral node (the far end of a search from a node of least degree)."""
    indptr, indices = _csr(n, rows, cols)
    degree = np.diff(indptr)
    remaining = ~border.copy()
    levels: list[np.ndarray] = []
    while remaining.any():
        candidates = np.flatnonzero(remaining)
        start = int(candidates[np.argmin(degree[candidates])])
        far = _bfs_levels(indptr, indices, start, remaining)[-1]
        start = int(far[np.argmin(degree[far])])
        component = _bfs_levels(indptr, indices, start, remaining)
        for level in component:
            remaining[level] = False
        levels.extend(component)
    return levels


@dataclass
class Inertia:
    positive: int
    negative: int
    zero: int  # directions still tiny in the last front: the matrix is numerically singular


class LevelStructure:
    """The block ordering of one sparsity pattern (n nodes, entries at (rows, cols), either
    triangle or both) and the index maps that assemble its blocks from the entries' values.

    ``border``: nodes to order last (dense coupling); ``min_block``: consecutive levels are
    merged into blocks of at least this many nodes (fewer, larger fronts: less Python per node).
    """

    def __init__(self, n: int, rows, cols, border=None, min_block: int = 48):
        rows, cols = np.asarray(rows, int), np.asarray(cols, int)
        border = np.zeros(n, bool) if border is None else np.asarray(border, bool)
        blocks, current = [], []
        for level in level_order(n, rows, cols, border):
            current.append(level)
            if sum(map(len, current)) >= min_block:
                blocks.append(np.concatenate(current))
                current = []
        if current:
            blocks.append(np.concatenate(current))
        self.n = n
        self.blocks = blocks
        self.border = np.flatnonzero(border)
        self.block_of = np.full(n, len(blocks), int)  # the border is "block" len(blocks)
        self.local = np.zeros(n, int)
        for k, nodes in enumerate(blocks):
            self.block_of[nodes] = k
            self.local[nodes] = np.arange(len(nodes))
        self.local[self.border] = np.arange(len(self.border))
        sizes = np.array([len(b) for b in blocks] + [len(self.border)])
        self.sizes = sizes
        nb = len(self.border)
        # Flat storage: D_k (s_k x s_k), C_k (s_k x s_{k+1}), E_k (s_k x nb), then B (nb x nb).
        s, s_next = sizes[:-1], np.r_[sizes[1:-1], 0]
        self._d_off = np.r_[0, np.cumsum(s * s)]
        self._c_off = self._d_off[-1] + np.r_[0, np.cumsum(s * s_next)]
        self._e_off = self._c_off[-1] + np.r_[0, np.cumsum(s * nb)]
        self._b_off = self._e_off[-1]
        self.storage = int(self._b_off + nb * nb)
        # entries: both orientations, kept where they land in stored blocks
        r, c = np.r_[rows, cols[rows != cols]], np.r_[cols, rows[rows != cols]]
        self._source = np.r_[np.arange(len(rows)), np.flatnonzero(rows != cols)]
        slot, keep = self._slots(r, c)
        self._slot, self._source = slot[keep], self._source[keep]
        self.diagonal_slot = self._slots(np.arange(n), np.arange(n))[0]

    def _slots(self, r, c):
        """Flat storage position of entries (r, c), and whether that orientation is stored."""
        br, bc = self.block_of[r], self.block_of[c]
        lr, lc = self.local[r], self.local[c]
        nblocks, nb = len(self.blocks), len(self.border)
        s = self.sizes
        slot = np.zeros(len(r), int)
        keep = np.zeros(len(r), bool)
        same = (br == bc) & (br < nblocks)
        slot[same] = self._d_off[br[same]] + lr[same] * s[br[same]] + lc[same]
        nxt = (bc == br + 1) & (bc < nblocks)
        slot[nxt] = self._c_off[br[nxt]] + lr[nxt] * s[bc[nxt]] + lc[nxt]
        bord = (br < nblocks) & (bc == nblocks)
        slot[bord] = self._e_off[br[bord]] + lr[bord] * nb + lc[bord]
        bb = (br == nblocks) & (bc == nblocks)
        slot[bb] = self._b_off + lr[bb] * nb + lc[bb]
        keep = same | nxt | bord | bb
        far = (br < nblocks) & (bc < nblocks) & (np.abs(br - bc) > 1)
        if far.any():
            raise ValueError("the level structure is not block tridiagonal")  # cannot happen for BFS levels
        return slot, keep

    def assemble(self, values, diagonal=None) -> np.ndarray:
        """Flat block storage of the matrix with these entry values (in the order of the
        ``rows, cols`` given at construction; duplicates summed) plus ``diagonal`` (per node)."""
        flat = np.bincount(self._slot, weights=np.asarray(values, float)[self._source], minlength=self.storage).astype(float)
        if diagonal is not None:
            flat[self.diagonal_slot] += diagonal
        return flat

    def factor_entries(self, values, diagonal=None) -> "BlockFactors":
        """:meth:`factor` of the matrix with these entry values plus ``diagonal``."""
        return self.factor(self.assemble(values, diagonal))

    def _views(self, flat):
        s, nb = self.sizes, len(self.border)
        D = [flat[self._d_off[k]:self._d_off[k + 1]].reshape(s[k], s[k]) for k in range(len(self.blocks))]
        C = [flat[self._c_off[k]:self._c_off[k + 1]].reshape(s[k], s[k + 1] if k + 1 < len(self.blocks) else 0)
             for k in range(len(self.blocks))]
        E = [flat[self._e_off[k]:self._e_off[k + 1]].reshape(s[k], nb) for k in range(len(self.blocks))]
        return D, C, E, flat[self._b_off:].reshape(nb, nb)

    def factor(self, flat, isolated=None) -> "BlockFactors":
        """Eliminate the blocks of the assembled matrix ``flat``. ``isolated`` nodes (a mask)
        are left out: the caller has eliminated them (their rows and columns must be zero
        here); the inertia and the solves are those of the rest."""
        flat = np.array(flat, float)
        # Tiny is judged against the front and against the whole matrix: a front whose entries
        # all cancelled to rounding level is not a pivot of its own size.
        global_scale = float(np.max(np.abs(flat), initial=0.0))
        D, C, E, B = self._views(flat)
        nodes = self.blocks
        if isolated is not None and np.any(isolated):
            keep = [np.flatnonzero(~isolated[b]) for b in self.blocks]
            nodes = [b[k] for b, k in zip(self.blocks, keep)]
            D = [d[np.ix_(k, k)] for d, k in zip(D, keep)]
            C = [c[np.ix_(k, keep[i + 1])] if i + 1 < len(keep) else c[k] for i, (c, k) in enumerate(zip(C, keep))]
            E = [e[k] for e, k in zip(E, keep)]
        fronts = []
        positive = negative = 0
        pivot_scale = 0.0
        lam_b, cb, eb = np.zeros(0), None, np.zeros((0, len(self.border)))
        for k in range(len(self.blocks)):
            nbad = lam_b.size
            if nbad:
                F = np.block([[np.diag(lam_b), cb], [cb.T, D[k]]])
                Ef = np.vstack([eb, E[k]])
                Cf = np.vstack([np.zeros((nbad, C[k].shape[1])), C[k]])
            else:
                F, Ef, Cf = D[k], E[k], C[k]
            lam, Q = np.linalg.eigh((F + F.T) / 2)
            norm = float(np.abs(lam).max(initial=0.0))
            pivot_scale = max(pivot_scale, norm)
            Cp, Ep = Q.T @ Cf, Q.T @ Ef
            # threshold pivoting: a pivot is taken when it is not small against its coupling to
            # what is left (bounded growth of the Schur complement), else delayed
            coupling = np.abs(np.hstack([Cp, Ep])).max(axis=1, initial=0.0)
            good = (np.abs(lam) > DELAY_TOL * max(norm, global_scale, 1e-300)) & (np.abs(lam) >= PIVOT_THRESHOLD * coupling)
            positive += int(np.sum(lam[good] > 0))
            negative += int(np.sum(lam[good] < 0))
            lg = lam[good]
            Cg, Eg = Cp[good], Ep[good]
            Cs, Es = Cg / lg[:, None], Eg / lg[:, None]
            if k + 1 < len(self.blocks):
                D[k + 1] -= Cg.T @ Cs
                E[k + 1] -= Cg.T @ Es
            B -= Eg.T @ Es
            fronts.append((nbad, Q, good, lg, Cg, Eg))
            lam_b, cb, eb = lam[~good], Cp[~good], Ep[~good]
        nbad = lam_b.size
        last = np.block([[np.diag(lam_b), eb], [eb.T, B]]) if nbad else B
        lam, Q = np.linalg.eigh((last + last.T) / 2) if last.size else (np.zeros(0), np.zeros((0, 0)))
        scale = max(pivot_scale, float(np.abs(lam).max(initial=0.0)), global_scale, 1e-300)
        tiny = np.abs(lam) <= DELAY_TOL * scale
        inertia = Inertia(positive + int(np.sum(lam[~tiny] > 0)), negative + int(np.sum(lam[~tiny] < 0)), int(tiny.sum()))
        return BlockFactors(self, fronts, nbad, lam, Q, inertia, nodes, tiny)


@dataclass
class BlockFactors:
    structure: LevelStructure
    fronts: list
    last_delayed: int
    last_eigenvalues: np.ndarray
    last_vectors: np.ndarray
    inertia: Inertia
    nodes: list  # each block's nodes that were eliminated here (not isolated)
    tiny: np.ndarray | None = None  # the last front's directions counted as zero (inertia.zero of them)
    _ops: list | None = None

    def _operators(self):
        """Per front, the matrices of its forward and backward solve steps (built on the first solve)."""
        if self._ops is None:
            ops = []
            for nbad, Q, good, lg, Cg, Eg in self.fronts:
                Qg, Qb = Q[:, good], Q[:, ~good]
                scaled = Qg / lg
                ops.append((nbad, np.ascontiguousarray(scaled.T), np.ascontiguousarray(Qb.T), np.ascontiguousarray(Cg.T),
                            np.ascontiguousarray(Eg.T), Qg, scaled @ Cg, scaled @ Eg, Qb))
            self._ops = ops
        return self._ops

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``K⁻¹ rhs`` (rhs: n or n x k, in node order); K must be nonsingular (inertia.zero == 0)."""
        st = self.structure
        r = np.array(rhs, float)
        vector = r.ndim == 1
        r = r.reshape(st.n, -1)
        rB = r[st.border].copy()
        work = [r[nodes] for nodes in self.nodes]
        carried = np.zeros((0, r.shape[1]))
        ops = self._operators()
        ys = []
        for k, (nbad, W, QbT, CgT, EgT, _, _, _, _) in enumerate(ops):
            rf = np.vstack([carried, work[k]]) if nbad else work[k]
            y = W @ rf
            if k + 1 < len(work):
                work[k + 1] = work[k + 1] - CgT @ y
            rB -= EgT @ y
            ys.append(y)
            carried = QbT @ rf
        lam, Q = self.last_eigenvalues, self.last_vectors
        tail = np.vstack([carried, rB])
        xl = Q @ ((Q.T @ tail) / lam[:, None]) if lam.size else tail
        out = self._backward(xl, ys)
        return out.ravel() if vector else out

    def _backward(self, xl: np.ndarray, ys: list | None) -> np.ndarray:
        """The back substitution from the last front's solution ``xl`` (delayed directions, then
        the border), with the forward solves' ``ys`` (None: a zero right-hand side)."""
        st = self.structure
        ops = self._operators()
        xB = xl[self.last_delayed:]
        x_delayed = xl[:self.last_delayed]
        out = np.zeros((st.n, xl.shape[1]))
        out[st.border] = xB
        x_next = None
        for k in range(len(ops) - 1, -1, -1):
            nbad, _, _, _, _, Qg, MC, ME, Qb = ops[k]
            xf = -ME @ xB if ys is None else Qg @ ys[k] - ME @ xB
            if x_next is not None:
                xf -= MC @ x_next
            if Qb.shape[1]:
                xf += Qb @ x_delayed
            out[self.nodes[k]] = xf[nbad:]
            x_next, x_delayed = xf[nbad:], xf[:nbad]
        return out

    def null_vectors(self) -> np.ndarray:
        """The last front's directions counted as zero carried back through the elimination
        (n x inertia.zero, node order): ``K v`` is of the size of their eigenvalues, so they span
        K's numerical null space (a direction delayed to the last front is one the fronts could
        not pivot on, whatever its block)."""
        if self.tiny is None or not self.tiny.any():
            return np.zeros((self.structure.n, 0))
        return self._backward(self.last_vectors[:, self.tiny], None)


class GroupedStructure:
    """Pivot groups eliminated first, all in one batch, then the rest by a :class:`LevelStructure`.

    ``groups`` (G x q node ids): sets of nodes coupled only among themselves and to a few
    neighbours, e.g. one collocation interval's states and the rows that determine them. Each
    group's block is pivoted on as a whole when it is safely nonsingular (batched ``eigvalsh``
    and inverse, no Python per group); its Schur complement fills in among its neighbours, a
    clique in the pattern of the rest, known from the sparsity alone. A group that is not safe
    at these values (a variable of it fixed by a bound makes it singular) stays in the rest,
    whose fronts then pivot on it as on any node. Same inertia, smaller fronts.
    """

    def __init__(self, n: int, rows, cols, groups: np.ndarray, border=None, min_block: int = 48):
        rows, cols = np.asarray(rows, int), np.asarray(cols, int)
        groups = np.asarray(groups, int)
        G, q = groups.shape
        group_of = np.full(n + 1, -1)
        group_of[groups] = np.arange(G)[:, None]
        indptr, indices = _csr(n, rows, cols)
        neighbours = []
        for members in groups:
            adjacent = np.concatenate([indices[indptr[i]:indptr[i + 1]] for i in members])
            neighbours.append(np.unique(adjacent[group_of[adjacent] < 0]))
        w = max((len(a) for a in neighbours), default=0)
        self.neighbours = np.full((G, w), n)  # n: a dummy neighbour (padding)
        for g, a in enumerate(neighbours):
            self.neighbours[g, :len(a)] = a
        # fill: every pair of a group's real neighbours (upper triangle in neighbour order)
        gi, pi, qi = np.nonzero(np.triu(np.ones((w, w), bool))[None] & (self.neighbours[:, :, None] < n)
                                & (self.neighbours[:, None, :] < n))
        self._fill = (gi, pi, qi)
        self.rest = LevelStructure(n, np.r_[rows, self.neighbours[gi, pi]], np.r_[cols, self.neighbours[gi, qi]],
                                   border, min_block)
        self.n, self.groups, self.q, self.w = n, groups, q, w
        # the original entries' places in the groups' blocks (P: G x q x q) and couplings (B: G x w x q)
        local = np.zeros(n + 1, int)
        local[groups] = np.arange(q)[None, :]
        r, c = np.r_[rows, cols[rows != cols]], np.r_[cols, rows[rows != cols]]
        source = np.r_[np.arange(len(rows)), np.flatnonzero(rows != cols)]
        gr, gc = group_of[r], group_of[c]
        if np.any((gr >= 0) & (gc >= 0) & (gr != gc)):
            raise ValueError("pivot groups must not be coupled to each other")
        inside = (gr >= 0) & (gr == gc)
        self._p = (source[inside], gr[inside] * q * q + local[r[inside]] * q + local[c[inside]])
        # B[g, p, j]: row neighbour p of group g, column group node j
        couple = (gc >= 0) & (gr < 0)
        g_, rr = gc[couple], r[couple]
        keys = (np.arange(G)[:, None] * (n + 1) + self.neighbours).ravel()  # sorted: each row is, and rows ascend
        slot = np.searchsorted(keys, g_ * (n + 1) + rr) - g_ * w
        self._b = (source[couple], g_ * w * q + slot * q + local[c[couple]])
        self._rows, self._cols = rows, cols

    def factor_entries(self, values, diagonal) -> "GroupedFactors":
        """Factor the matrix with these entry values (the order of construction) plus ``diagonal``."""
        values = np.asarray(values, float)
        diagonal = np.asarray(diagonal, float)
        G, q, w = len(self.groups), self.q, self.w
        P = np.bincount(self._p[1], values[self._p[0]], G * q * q).astype(float).reshape(G, q, q)
        P[:, np.arange(q), np.arange(q)] += diagonal[self.groups]
        Bm = np.bincount(self._b[1], values[self._b[0]], G * w * q).astype(float).reshape(G, w, q)
        global_scale = max(float(np.max(np.abs(values), initial=0.0)), float(np.max(np.abs(diagonal), initial=0.0)))
        lam = np.linalg.eigvalsh(P)
        smallest, norm = np.min(np.abs(lam), axis=1), np.max(np.abs(lam), axis=1)
        coupling = np.max(np.abs(Bm), axis=(1, 2), initial=0.0)
        safe = (smallest > DELAY_TOL * np.maximum(norm, max(global_scale, 1e-300))) & (smallest >= PIVOT_THRESHOLD * coupling)
        Pinv = np.linalg.inv(P[safe])
        X = Pinv @ np.swapaxes(Bm[safe], 1, 2)  # P⁻¹ Bᵀ: q x w per group
        fill = np.zeros((G, w, w))
        fill[safe] = -Bm[safe] @ X
        rest_values = np.where(self._touches_group_of(safe), 0.0, values)
        gi, pi, qi = self._fill
        isolated = np.zeros(self.n, bool)
        isolated[self.groups[safe].ravel()] = True
        rest_diagonal = np.where(isolated, 0.0, diagonal)
        flat = self.rest.assemble(np.r_[rest_values, fill[gi, pi, qi]], rest_diagonal)
        factors = self.rest.factor(flat, isolated)
        inertia = factors.inertia
        inertia = Inertia(inertia.positive + int(np.sum(lam[safe] > 0)), inertia.negative + int(np.sum(lam[safe] < 0)),
                          inertia.zero)
        return GroupedFactors(self, safe, Pinv, Bm[safe], factors, inertia)

    def _touches_group_of(self, safe):
        """Per original entry: does it touch a group eliminated here (so it is not the rest's)?"""
        eliminated = np.zeros(self.n + 1, bool)
        eliminated[self.groups[safe].ravel()] = True
        return eliminated[self._rows] | eliminated[self._cols]


@dataclass
class GroupedFactors:
    structure: GroupedStructure
    safe: np.ndarray
    Pinv: np.ndarray
    B: np.ndarray
    rest: BlockFactors
    inertia: Inertia

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``K⁻¹ rhs``: the groups' part forward, the rest's solve, the groups' part back."""
        st = self.structure
        r = np.array(rhs, float)
        vector = r.ndim == 1
        r = r.reshape(st.n, -1)
        k = r.shape[1]
        members = st.groups[self.safe]  # G' x q
        near = st.neighbours[self.safe]  # G' x w (n: padding)
        y = self.Pinv @ r[members]  # G' x q x k
        reduced = np.vstack([r, np.zeros((1, k))])
        np.add.at(reduced, near.ravel(), -(self.B @ y).reshape(-1, k))
        reduced = reduced[:st.n]
        reduced[members.ravel()] = 0.0
        z = self.rest.solve(reduced)
        padded = np.vstack([z, np.zeros((1, k))])
        z[members.ravel()] = (y - self.Pinv @ (np.swapaxes(self.B, 1, 2) @ padded[near])).reshape(-1, k)
        return z.ravel() if vector else z

    def null_vectors(self) -> np.ndarray:
        """:meth:`BlockFactors.null_vectors` of the whole matrix: the rest's, then the groups'
        parts from them (a zero right-hand side there)."""
        st = self.structure
        z = self.rest.null_vectors()
        k = z.shape[1]
        if k and self.safe.any():
            padded = np.vstack([z, np.zeros((1, k))])
            members, near = st.groups[self.safe], st.neighbours[self.safe]
            z[members.ravel()] = -(self.Pinv @ (np.swapaxes(self.B, 1, 2) @ padded[near])).reshape(-1, k)
        return z
