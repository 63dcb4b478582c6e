"""fatrop on the stage-wise multiple-shooting NLP: same optimum as Ipopt, honest status, bad input refused.

Three solves of the same discrete problem: Ipopt on MultipleShooting (blocks), Ipopt on
StagewiseMultipleShooting (the layout alone), fatrop on StagewiseMultipleShooting (the solver).
"""

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import kickocp
from kickocp.config import ConfigError
from kickocp.kicks import build_problem
from kickocp.nlp import NLP
from kickocp.direct import fatrop_options, make_transcription
from kickocp.transcriptions import MultipleShooting, StagewiseLieMultipleShooting, StagewiseMultipleShooting

pytestmark = pytest.mark.skipif(not ca.has_nlpsol("fatrop"), reason="this CasADi build has no fatrop")


def planar_config(N=30, solver="ipopt", layout="auto", **solver_keys):
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"].update(name="ms", N=N, layout=layout)
    cfg["solver"].update(name=solver, **solver_keys)
    return cfg


@pytest.fixture(scope="module")
def planar_solves():
    return {key: kickocp.solve(planar_config(solver=solver, layout=layout))
            for key, (solver, layout) in {"blocks": ("ipopt", "blocks"), "stagewise": ("ipopt", "stagewise"),
                                          "fatrop": ("fatrop", "auto")}.items()}


def test_the_config_picks_the_layout():
    problem = build_problem(kickocp.config.resolve(planar_config()))
    pick = lambda cfg: type(make_transcription(cfg["method"], problem, cfg["solver"]))  # noqa: E731
    assert pick(planar_config()) is MultipleShooting
    assert pick(planar_config(layout="stagewise")) is StagewiseMultipleShooting
    assert pick(planar_config(solver="fatrop")) is StagewiseMultipleShooting


def test_variables_and_constraints_are_ordered_stage_by_stage():
    problem = build_problem(kickocp.config.resolve(planar_config()))
    N = 3
    nlp = StagewiseMultipleShooting(N).transcribe(problem)
    v, c = nlp.variables, nlp.constraints
    stage = problem.nx + 1 + problem.nu  # (x_k, t1_k, u_k)
    for k in range(N):
        assert list(v["state"].take(np.arange(len(nlp.guess)))[:, k]) == list(range(k * stage, k * stage + problem.nx))
        assert v["final_time"].index[k] == k * stage + problem.nx
        assert list(v["control"].index[k * problem.nu:(k + 1) * problem.nu]) == list(range(k * stage + problem.nx + 1, (k + 1) * stage))
    # Stage 0: its gap-closing rows (state, then t1) first, then the initial condition.
    assert list(c["continuity"].index[:problem.nx]) == list(range(problem.nx))
    assert c["final_time_continuity"].index[0] == problem.nx
    assert c["initial"].index[0] == problem.nx + 1
    # The terminal rows close the vector.
    n_g = len(nlp.bounds()["lbg"])
    assert c["terminal:knee_rate"].index[-1] == n_g - 1 and c["terminal"].index[0] == n_g - 1 - problem.terminal.size
    # x_{k+1} enters its gap-closing rows with coefficient +1 (what fatrop's runtime checks).
    d = nlp.problem_dict()
    J = ca.Function("J", [d["x"], d["p"]], [ca.jacobian(d["g"], d["x"])])(nlp.guess, nlp.parameter_values)
    rows, cols = c["continuity"].index[problem.nx:2 * problem.nx], v["state"].index[2 * problem.nx:3 * problem.nx]
    assert np.array_equal(np.asarray(J[rows.tolist(), cols.tolist()]), np.eye(problem.nx))


def test_fatrop_detects_one_stage_per_node():
    stats = kickocp.solve(planar_config(N=5, solver="fatrop")).summary["fatrop_structure"]
    nx, nu = 4 + 1, 2  # the state and t1, the torques
    assert stats["N"] == 5
    assert list(stats["nx"]) == [nx] * 6 and list(stats["nu"]) == [nu] * 5 + [0]
    # Stage 0 holds the initial condition (4), stage N the terminal set (3) and n(t1) >= 0 (1).
    assert list(stats["ng"]) == [4, 0, 0, 0, 0, 4]


