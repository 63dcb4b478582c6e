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

CasADi brings its own OpenBLAS (``libcasadi-tp-openblas``, pthreads), loaded with its Ipopt
plugin for MUMPS' dense kernels, after the command has set its limits, and under a name
threadpoolctl does not know. It reads its thread count from ``OPENBLAS_NUM_THREADS`` when it
loads, so :func:`limit_process` sets that variable as well (the command's process and the Dask
workers, which call it first), and a threadpoolctl controller class for it
(:func:`_threadpoolctl`) makes threadpoolctl see and limit the library once it is loaded.
Measured: a ``kickocp solve`` (planar, N = 60) ran one such worker thread per core, which waits
for a core beside any busy process.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from functools import lru_cache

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
        _controller = _threadpoolctl().ThreadpoolController()
    return _controller


@lru_cache(maxsize=None)
def _threadpoolctl():
    """threadpoolctl, imported on first use, with CasADi's OpenBLAS registered: the same library
    and symbols as OpenBLAS under another file name."""
    import threadpoolctl

    class CasadiOpenBLAS(threadpoolctl.OpenBLASController):
        filename_prefixes = ("libcasadi-tp-openblas",)

    threadpoolctl.register(CasadiOpenBLAS)
    return threadpoolctl


@contextmanager
def blas_threads(limit: int | None = None):
    """BLAS on ``limit`` threads (default :func:`thread_count`) inside the block; as before after it."""
    with _blas().limit(limits=limit or thread_count(), user_api="blas"):
        yield


def limit_process(limit: int | None = None):
    """BLAS on ``limit`` threads (default :func:`thread_count`) from now on, in this process, also
    in BLAS libraries loaded later (``OPENBLAS_NUM_THREADS``: CasADi's, with its Ipopt plugin)."""
    count = limit or thread_count()
    os.environ["OPENBLAS_NUM_THREADS"] = str(count)
    return _blas().limit(limits=count, user_api="blas")


def current_limit() -> int | None:
    """The BLAS libraries' thread count now (the largest, if several): what the tests check."""
    counts = [info["num_threads"] for info in _threadpoolctl().threadpool_info() if info.get("user_api") == "blas"]
    return max(counts) if counts else None
