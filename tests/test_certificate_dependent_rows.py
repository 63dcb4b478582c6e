"""The structured certificate where active rows are linearly dependent (LICQ fails): against the
dense method and scipy's null space, on small NLPs with known dependencies and on a kick.

The tangent space is the null space of the active rows whatever their rank; the structured
certificate must prove a strict minimum there in O(N) (the augmented Hessian, Finsler's lemma,
needs no rank; the KKT inertia after the dependent rows are decoupled), say ``licq: false`` with
the number of dependent rows, and leave saddles to the dense method, counting their negative
directions as the dense method does."""

from __future__ import annotations

import numpy as np
import pytest

from kickocp.nlp import NLP
from kickocp.second_order import LagrangianDerivatives, certificate, dynamics_split
from kickocp.structured_certificate import StructuredCertifier

N_VAR = 7


def _dependent_nlp(dependency: str, curvature: float):
    """min ½ Σ w_i v_i² + ½ v1 v6 with w6 = ``curvature`` s.t. v0 + v1 = 0, v1 - v2 = 0,
    v4 + v5 = 0, v3 ≤ 1 (active at v3 = 1), and one more row that depends on them: the first
    row ``duplicated`` (times 2), the ``combination`` v0 + 2 v1 - v2 of the first two, or the
    row ``with a bound``, v3 + v4 + v5 = 1 (the bound plus the third row). Tangent space:
    (-1, 1, 1, 0, 0, 0, 0), (0, 0, 0, 0, 1, -1, 0) and e6."""
    nlp = NLP()
    v = nlp.variable("v", N_VAR, 1, upper=[np.inf, np.inf, np.inf, 1.0, np.inf, np.inf, np.inf])
    nlp.parameter("problem", [0.0])
    nlp.constrain("first", v[0] + v[1])
    nlp.constrain("second", v[1] - v[2])
    nlp.constrain("third", v[4] + v[5])
    extra = {"duplicated": 2 * (v[0] + v[1]), "combination": v[0] + 2 * v[1] - v[2],
             "with a bound": v[3] + v[4] + v[5] - 1.0}[dependency]
    nlp.constrain("dependent", extra)
    weights = [1.0, 2.0, 1.5, 1.0, 3.0, 1.0, curvature]
    nlp.minimize(sum(0.5 * w * v[i] ** 2 for i, w in enumerate(weights)) + 0.5 * v[1] * v[6])
    return nlp, weights


def _oracle(weights, curvature_coupling=0.5):
    """The reduced Hessian's eigenvalues from scipy's null space (independent of kickocp)."""
    from scipy.linalg import null_space

    H = np.diag(weights)
    H[1, 6] = H[6, 1] = curvature_coupling
    A = np.array([[1, 1, 0, 0, 0, 0, 0], [0, 1, -1, 0, 0, 0, 0], [0, 0, 0, 0, 1, 1, 0], [0, 0, 0, 1, 0, 0, 0]], float)
    Z = null_space(A)
    return np.linalg.eigvalsh(Z.T @ H @ Z)


CASES = [(dependency, curvature) for dependency in ("duplicated", "combination", "with a bound")
         for curvature in (2.0, -1.0)]