def test_fatrop_reaches_ipopts_optimum(planar_solves):
    f, s, b = planar_solves["fatrop"], planar_solves["stagewise"], planar_solves["blocks"]
    assert f.solved and s.solved and b.solved
    assert f.summary["message"].startswith("fatrop: converged") and f.summary["solver"] == "fatrop"
    assert abs(f.cost - s.cost) <= 1e-8 * abs(s.cost)
    assert abs(f.final_time - s.final_time) <= 1e-8
    assert f.summary["boundary_residual"] < 1e-10
    assert abs(f.summary["max_defect"] - s.summary["max_defect"]) < 1e-9  # the same trajectory
    assert np.max(np.abs(f["state"] - s["state"])) < 1e-7
    # fatrop returns multipliers with Ipopt's sign (Lagrangian f + λᵀg), so costate estimates carry over.
    for block in ("continuity", "initial", "terminal"):
        assert np.max(np.abs(f[f"multiplier:{block}"] - s[f"multiplier:{block}"])) < 1e-7, block


def test_the_stagewise_layout_changes_nothing_for_ipopt(planar_solves):
    s, b = planar_solves["stagewise"], planar_solves["blocks"]
    assert abs(s.cost - b.cost) <= 1e-10 * abs(b.cost)
    assert abs(s.final_time - b.final_time) <= 1e-9
    assert s["state"].shape == b["state"].shape and s["control"].shape == b["control"].shape
    assert np.max(np.abs(s["state"] - b["state"])) < 1e-8
    for block in ("continuity", "initial", "terminal", "terminal:knee_rate"):
        assert np.max(np.abs(s[f"multiplier:{block}"] - b[f"multiplier:{block}"])) < 1e-8, block


def test_a_fatrop_failure_is_reported_as_failed():
    r = kickocp.solve(planar_config(solver="fatrop", max_iter=3))
    assert not r.solved and r.summary["status"] == "failed"
    assert "not converged" in r.summary["message"]


def test_a_warm_resolve_with_fatrop_matches_a_fresh_solve():
    solver = kickocp.DirectSolver(planar_config(solver="fatrop"))
    assert solver.solve().solved
    again = solver.solve(cost={"a": 1.1})
    changed = planar_config(solver="fatrop")
    changed["cost"]["a"] = 1.1
    fresh = kickocp.solve(changed)
    assert again.solved and fresh.solved
    assert abs(again.cost - fresh.cost) <= 1e-9 * abs(fresh.cost)


@pytest.mark.slow
def test_fatrop_on_the_roundhouse_kick_matches_ipopt():
    from kickocp.starts import torus_guess

    cfg = kickocp.load_config("configs/roundhouse_kick.toml")
    cfg["method"].update(name="ms", N=12)
    guess, _ = torus_guess(kickocp.build_spec(cfg))
    ipopt = kickocp.solve(cfg, guess=guess)
    cfg["solver"]["name"] = "fatrop"
    fatrop = kickocp.solve(cfg, guess=guess)
    assert fatrop.solved and ipopt.solved
    assert fatrop.summary["method_description"].startswith("multiple shooting, RKMK4")
    assert abs(fatrop.cost - ipopt.cost) <= 1e-8 * abs(ipopt.cost)
    assert abs(fatrop.final_time - ipopt.final_time) <= 1e-8
    assert fatrop.summary["max_unit_norm_error"] < 1e-12


@pytest.mark.parametrize("method,layout,message", [
    ("collocation", "auto", "solver.name = 'fatrop' needs multiple shooting"),
    ("ms", "blocks", "needs method.layout = 'stagewise'"),
])
def test_fatrop_with_another_transcription_is_refused(method, layout, message):
    cfg = planar_config(solver="fatrop", layout=layout)
    cfg["method"]["name"] = method
    with pytest.raises(ConfigError, match=message):
        kickocp.solve(cfg)


