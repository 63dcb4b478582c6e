"""kickocp: optimal control of a two-joint kicking leg on Lie groups.

Public API::

    import kickocp
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    result = kickocp.solve(cfg)          # by method.name: collocation, ms (direct) or indirect
    result.save("results/front")         # summary.json + trajectory.npz, written atomically
    again = kickocp.load("results/front")
    solver = kickocp.DirectSolver(cfg)   # built once: re-solve with new weights, warm-started
    first, second = solver.solve(), solver.solve(cost={"a": 1.1})
    study = kickocp.sweep(cfg, {"cost.a": "0.5:2.0:16"}, out="results/a")  # on Dask; study.csv

Layers, low to high, each importing only those below (tests/test_structure.py checks it):
:mod:`kickocp.schema` and :mod:`kickocp.lie`, :mod:`kickocp.models` (mechanics),
:mod:`kickocp.problem`, :mod:`kickocp.integrators`, :mod:`kickocp.nlp`,
:mod:`kickocp.transcriptions` (NLPs), :mod:`kickocp.kicks` (problem families),
:mod:`kickocp.config`, :mod:`kickocp.result`, :mod:`kickocp.solve` (the direct method),
:mod:`kickocp.indirect`, :mod:`kickocp.simulate`, :mod:`kickocp.methods` (``method.name`` ->
solver), :mod:`kickocp.starts`, :mod:`kickocp.report`, :mod:`kickocp.viz`, :mod:`kickocp.cli`.
"""

from ._version import __version__  # noqa: E402
from .config import ConfigError, apply_override, load_config, resolve  # noqa: E402
from .result import Result, load  # noqa: E402
from .solve import DirectSolver  # noqa: E402
from .methods import solve  # noqa: E402  (after .solve: the function, not the module)
from .studies import sweep  # noqa: E402  (parameter sweeps on Dask: docs/studies.md)

__all__ = ["ConfigError", "DirectSolver", "Result", "apply_override", "load", "load_config", "resolve", "solve", "sweep", "__version__"]