@pytest.mark.parametrize("dependency, curvature", CASES)
def test_dependent_rows_get_the_dense_verdict_count_and_smallest_eigenvalue(dependency, curvature):
    nlp, weights = _dependent_nlp(dependency, curvature)
    d = LagrangianDerivatives(nlp)
    point, lam_g, lam_x = np.array([0, 0, 0, 1.0, 0, 0, 0]), np.zeros(4), np.array([0, 0, 0, 2.0, 0, 0, 0])
    b = nlp.bounds()
    oracle = certificate(d, point, [0.0], lam_g, lam_x, b)
    exact = _oracle(weights)
    minimum = curvature > 0
    assert oracle.verdict == ("strict local minimum" if minimum else "saddle")
    assert oracle.tangent_dimension == 3 and not oracle.licq and oracle.dependent_rows == 1
    assert oracle.min_eigenvalue == pytest.approx(exact[0], rel=1e-9)
    structured = StructuredCertifier(d)
    cert = structured.certificate(point, [0.0], lam_g, lam_x, b, dense=lambda: certificate(d, point, [0.0], lam_g, lam_x, b))
    assert cert.verdict == oracle.verdict
    assert cert.negative_directions == oracle.negative_directions == (0 if minimum else 1)
    assert cert.tangent_dimension == 3 and not cert.licq and cert.dependent_rows == 1
    if minimum:  # decided in O(N): the one Cholesky, its Ritz value an upper bound near the eigenvalue
        assert cert.method == "structured" and cert.proof == "augmented Hessian"
        assert exact[0] * (1 - 1e-8) <= cert.min_eigenvalue < 3 * exact[0]
    else:
        assert cert.method == "dense"
    # the KKT inertia alone: K is singular; with the dependent row decoupled, it counts what the
    # dense method finds below +tol and below -tol
    kkt = structured.active_kkt(point, [0.0], lam_g, lam_x, b)
    factors, below = structured.factor(kkt, kkt.tol)
    assert factors.inertia.zero == 1 and below is None
    reduced = structured.without_dependent_rows(kkt, factors)
    assert reduced is not None
    kept, refactored = reduced
    assert kept.dependent == 1 and int(kept.free.sum() - kept.coupled.sum()) == 3
    assert structured._count(kept, refactored) == oracle.negative_directions
    assert structured.factor(kept, -kept.tol)[1] == oracle.negative_directions
    if minimum:
        smallest = structured._smallest(refactored, kept.hv, kept.free, 3)
        assert exact[0] * (1 - 1e-8) <= smallest < 3 * exact[0]


def test_the_kkt_inertia_decides_with_the_dependent_row_decoupled(monkeypatch):
    """Where the augmented Hessian decides nothing (here: made to), the KKT inertia proves the
    minimum once the dependent row is decoupled, and says so."""
    from kickocp import augmented_certificate

    monkeypatch.setattr(augmented_certificate.AugmentedCertifier, "prove", lambda self, *args: None)
    nlp, weights = _dependent_nlp("combination", 2.0)
    d = LagrangianDerivatives(nlp)
    point, lam_g, lam_x, b = np.array([0, 0, 0, 1.0, 0, 0, 0]), np.zeros(4), np.array([0, 0, 0, 2.0, 0, 0, 0]), nlp.bounds()
    cert = StructuredCertifier(d).certificate(point, [0.0], lam_g, lam_x, b, dense=None)
    exact = _oracle(weights)
    assert (cert.verdict, cert.method, cert.proof) == ("strict local minimum", "structured", "KKT inertia")
    assert cert.tangent_dimension == 3 and not cert.licq and cert.dependent_rows == 1
    assert exact[0] * (1 - 1e-8) <= cert.min_eigenvalue < 3 * exact[0]


def test_a_zero_curvature_is_not_taken_for_a_dependent_row():
    """K singular because the reduced Hessian has an eigenvalue at the shift, the rows
    independent: no row is decoupled as dependent, and the dense method decides (degenerate)."""
    nlp = NLP()
    v = nlp.variable("v", 3, 1)
    nlp.parameter("problem", [0.0])
    nlp.constrain("link", v[0] - v[1])
    nlp.minimize(v[0] * v[1] + v[2] ** 4)  # curvature 1 along (1, 1, 0), 0 along e2
    d = LagrangianDerivatives(nlp)
    point, lam_g, lam_x, b = np.zeros(3), np.zeros(1), np.zeros(3), nlp.bounds()
    structured = StructuredCertifier(d)
    kkt = structured.active_kkt(point, [0.0], lam_g, lam_x, b)
    factors, _ = structured.factor(kkt, 0.0)  # the eigenvalue 0 at the shift 0: K singular
    assert factors.inertia.zero == 1
    assert structured.without_dependent_rows(kkt, factors) is None
    oracle = certificate(d, point, [0.0], lam_g, lam_x, b)
    cert = structured.certificate(point, [0.0], lam_g, lam_x, b, dense=lambda: oracle)
    assert cert.verdict == oracle.verdict == "degenerate" and cert.method == "dense" and oracle.licq


@pytest.fixture(scope="module")
def front_min_time_coarse():
    """The athlete front kick, min_time, one level at N = 40 (activation formulation): the knee
    on its range bound over an arc, where active rows are dependent (LICQ fails)."""
    from kickocp.config import load_config, with_values
    from kickocp.direct import DirectSolver

    cfg = with_values(load_config("configs/athlete_front_kick_min_time.toml"),
                      {"method": {"N": 40}, "mesh": {"refine": False}})
    solver = DirectSolver(cfg, resolvable=False)
    solver.solve()
    return solver


