"""kickocp: optimal control of a two-joint kicking leg on Lie groups.

Public API::

    import kickocp
    cfg = kickocp.load_config("configs/planar_front_kick.toml")
    result = kickocp.solve(cfg)          # by method.name: collocation, ms (direct) or indirect
    result.save("results/front")         # summary.json + trajectory.npz, written atomically
    again = kickocp.load("results/front")
    kickocp.plot(again, "results/front/figures")            # the figures that apply, as PNG
    kickocp.animate(again, html="results/front/kick.html")  # one offline HTML file
    solver = kickocp.DirectSolver(cfg)   # built once: re-solve with new weights, warm-started
    first, second = solver.solve(), solver.solve(cost={"a": 1.1})
    study = kickocp.sweep(cfg, {"cost.a": "0.5:2.0:16"}, out="results/a")  # on Dask; study.csv

Every name is imported when first used, so ``import kickocp`` is cheap and reading, plotting,
animating a saved result never imports CasADi or the problem families (a result describes
itself: :mod:`kickocp.result`). The layers, low to high, each importing only those below, are
listed in tests/test_structure.py (``LAYERS``), which checks the code and README.md's
Architecture section against them.
"""

from __future__ import annotations

import importlib
import sys
import types

from ._version import __version__

# name -> module that defines it (imported on first use)
_LAZY = {
    "ConfigError": "kickocp.schema",
    "apply_override": "kickocp.config", "load_config": "kickocp.config", "resolve": "kickocp.config",
    "build_spec": "kickocp.config", "RunSpec": "kickocp.spec",
    "Result": "kickocp.result",
    "sweep": "kickocp.studies",
    "replan": "kickocp.replan",
}

__all__ = ["ConfigError", "DirectSolver", "Result", "RunSpec", "animate", "apply_override", "build_spec", "load",
           "load_config", "plot", "replan", "resolve", "solve", "sweep", "__version__"]


def solve(config=None, init=None, problem=None, guess=None, progress: bool = False):
    """Solve the kick of ``config`` (a config dict, resolved or not, or a :class:`RunSpec`) by its
    ``method.name`` and return a :class:`Result`: the config checked once, here, into a run spec
    (kickocp.config.build_spec), which every layer below takes. See :func:`kickocp.methods.solve`."""
    from .config import build_spec
    from .methods import solve as solve_by_method

    return solve_by_method(build_spec(config), init=init, problem=problem, guess=guess, progress=progress)


def load(directory):
    """The result saved in the folder ``directory`` (:meth:`Result.save`). A result of the
    previous layout is completed from its saved config (kickocp.legacy: that path alone imports
    the mechanics); a damaged folder raises ``kickocp.result.ResultFileError``."""
    from .result import load as load_result

    def upgrade(result):
        from .legacy import upgrade

        return upgrade(result)

    return load_result(directory, upgrade)


def _direct_solver():
    from .config import build_spec
    from .direct import DirectSolver as Built

    class DirectSolver(Built):
        __doc__ = Built.__doc__

        def __init__(self, config=None, *args, **kwargs):
            super().__init__(build_spec(config), *args, **kwargs)  # checked once, here, into a run spec

    DirectSolver.__module__ = __name__
    return DirectSolver


def plot(result, out, formats=("png",), dpi: int | None = None) -> list:
    """Write every figure that applies to ``result`` (a :class:`Result`, e.g. from :func:`load`)
    into the folder ``out``, one file per figure and format (``png``, ``pdf``, ``svg``); returns
    the paths written. The same figures as ``kickocp plot RESULT_DIR --out OUT``."""
    from .viz.figures import plot_results

    return plot_results([result], [result.summary.get("problem", "result")], out, tuple(formats), announce=lambda _: None,
                        dpi=dpi)


def animate(result, html=None, speed: float = 1.0):
    """The kick of ``result`` as a looping 3-D animation: with ``html`` a path, one HTML file
    that plays offline (returned); without, a live meshcat viewer served until Ctrl-C. The same
    as ``kickocp animate RESULT_DIR [--html FILE]``."""
    from .viz.animation import export_html, serve

    if html is not None:
        return export_html(result, html, speed)
    return serve(result, speed)


def __getattr__(name):
    if name == "DirectSolver":  # the direct method's solver, its config checked here into a run spec
        value = globals()[name] = _direct_solver()
        return value
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'kickocp' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | {"DirectSolver"})


class _Package(types.ModuleType):
    # Importing the package kickocp.replan (the re-planning modules) binds the package's
    # ``replan`` to it; ``kickocp.replan`` stays the function (the package is
    # sys.modules["kickocp.replan"], reached by ``from kickocp.replan import ...``).
    def __setattr__(self, name, value):
        if name == "replan" and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
