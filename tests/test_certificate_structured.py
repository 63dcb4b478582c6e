"""The structured second-order certificate (issue 19) against the dense one, its oracle.

The block elimination's inertia is checked against numpy's eigvalsh on random banded KKT
matrices (singular pivot blocks included); the certificate against the dense null-space
method (kickocp.second_order.certificate) on small NLPs with known answers and on shipped
configs: same verdict, same number of negative directions, same sign and order of magnitude of
the smallest eigenvalue (the structured one is a Ritz value: an upper bound). BLAS threads: the
limit is checked inside the certificate.
"""

import math

import numpy as np
import pytest

from kickocp import augmented_certificate, block_ldl, threads
from kickocp.config import load_config, with_values
from kickocp.nlp import NLP
from kickocp.second_order import LagrangianDerivatives, certificate, dynamics_split
from kickocp.direct import DirectSolver
from kickocp.structured_certificate import StructuredCertifier


# --- the factorisation --------------------------------------------------------------------------
def _random_kkt(rng, singular_blocks: bool, border: bool):
    """A banded KKT matrix [[H, Aᵀ], [A, 0]] in a random node order, H zero on a stretch (its
    stage blocks singular there) when ``singular_blocks``, one dense border column if ``border``."""
    nv = int(rng.integers(6, 70))
    m = int(rng.integers(0, nv))
    bw = int(rng.integers(1, 5))
    H = np.zeros((nv, nv))
    for i in range(nv):
        for j in range(i, min(nv, i + bw)):
            if rng.random() < 0.6:
                H[i, j] = H[j, i] = rng.normal()
    if singular_blocks:
        a = int(rng.integers(0, nv // 2))
        H[a:a + nv // 3] = 0.0
        H[:, a:a + nv // 3] = 0.0
    A = np.zeros((m, nv))
    for r in range(m):
        c = int(r * nv / max(m, 1))
        A[r, c:c + bw] = rng.normal(size=len(range(c, min(nv, c + bw))))
    K = np.block([[H, A.T], [A, np.zeros((m, m))]])
    n = K.shape[0]
    is_border = np.zeros(n, bool)
    if border:
        column = rng.normal(size=n) * (rng.random(n) < 0.5)
        K[0, :], K[:, 0] = column, column
        is_border[0] = True
    order = rng.permutation(n)
    return K[order][:, order], is_border[order]


def _inertia(K):
    ev = np.linalg.eigvalsh(K)
    tol = 1e-9 * max(np.abs(ev).max(), 1e-300)
    return int((ev > tol).sum()), int((ev < -tol).sum()), int((np.abs(ev) <= tol).sum())


def _check_against_eigvalsh(K, factors, rng) -> str:
    """"singular" (K singular to rounding, and detected), "checked" (inertia and a solve agree)
    or "ambiguous" (smallest |eigenvalue| below 1e-6 of the largest: counted or called singular)."""
    got = factors.inertia
    positive, negative, zero = _inertia(K)
    ev = np.abs(np.linalg.eigvalsh(K))
    assert got.positive + got.negative + got.zero == K.shape[0]
    if ev.min() < 1e-13 * ev.max():  # singular to rounding: detected as singular
        assert got.zero > 0, ev.min() / ev.max()
        return "singular"
    if ev.min() < 1e-6 * ev.max():  # nearly singular: counted (with the tiny one either way) or called singular
        assert got.zero or abs(got.negative - negative) <= zero
        return "ambiguous"
    assert (got.positive, got.negative, got.zero) == (positive, negative, 0)
    rhs = rng.normal(size=(K.shape[0], 2))
    x = factors.solve(rhs)
    assert np.linalg.norm(K @ x - rhs) <= 1e-8 * np.linalg.cond(K) * np.linalg.norm(rhs)
    return "checked"


@pytest.mark.parametrize("seed", range(4))
def test_the_block_elimination_counts_the_inertia_of_eigvalsh(seed):
    rng = np.random.default_rng(seed)
    outcomes = []
    for trial in range(40):
        K, border = _random_kkt(rng, singular_blocks=trial % 2 == 0, border=trial % 3 == 0)
        rows, cols = np.nonzero(np.triu(K))
        structure = block_ldl.LevelStructure(K.shape[0], rows, cols, border, min_block=int(rng.integers(1, 16)))
        outcomes.append(_check_against_eigvalsh(K, structure.factor(structure.assemble(K[rows, cols])), rng))
    assert outcomes.count("checked") >= 10 and outcomes.count("singular") >= 1  # both kinds were met


@pytest.mark.parametrize("seed", range(3))
def test_pivot_groups_eliminated_first_keep_the_inertia(seed):
    """Groups of nodes coupled only to themselves and a few neighbours (an interval's
    collocation states and rows), pivoted on in one batch where safe, the rest by blocks."""
    rng = np.random.default_rng(10 + seed)
    outcomes, pivoted = [], 0
    for trial in range(40):
        K, border = _random_kkt(rng, singular_blocks=trial % 2 == 0, border=trial % 3 == 0)
        n = K.shape[0]
        q = int(rng.integers(1, 4))
        candidates = rng.permutation(np.flatnonzero(~border))
        G = min(len(candidates) // (2 * q), int(rng.integers(1, 6)))
        if G < 1:
            continue
        groups = candidates[:G * q].reshape(G, q)
        for g in range(G):  # no coupling between different groups (by value)
            others = np.setdiff1d(groups.ravel(), groups[g])
            K[np.ix_(groups[g], others)] = 0.0
            K[np.ix_(others, groups[g])] = 0.0
        rows, cols = np.nonzero(np.triu(K))
        structure = block_ldl.GroupedStructure(n, rows, cols, groups, border, min_block=int(rng.integers(1, 12)))
        factors = structure.factor_entries(K[rows, cols], np.zeros(n))
        pivoted += int(factors.safe.sum())
        outcomes.append(_check_against_eigvalsh(K, factors, rng))
    assert outcomes.count("checked") >= 5 and pivoted >= 5


def test_delayed_directions_carry_a_zero_stage_block_into_the_next_front():
    """A chain whose every other block is all zero (rows without variables of their own): each
    such front is delayed whole, and the inertia is still that of eigvalsh."""
    rng = np.random.default_rng(7)
    n = 40
    K = np.zeros((n, n))
    for i in range(0, n - 1, 2):  # even nodes: variables with curvature; odd: rows
        K[i, i] = rng.normal()
        K[i, i + 1] = K[i + 1, i] = rng.normal()
        if i + 2 < n:
            K[i + 1, i + 2] = K[i + 2, i + 1] = rng.normal()
    rows, cols = np.nonzero(np.triu(K))
    structure = block_ldl.LevelStructure(n, rows, cols, min_block=1)
    got = structure.factor(structure.assemble(K[rows, cols])).inertia
    assert (got.positive, got.negative, got.zero) == _inertia(K)


def _reduced_eigenvalues(H, A, free):
    """The reduced Hessian's eigenvalues by scipy's null space (an independent oracle)."""
    from scipy.linalg import null_space

    Z = null_space(A[:, free])
    return np.linalg.eigvalsh(Z.T @ H[np.ix_(free, free)] @ Z)


@pytest.mark.parametrize("seed", range(3))
def test_the_augmented_hessian_proves_only_minima_and_bounds_the_smallest_eigenvalue(seed):
    """Random banded H and full-row-rank A with a dense border column (t1), some variables fixed:
    shifted so that the reduced Hessian is positive definite by a margin, the one Cholesky
    decides and its Ritz value is an upper bound near the smallest eigenvalue; shifted so that
    one eigenvalue is below tol, it decides nothing (the inertia and the dense method do)."""
    import casadi as ca

    rng = np.random.default_rng(20 + seed)
    decided = undecided = 0
    for trial in range(12):
        n = int(rng.integers(12, 60))
        m = int(rng.integers(1, n // 2))
        H = np.zeros((n, n))
        for i in range(n):
            for j in range(i, min(n, i + 3)):
                H[i, j] = H[j, i] = rng.normal()
        A = np.zeros((m, n))
        for r in range(m):
            c = 1 + int(r * (n - 3) / m)
            A[r, c:c + 3] = rng.normal(size=3)
        A[:, 0] = rng.normal(size=m)  # the border column, in every row
        free = rng.random(n) > 0.1
        free[0] = True
        if np.linalg.matrix_rank(A[:, free]) < m or free.sum() - m < 2:
            continue
        ev = _reduced_eigenvalues(H, A, free)
        target = [1e-2, -1e-3][trial % 2]  # the smallest reduced eigenvalue after the shift
        H += (target - ev[0]) * np.eye(n)
        ev = ev + target - ev[0]
        hsp = ca.Sparsity.upper(n) if trial % 3 == 0 else ca.DM(np.triu(H)).sparsity()
        jsp = ca.sparsify(ca.DM(A)).sparsity()
        border = np.zeros(n, bool)
        border[0] = True
        certifier = augmented_certificate.AugmentedCertifier(jsp, hsp, border)
        scale = np.abs(H[np.ix_(free, free)]).sum(axis=1).max()
        tol = 1e-8 * scale
        Hv = ca.DM(hsp, np.triu(H).T[np.asarray(hsp.get_triplet()[1]), np.asarray(hsp.get_triplet()[0])])
        Jv = ca.DM(jsp, A[np.asarray(jsp.get_triplet()[0]), np.asarray(jsp.get_triplet()[1])])
        got = certifier.smallest(Jv, Hv, free, np.ones(m, bool), tol)
        if got is not None:  # a claim: proven by the oracle, and an upper bound near it
            assert ev[0] > tol
            assert ev[0] * (1 - 1e-8) <= got < 3 * ev[0]
            decided += 1
        if target < 0:
            assert got is None
            undecided += 1
    assert decided >= 2 and undecided >= 2


# --- small NLPs with known answers ---------------------------------------------------------------
def _small_nlp(quadratic: float, quartic: float):
    """min x z + quadratic y^2 + quartic y^4 - w^2  s.t.  x - z = 0,  w <= 1 (test_verify's NLP:
    tangent space (1, 0, 1, 0)/sqrt 2 and (0, 1, 0, 0) at w = 1, curvatures 1 and 2 quadratic +
    12 quartic y^2)."""
    nlp = NLP()
    v = nlp.variable("v", 4, 1, upper=[np.inf, np.inf, np.inf, 1.0])
    nlp.parameter("problem", [0.0])
    nlp.constrain("link", v[0] - v[2])
    nlp.minimize(v[0] * v[2] + quadratic * v[1] ** 2 + quartic * v[1] ** 4 - v[3] ** 2)
    return nlp


@pytest.mark.parametrize("quadratic, quartic, y, verdict, smallest, negative", [
    (-1.0, 0.5, 1.0, "strict local minimum", 1.0, 0),
    (-1.0, 0.5, 0.0, "saddle", -2.0, 1),
    (0.0, 1.0, 0.0, "degenerate", 0.0, 0),
    (2.0, 0.0, 0.0, "strict local minimum", 1.0, 0),  # curvatures 1 and 4
])
def test_small_nlps_with_a_known_minimum_saddle_and_degenerate_point(quadratic, quartic, y, verdict, smallest, negative):
    nlp = _small_nlp(quadratic, quartic)
    d = LagrangianDerivatives(nlp)
    point, lam_g, lam_x = np.array([0.0, y, 0.0, 1.0]), np.zeros(1), np.array([0, 0, 0, 2.0])
    oracle = certificate(d, point, [0.0], lam_g, lam_x, nlp.bounds())
    structured = StructuredCertifier(d)
    cert = structured.certificate(point, [0.0], lam_g, lam_x, nlp.bounds(), dense=lambda: certificate(
        d, point, [0.0], lam_g, lam_x, nlp.bounds()))
    assert cert.verdict == oracle.verdict == verdict
    assert cert.negative_directions == oracle.negative_directions == negative
    assert cert.tangent_dimension == oracle.tangent_dimension == 2
    assert cert.method == ("structured" if verdict == "strict local minimum" else "dense")
    assert cert.min_eigenvalue == pytest.approx(smallest, abs=1e-9)
    kkt = structured.active_kkt(point, [0.0], lam_g, lam_x, nlp.bounds())
    # the saddle count from the inertia alone, at the shifts -tol and +tol
    assert structured.factor(kkt, -kkt.tol)[1] == negative
    below_tol = structured.factor(kkt, kkt.tol)[1]
    assert below_tol == (0 if verdict == "strict local minimum" else 1)  # the zero curvature is below +tol
    if verdict == "saddle":
        assert abs(abs(cert.direction[1]) - 1) < 1e-12


# --- shipped configs against the dense oracle ------------------------------------------------
def _compare(solver: DirectSolver, method: str | None = "structured"):
    """The solver's certificate against the dense one at the same point."""
    sol, b, p = solver.solution, solver.data.bounds(), solver.data.p
    d = LagrangianDerivatives(solver.nlp)
    dep, det = dynamics_split(solver.nlp)
    oracle = certificate(d, sol.x, p, sol.lam_g, sol.lam_x, b, dependent=dep, determining=det)
    cert = solver.certificate
    if method:
        assert cert.method == method
    assert cert.verdict == oracle.verdict
    assert cert.negative_directions == oracle.negative_directions
    assert cert.tangent_dimension == oracle.tangent_dimension
    assert np.sign(cert.min_eigenvalue) == np.sign(oracle.min_eigenvalue)
    if cert.method == "structured":  # a Ritz value: above the smallest eigenvalue, and near it
        assert oracle.min_eigenvalue * (1 - 1e-6) <= cert.min_eigenvalue < 3 * oracle.min_eigenvalue
        if cert.proof == "augmented Hessian":  # the one Cholesky's claim, counted by the KKT inertia too
            structured = solver._certifier._structured
            kkt = structured.active_kkt(sol.x, p, sol.lam_g, sol.lam_x, b)
            factors, below = structured.factor(kkt, kkt.tol)
            if factors.inertia.zero and not cert.licq:  # dependent rows: counted once they are decoupled
                kkt, factors = structured.without_dependent_rows(kkt, factors)
                below = structured._count(kkt, factors)
            assert below == 0
    else:  # the dense method decided because the inertia proved no minimum: something below tol, or K singular
        structured = solver._certifier._structured
        kkt = structured.active_kkt(sol.x, p, sol.lam_g, sol.lam_x, b)
        assert structured.factor(kkt, kkt.tol)[1] != 0
    return cert, oracle


@pytest.mark.parametrize("path, method, N, how, proof", [
    ("configs/planar_front_kick.toml", "collocation", 30, "structured", "augmented Hessian"),
    ("configs/planar_front_kick.toml", "ms", 30, "structured", "augmented Hessian"),
    ("configs/planar_front_kick_thesis.toml", "collocation", 30, "structured", "augmented Hessian"),
    ("configs/planar_front_kick_thesis.toml", "ms", 20, "structured", "augmented Hessian"),
    # two active path rows are dependent there (LICQ fails): K is singular, the augmented Hessian
    # decides (Finsler's lemma needs no rank) and counts the dependent rows
    ("configs/planar_front_kick_region.toml", "collocation", 30, "structured", "augmented Hessian"),
    ("configs/roundhouse_kick.toml", "collocation", 20, "structured", "augmented Hessian"),
    # the athlete front kick on a coarse mesh, torques as controls: with the start's doubly fixed
    # bounds set aside (kickocp.implied_bounds) its bang-bang arcs are strongly active, and decided;
    # its one tangent direction's curvature is 2e-7 (the rows' Gram matrix without the t1 column
    # is singular there, with it not: the augmented test counts no dependent row)
    ("configs/athlete_front_kick.toml", "collocation", 20, "structured", "augmented Hessian"),
])
def test_shipped_configs_get_the_dense_verdict(path, method, N, how, proof):
    changes = {"method": {"name": method, "N": N}}
    if "athlete" in path:  # torques as the controls, the formulation whose coarse mesh verifies at N = 20
        changes["strength"] = {"formulation": "torque"}
    solver = DirectSolver(with_values(load_config(path), changes), resolvable=False)
    result = solver.solve()
    assert result.solved
    cert, oracle = _compare(solver, how)
    assert result.summary["second_order"]["method"] == how
    assert result.summary["second_order"]["proof"] == proof
    if "region" in path:
        assert not oracle.licq and not cert.licq and cert.dependent_rows == oracle.dependent_rows > 0
    if "athlete" in path:
        assert cert.verdict == "strict local minimum"


@pytest.mark.slow
def test_roundhouse_multiple_shooting_gets_the_dense_verdict():
    solver = DirectSolver(with_values(load_config("configs/roundhouse_kick.toml"), {"method": {"name": "ms", "N": 20}}),
                          resolvable=False)
    assert solver.solve().solved
    _compare(solver)


@pytest.mark.slow
def test_the_in_plane_roundhouse_saddle_is_counted_by_the_inertia():
    """The embedded planar kick (test_roundhouse_solve): a saddle. The structured count at
    σ = -tol gives the dense method's number of negative directions; the verdict and the
    escape direction come from the dense method."""
    from kickocp.config import build_spec, resolve
    from kickocp.starts import torus_guess

    cfg = resolve({"problem": "roundhouse_kick", "target": {"hip_axis": [0.0, 1.0, 0.0], "hip_angle": math.pi / 2},
                   "verify": {"max_escapes": 0}})
    guess, _ = torus_guess(build_spec(cfg))
    solver = DirectSolver(cfg, guess=guess, resolvable=False)
    solver.solve()
    cert, oracle = _compare(solver, "dense")
    assert cert.verdict == "saddle" and cert.direction is not None
    structured = solver._certifier._structured
    sol = solver.solution
    kkt = structured.active_kkt(sol.x, solver.data.p, sol.lam_g, sol.lam_x, solver.data.bounds())
    assert structured.factor(kkt, -kkt.tol)[1] == oracle.negative_directions


# --- BLAS threads ------------------------------------------------------------------------------------
def test_the_certificate_runs_on_the_configured_blas_threads_and_reuses_its_structure(monkeypatch):
    seen = []
    prove = augmented_certificate.AugmentedCertifier.prove

    def recording(self, *args):
        seen.append(threads.current_limit())
        return prove(self, *args)

    monkeypatch.setattr(augmented_certificate.AugmentedCertifier, "prove", recording)
    before = threads.current_limit()
    solver = DirectSolver(with_values(load_config("configs/planar_front_kick.toml"), {"method": {"N": 10}}))
    solver.solve()
    built = solver._certifier._structured
    assert solver.certificate.method == "structured"
    solver.solve(cost={"a": 1.05})  # a warm re-solve reuses the symbolic structure
    assert solver._certifier._structured is built and solver.certificate.method == "structured"
    seen = seen[:1]
    if before is not None:
        assert seen == [1]
        assert threads.current_limit() == before  # restored after the certificate
        monkeypatch.setenv(threads.ENVIRONMENT, "2")
        solver.solve(cost={"a": 1.1})
        assert seen[-1] == min(2, max(before, 2))


def test_a_bad_thread_setting_is_one_clear_error(monkeypatch):
    from kickocp.schema import ConfigError

    monkeypatch.setenv(threads.ENVIRONMENT, "many")
    with pytest.raises(ConfigError, match="KICKOCP_BLAS_THREADS"):
        threads.thread_count()


def test_a_dask_worker_runs_blas_on_its_share():
    from kickocp.studies import worker

    class Worker:
        nthreads = 1

    worker.dask_setup(Worker())
    try:
        if threads.current_limit() is not None:
            assert threads.current_limit() == 1
    finally:
        worker._BLAS_LIMIT.restore_original_limits()


def test_casadis_own_openblas_runs_on_the_commands_thread_count():
    """CasADi's OpenBLAS (MUMPS' kernels in Ipopt) loads with the Ipopt plugin, after the command
    set its limits, under a name threadpoolctl did not know: in a fresh process without any BLAS
    variable, ``limit_process`` then a solve leave it on the command's one thread (it ran one per
    core, each waiting for a core beside a busy process)."""
    import json
    import os
    import subprocess
    import sys

    code = ("import json, casadi as ca\n"
            "from kickocp import threads\n"
            "threads.limit_process()\n"
            "x = ca.MX.sym('x')\n"
            "ca.nlpsol('s', 'ipopt', {'x': x, 'f': (x - 1) ** 2}, {'print_time': False, 'ipopt.print_level': 0,"
            " 'ipopt.sb': 'yes'})(x0=0)\n"
            "import threadpoolctl\n"
            "print(json.dumps({i['filepath'].split('/')[-1]: i['num_threads'] for i in threadpoolctl.threadpool_info()}))\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", threads.ENVIRONMENT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    casadi = [n for name, n in counts.items() if name.startswith("libcasadi-tp-openblas")]
    assert casadi == [1] and all(n == 1 for n in counts.values()), counts


@pytest.mark.parametrize("seed", range(3))
def test_the_pattern_triplets_are_casadis_own(seed):
    """augmented_certificate.triplet (column pointers and one row list) gives get_triplet's
    (rows, columns) in its order, empty columns and rows included."""
    import casadi as ca

    rng = np.random.default_rng(seed)
    dense = rng.random((7, 9)) * (rng.random((7, 9)) < 0.3)
    dense[:, 4] = 0.0  # an empty column
    sparsity = ca.sparsify(ca.DM(dense)).sparsity()
    rows, cols = augmented_certificate.triplet(sparsity)
    expected = [np.asarray(v, int) for v in sparsity.get_triplet()]
    assert np.array_equal(rows, expected[0]) and np.array_equal(cols, expected[1])
    # the nonzeros in CasADi's column-major order, read from the dense matrix independently
    assert np.array_equal(dense[rows, cols], dense.T[dense.T != 0.0])