def test_a_kick_with_dependent_active_rows_is_decided_in_o_n(front_min_time_coarse):
    solver = front_min_time_coarse
    sol, b, p = solver.solution, solver.data.bounds(), solver.data.p
    d = LagrangianDerivatives(solver.nlp)
    dep, det = dynamics_split(solver.nlp)
    oracle = certificate(d, sol.x, p, sol.lam_g, sol.lam_x, b, dependent=dep, determining=det)
    assert not oracle.licq and oracle.dependent_rows > oracle.redundant_rows  # dependent, not only zero rows
    cert = solver.certificate
    assert cert.method == "structured" and cert.proof == "augmented Hessian"
    assert cert.verdict == oracle.verdict == "strict local minimum"
    assert cert.negative_directions == oracle.negative_directions == 0
    assert not cert.licq and cert.dependent_rows == oracle.dependent_rows
    assert cert.tangent_dimension == oracle.tangent_dimension
    assert oracle.min_eigenvalue * (1 - 1e-6) <= cert.min_eigenvalue < 3 * oracle.min_eigenvalue
    # without the decoupling the KKT matrix is singular there (the case the dense method decided)
    structured = solver._certifier._structured
    kkt = structured.active_kkt(sol.x, p, sol.lam_g, sol.lam_x, b)
    factors, below = structured.factor(kkt, kkt.tol)
    assert factors.inertia.zero > 0 and below is None


