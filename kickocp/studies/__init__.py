"""Studies: parameter sweeps and multi-starts on Dask (docs/studies.md).

``kickocp.sweep(cfg, {"cost.a": [0.5, 1.0, 1.5]}, out="results/a")`` solves every point of the
grid on a Dask cluster (a local one by default), each warm-started from its neighbour along a
continuation forest fixed before the study runs, and writes ``study.csv``; the modules:
:mod:`.grid` (values, grid, forest), :mod:`.plan` (point configs, hashes, structures),
:mod:`.worker` (the tasks and the worker-local solver cache), :mod:`.engine` (the driver),
:mod:`.table` (study.csv / .parquet / .json), :mod:`.plot` (curve or heat map).
"""

import importlib

# Imported on first use: the CLI's parser reads this package's options without loading the solvers.
_LAZY = {"Study": ".engine", "open_client": ".engine", "sweep": ".engine", "Grid": ".grid", "parse_vary": ".grid"}

__all__ = ["Grid", "Study", "open_client", "parse_vary", "sweep"]


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
