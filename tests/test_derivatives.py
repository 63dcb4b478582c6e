"""The interval-by-interval NLP derivatives against CasADi's own AD of the whole NLP."""

import casadi as ca
import numpy as np
import pytest

import kickocp
from kickocp.config import resolve
from kickocp.derivatives import NotStaged, StagedDerivatives, Stages
from kickocp.kicks import build_problem
from kickocp.direct import ipopt_options, make_transcription

CASES = [
    ("planar_front_kick.toml", {"name": "collocation", "controls": "points"}),
    ("planar_front_kick.toml", {"name": "collocation", "controls": "intervals", "scheme": "legendre", "degree": 2}),
    ("planar_front_kick.toml", {"name": "ms", "substeps": 2}),
    ("planar_front_kick_region.toml", {"name": "collocation"}),
    ("roundhouse_kick.toml", {"name": "ms", "substeps": 1}),
    ("roundhouse_kick.toml", {"name": "collocation"}),
    ("planar_front_kick.toml", {"name": "ms", "layout": "stagewise"}),  # fatrop's layout, t1 a state per node
    ("roundhouse_kick.toml", {"name": "ms", "substeps": 1, "layout": "stagewise"}),
    # mixed state-control constraints (the torque-velocity limits) in each layout
    ("athlete_front_kick.toml", {"name": "collocation", "controls": "points"}),
    ("athlete_front_kick.toml", {"name": "ms", "substeps": 1}),
    ("athlete_roundhouse_kick.toml", {"name": "collocation"}),
    ("athlete_roundhouse_kick.toml", {"name": "ms", "substeps": 1, "layout": "stagewise"}),
]


def _nlp(config, method, N=5):
    cfg = kickocp.load_config(f"configs/{config}")
    cfg["method"].update(method, N=N)
    cfg = resolve(cfg)
    problem = build_problem(cfg)
    return make_transcription(cfg["method"], problem).transcribe(problem)