@pytest.mark.parametrize("seed", range(3))
def test_the_augmented_hessian_counts_dependent_rows_with_a_border_column(seed):
    """Random banded H and rows with a border column (t1, in every row), with dependent rows
    added (a scaled duplicate, a sum of two rows) and a pair that differs only in the border
    column (dependent without it, independent with it: the count's Haynsworth correction).
    Where the one Cholesky decides: the dependent rows numpy's rank finds, and a Ritz value
    above and near scipy's smallest reduced eigenvalue."""
    import casadi as ca
    from scipy.linalg import null_space

    from kickocp.augmented_certificate import AugmentedCertifier

    rng = np.random.default_rng(40 + seed)
    decided = 0
    for trial in range(8):
        n = int(rng.integers(16, 50))
        m = int(rng.integers(3, n // 3))
        A = np.zeros((m, n))
        for r in range(m):
            c = 1 + int(r * (n - 3) / m)
            A[r, c:c + 3] = rng.normal(size=3)
        A[:, 0] = rng.normal(size=m)
        i, j = rng.choice(m, 2, replace=False)
        twin = A[i].copy()
        twin[0] += 1.0  # the same row off the border column
        A = np.vstack([A, 2.5 * A[i], A[i] + A[j], twin])
        free = rng.random(n) > 0.1
        free[0] = True
        rank = np.linalg.matrix_rank(A[:, free])
        Z = null_space(A[:, free])
        if Z.shape[1] < 2:
            continue
        H = np.zeros((n, n))
        for a in range(n):
            for b in range(a, min(n, a + 3)):
                H[a, b] = H[b, a] = rng.normal()
        Hf = H[np.ix_(free, free)]
        H += (1e-2 - np.linalg.eigvalsh(Z.T @ Hf @ Z)[0]) * np.eye(n)
        smallest = np.linalg.eigvalsh(Z.T @ H[np.ix_(free, free)] @ Z)[0]
        hsp = ca.DM(np.triu(H)).sparsity()
        jsp = ca.sparsify(ca.DM(A)).sparsity()
        border = np.zeros(n, bool)
        border[0] = True
        certifier = AugmentedCertifier(jsp, hsp, border)
        tol = 1e-8 * np.abs(H[np.ix_(free, free)]).sum(axis=1).max()
        hr, hc = (np.asarray(v) for v in hsp.get_triplet())
        jr, jc = (np.asarray(v) for v in jsp.get_triplet())
        proof = certifier.prove(ca.DM(jsp, A[jr, jc]), ca.DM(hsp, np.triu(H)[hr, hc]), free, np.ones(len(A), bool), tol)
        if proof is not None:
            value, dependent = proof
            assert dependent == len(A) - rank >= 2
            assert smallest * (1 - 1e-8) <= value < 3 * smallest
            decided += 1
    assert decided >= 3


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("grouped", [False, True])
def test_the_null_vectors_of_a_singular_kkt_matrix_span_numpys_null_space(seed, grouped):
    """Banded KKT matrices whose rows include duplicates and sums of others (K singular, its null
    space the rows' dependencies): the block elimination's null vectors satisfy K V ≈ 0 and span
    the null space numpy's eigh finds, in node order, with and without pivot groups."""
    from kickocp.block_ldl import GroupedStructure, LevelStructure

    rng = np.random.default_rng(60 + seed)
    nv, stages = 8 * 6, 8  # 8 stages of 6 variables, 3 rows each
    H = np.zeros((nv, nv))
    for i in range(nv):
        for j in range(i, min(nv, i + 3)):
            H[i, j] = H[j, i] = rng.normal()
    H += 4.0 * np.eye(nv)
    rows = []
    for s in range(stages):
        for _ in range(3):
            r = np.zeros(nv)
            lo = 6 * s
            r[lo:min(nv, lo + 9)] = rng.normal(size=min(9, nv - lo))
            rows.append(r)
    A = np.array(rows)
    dependent = [2.0 * A[4], A[7] + A[8], A[15] - 0.5 * A[16]]
    A = np.vstack([A, dependent])
    m = len(A)
    K = np.block([[H, A.T], [A, np.zeros((m, m))]])
    n = K.shape[0]
    r, c = np.nonzero(np.triu(K) != 0)
    values = K[r, c]
    if grouped:  # each stage's fourth variable with its last row: coupled only to the rest, not to each other
        groups = np.array([[6 * s + 3, nv + 3 * s + 2] for s in range(stages)])
        structure = GroupedStructure(n, r, c, groups, None, 12)
    else:
        structure = LevelStructure(n, r, c, None, 12)
    factors = structure.factor_entries(values, np.zeros(n))
    if grouped:
        assert factors.safe.sum() >= 4  # groups eliminated first: their parts come back from the rest's
    V = factors.null_vectors()
    assert factors.inertia.zero == V.shape[1] == 3
    assert np.linalg.norm(K @ V) <= 1e-8 * np.linalg.norm(K) * np.linalg.norm(V)
    ev, vectors = np.linalg.eigh(K)
    null = vectors[:, np.abs(ev) < 1e-9 * np.abs(ev).max()]
    assert null.shape[1] == 3
    Q = np.linalg.qr(V)[0]
    assert np.linalg.norm(null - Q @ (Q.T @ null)) < 1e-6  # the same space


def test_the_kick_is_decided_by_the_kkt_inertia_too(front_min_time_coarse, monkeypatch):
    """The same kick with the augmented Hessian made to decide nothing (as at N = 320, where its
    rounding margin exceeds the curvature): the KKT inertia decouples the rows K's null vectors
    show dependent and proves the minimum, as the dense method finds it, with a Ritz value of
    the same sign and order. Its tangent space may be larger by the rows dependent only to K's
    zero threshold (a singular value 1.2e-8 of the largest here, counted independent by the
    dense method's 1e-10): the claim on the larger space is the stronger one."""
    from kickocp import augmented_certificate

    solver = front_min_time_coarse
    sol, b, p = solver.solution, solver.data.bounds(), solver.data.p
    d = LagrangianDerivatives(solver.nlp)
    dep, det = dynamics_split(solver.nlp)
    oracle = certificate(d, sol.x, p, sol.lam_g, sol.lam_x, b, dependent=dep, determining=det)
    monkeypatch.setattr(augmented_certificate.AugmentedCertifier, "prove", lambda self, *args: None)
    cert = StructuredCertifier(d, solver._certifier._structured._pattern[3]).certificate(
        sol.x, p, sol.lam_g, sol.lam_x, b, dense=None)
    assert (cert.verdict, cert.method, cert.proof) == ("strict local minimum", "structured", "KKT inertia")
    assert cert.negative_directions == oracle.negative_directions == 0 and not cert.licq
    assert oracle.tangent_dimension <= cert.tangent_dimension <= oracle.tangent_dimension + 2
    assert cert.dependent_rows - oracle.dependent_rows == cert.tangent_dimension - oracle.tangent_dimension
    assert 0.1 * oracle.min_eigenvalue < cert.min_eigenvalue < 10 * oracle.min_eigenvalue