def test_a_stagewise_collocation_is_refused():
    cfg = planar_config(layout="stagewise")
    cfg["method"]["name"] = "collocation"
    with pytest.raises(ConfigError, match="applies to multiple shooting only"):
        kickocp.solve(cfg)


@pytest.mark.parametrize("extra,message", [
    ([], "solver.name = 'fatrop' needs multiple shooting"),  # the shipped config uses collocation
    (["--method", "ms", "--set", "solver.fatrop={no_such_option=1}"], "fatrop rejected the solver options"),
])
def test_cli_refuses_bad_fatrop_input_in_one_line(tmp_path, extra, message):
    p = subprocess.run([sys.executable, "-m", "kickocp", "solve", "--config", "configs/planar_front_kick.toml", "--N", "6",
                        "--set", "solver.name=fatrop", *extra, "--out", str(tmp_path / "r"), "-q"],
                       capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert message in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr


def test_fatrop_options_come_from_the_solver_section():
    cfg = kickocp.config.resolve(planar_config(solver="fatrop", tol=1e-9, max_iter=50, print_level=0))
    cfg["solver"]["fatrop"] = {"mu_init": 0.1}
    options = fatrop_options(cfg["solver"], [True, False])
    assert options["fatrop"] == {"tol": 1e-9, "max_iter": 50, "print_level": 0, "mu_init": 0.1}
    assert options["structure_detection"] == "auto" and options["equality"] == [True, False]


def test_nlp_stage_arguments_are_checked():
    with pytest.raises(ValueError, match="only apply to a stage-wise NLP"):
        NLP().variable("x", 2, 3, stages=[0, 1, 2])
    with pytest.raises(ValueError, match="one stage per column"):
        NLP(stagewise=True).variable("x", 2, 3)
    nlp = NLP(stagewise=True)
    x = nlp.variable("x", 1, 3, guess=[[1.0, 2.0, 3.0]], stages=[0, 1, 2])
    u = nlp.variable("u", 1, 2, guess=[[10.0, 20.0]], stages=[0, 1])
    nlp.equal("gap", x[:, 1:], x[:, :-1] + u, stages=[0, 1])
    nlp.constrain("start", x[:, 0] - 1, stages=[0])
    assert list(nlp.guess) == [1.0, 10.0, 2.0, 20.0, 3.0]  # x0, u0, x1, u1, x2
    assert list(nlp.constraints["gap"].index) == [0, 2] and list(nlp.constraints["start"].index) == [1]
    assert nlp.equality == [True, True, True]


@pytest.mark.slow
def test_the_indirect_warm_start_takes_fatrops_multipliers():
    """The costate estimate reads the continuity multipliers: fatrop's serve as well as Ipopt's."""
    results = {}
    for solver in ("ipopt", "fatrop"):
        cfg = planar_config(N=60, solver=solver)
        cfg["method"]["name"] = "indirect"
        cfg["indirect"]["direct"] = "ms"
        results[solver] = kickocp.solve(cfg)
    assert results["fatrop"].solved and results["ipopt"].solved
    assert abs(results["fatrop"].cost - results["ipopt"].cost) < 1e-10


def test_the_bench_fatrop_rows_run_on_tiny_N():
    from script_module import load_script

    bench = load_script("bench")
    rows = bench.fatrop_rows([6])
    assert rows[0]["fatrop"]["solved"] and rows[0]["ipopt"]["solved"]
    assert "| 6 |" in "\n".join(bench.fatrop_markdown(rows)) and "agree" in bench.fatrop_markdown(rows)[-1]


def test_fatrop_resolve_takes_a_bound_change():
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    cfg["method"].update(name="ms", N=20)
    cfg["solver"]["name"] = "fatrop"
    solver = kickocp.DirectSolver(cfg)
    solver.solve()
    tight = solver.solve(bounds={"final_time": [0.1, 2.3]})
    assert tight.solved and abs(tight.final_time - 2.3) < 1e-7
