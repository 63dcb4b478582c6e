"""BLAS threads: kickocp's dense linear algebra runs on as many threads as it is given.

OpenBLAS (numpy's) starts one thread per core. On small matrices that buys nothing, and beside
any other busy process the threads fight for the cores: the dense second-order certificate took
0.96-2.8 s instead of 0.15 s with one other process on 2 cores (issue 19). kickocp's own numpy
work therefore runs on ``KICKOCP_BLAS_THREADS`` threads (environment variable, default 1),
limited with threadpoolctl where it runs (the certificate: :func:`blas_threads`), for the
``kickocp`` command's whole process (:func:`limit_process`, at its entry), and in every Dask
worker of a study (one per core, single-threaded: one BLAS thread each, their share).
Importing kickocp changes nothing: a program that imports it keeps its own setting outside the
certificate.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

ENVIRONMENT = "KICKOCP_BLAS_THREADS"
DEFAULT = 1
_controller = None  # threadpoolctl's view of the loaded BLAS libraries, found once (about 1 ms)


def thread_count() -> int:
    """``KICKOCP_BLAS_THREADS`` (a positive integer), or the default 1."""
    text = os.environ.get(ENVIRONMENT, "").strip()
    if not text:
        return DEFAULT
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        from .schema import ConfigError

        raise ConfigError(f"{ENVIRONMENT} = {text!r}: expected a positive whole number of BLAS threads")
    return value


def _blas():
    global _controller
    if _controller is None:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


@contextmanager
def blas_threads(limit: int | None = None):
    """BLAS on ``limit`` threads (default :func:`thread_count`) inside the block; as before after it."""
    with _blas().limit(limits=limit or thread_count(), user_api="blas"):
        yield


def limit_process(limit: int | None = None):
    """BLAS on ``limit`` threads (default :func:`thread_count`) from now on, in this process."""
    return _blas().limit(limits=limit or thread_count(), user_api="blas")


def current_limit() -> int | None:
    """The BLAS libraries' thread count now (the largest, if several): what the tests check."""
    from threadpoolctl import threadpool_info

    counts = [info["num_threads"] for info in threadpool_info() if info.get("user_api") == "blas"]
    return max(counts) if counts else None