def _reference(nlp):
    """CasADi's derivatives of the whole NLP, exactly as Ipopt would get them without ours."""
    d = nlp.problem_dict()
    x, p = d["x"], d["p"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", d["g"].numel())
    hess = ca.triu(ca.hessian(lam_f * d["f"] + ca.dot(lam_g, d["g"]), x)[0])
    return (ca.Function("reference_jac_g", [x, p], [d["g"], ca.jacobian(d["g"], x)]),
            ca.Function("reference_grad_f", [x, p], [d["f"], ca.gradient(d["f"], x)]),
            ca.Function("reference_hess_l", [x, p, lam_f, lam_g], [hess]))


@pytest.mark.parametrize("config,method", CASES)
def test_staged_derivatives_equal_casadi_ad(config, method):
    nlp = _nlp(config, method)
    ours = nlp.derivatives()
    assert ours is not None
    jac, grad, hess = _reference(nlp)
    rng = np.random.default_rng(0)
    n, m = len(nlp.guess), jac.size1_out(0)
    for _ in range(3):
        x = nlp.guess + 0.3 * rng.standard_normal(n)
        p = nlp.parameter_values * (1 + 0.2 * rng.standard_normal(nlp.parameter_values.size))
        lam_f, lam_g = rng.uniform(0.5, 2.0), rng.standard_normal(m)
        for mine, ref, args in ((ours.jac_g, jac, (x, p)), (ours.grad_f, grad, (x, p)),
                                (ours.hess_lag, hess, (x, p, lam_f, lam_g))):
            got, want = mine(*args), ref(*args)
            got, want = (got if isinstance(got, (list, tuple)) else [got]), (want if isinstance(want, (list, tuple)) else [want])
            for a, b in zip(got, want):
                a, b = np.asarray(ca.densify(a)), np.asarray(ca.densify(b))
                scale = max(1.0, np.max(np.abs(b)))
                assert np.max(np.abs(a - b)) <= 1e-11 * scale, mine.name()


def test_solve_with_staged_derivatives_matches_casadi_ad():
    """Same iterates: the same number of iterations to the same optimum as with CasADi's AD."""
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"]["N"] = 20
    solver = kickocp.DirectSolver(cfg, resolvable=False)
    staged = solver.solve()
    options = ipopt_options(solver.config["solver"])
    reference = ca.nlpsol("reference", "ipopt", solver.nlp.problem_dict(), options)  # no derivative options
    out = reference(x0=solver.nlp.guess, p=solver.nlp.parameter_values, **solver.nlp.bounds())
    assert staged.solved and reference.stats()["success"]
    assert abs(float(out["f"]) - staged.cost) <= 1e-10 * staged.cost
    assert staged.summary["iterations"] == reference.stats()["iter_count"]


def test_nlp_without_the_structure_is_refused():
    x = ca.MX.sym("x", 3)
    a = ca.SX.sym("a")
    F = ca.Function("F", [a], [a**2])
    y = ca.MX.sym("y", 1, 3)
    # the objective is not affine in the interval outputs
    with pytest.raises(NotStaged):
        StagedDerivatives(x, ca.MX.sym("p", 0), ca.sumsqr(y), ca.MX(0, 1), [Stages(F, [x.T], [y], 3)])
    # an interval argument that is not affine in the variables
    with pytest.raises(NotStaged):
        StagedDerivatives(x, ca.MX.sym("p", 0), ca.sum2(y), ca.MX(0, 1), [Stages(F, [ca.sin(x).T], [y], 3)])


def test_threads_give_the_same_derivatives_and_solution():
    nlp = _nlp("planar_front_kick.toml", {"name": "ms", "substeps": 2}, N=7)
    one, two = nlp.derivatives(1), nlp.derivatives(2)
    rng = np.random.default_rng(1)
    x, p = nlp.guess + 0.1 * rng.standard_normal(len(nlp.guess)), nlp.parameter_values
    lam_g = rng.standard_normal(one.jac_g.size1_out(0))
    for a, b in ((one.jac_g(x, p)[1], two.jac_g(x, p)[1]), (one.hess_lag(x, p, 1.3, lam_g), two.hess_lag(x, p, 1.3, lam_g))):
        assert np.array_equal(np.asarray(ca.densify(a)), np.asarray(ca.densify(b)))
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"].update(name="ms", N=15)
    serial = kickocp.solve(cfg)
    cfg["solver"]["threads"] = 2
    threaded = kickocp.solve(cfg)
    assert threaded.cost == serial.cost and threaded.summary["iterations"] == serial.summary["iterations"]


def test_derivatives_follow_changes_to_the_nlp():
    """A derivative cache built before a change to the NLP must not survive it."""
    from kickocp.nlp import NLP

    nlp = NLP()
    x = nlp.variable("x", 2, 3)
    a = ca.SX.sym("a", 2)
    F = ca.Function("F", [a], [a[0] ** 2 + a[1] ** 2])
    (y,) = nlp.stages(F, 3, x)
    nlp.minimize(ca.sum2(y))
    assert nlp.derivatives() is not None
    nlp.minimize(ca.sum2(y) - 4 * ca.sum1(ca.vec(x)))  # a new objective: new derivatives
    solver = nlp.solver({"ipopt": {"print_level": 0, "sb": "yes"}, "print_time": False})
    out = solver(x0=nlp.guess, **nlp.bounds())
    assert np.allclose(np.asarray(out["x"]).ravel(), 2.0) and abs(float(out["f"]) + 24.0) < 1e-9


@pytest.mark.parametrize("config,method", [CASES[0], CASES[2], CASES[5]])
def test_objective_from_the_cost_outputs_equals_the_whole_maps_bit_for_bit(config, method):
    """problem_dict's objective for evaluation takes the interval outputs it needs from the
    interval function restricted to them (Stages.call_for): the same values, bit for bit, as
    from the whole maps."""
    nlp = _nlp(config, method)
    d = nlp.problem_dict(evaluated_only=True)
    symbols = [y for st in nlp._stages for y in st.outputs]
    whole = ca.substitute([ca.MX(nlp.objective)], symbols, [y for st in nlp._stages for y in st.call()])[0]
    restricted, reference = ca.Function("restricted", [d["x"], d["p"]], [d["f"]]), ca.Function("whole", [d["x"], d["p"]], [whole])
    rng = np.random.default_rng(1)
    for _ in range(3):
        x = nlp.guess + 0.3 * rng.standard_normal(len(nlp.guess))
        p = nlp.parameter_values * (1 + 0.2 * rng.standard_normal(nlp.parameter_values.size))
        assert float(restricted(x, p)) == float(reference(x, p))
    # the objective needs fewer outputs than the defects do: the restriction is taken
    assert any(len([y for y in st.outputs if ca.depends_on(ca.MX(nlp.objective), y)]) < len(st.outputs) for st in nlp._stages)
