"""Acceptance checks shared by the planar and roundhouse indirect tests (issue 4's bar)."""


def assert_shooting_converged(result):
    s = result.summary
    assert result.status == "solved", s["message"]
    assert s["shooting_residual"] < 1e-10
    assert s["boundary_residual"] < 1e-10
    assert s["max_hamiltonian"] < 1e-8
    assert s["newton_iterations"] <= 15
    assert s["bound_violation"] == 0.0  # no bound crossed on the whole fine grid
