"""Stage functions compiled to C once per machine (cached by the hash of their generated code), and
evaluated on preallocated buffers (:class:`Buffered`).

CasADi's own ``jit`` compiles again in every process (tens of seconds for the exact Hessian of
a stage at -O2, minutes on a loaded machine); a study's workers, the benchmark and repeated
runs would pay that each time. Here the C source is generated (cheap), hashed, and compiled
only if ``<cache>/<hash>.so`` is missing; the library is loaded with ``casadi.external``.
The cache is ``$KICKOCP_CACHE`` or ``~/.cache/kickocp/replan``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from ..schema import ConfigError

# -O1 as kickocp's solver.jit: -O2 took 470 s to compile the planar kick's exact-Hessian stage on
# the loaded 2-core machine, for little gain in a function dominated by straight-line arithmetic.
FLAGS = ("-O1",)


def cache_folder() -> Path:
    return Path(os.environ.get("KICKOCP_CACHE") or Path.home() / ".cache" / "kickocp" / "replan")


def compiled(functions: list[ca.Function], name: str) -> list[ca.Function]:
    """``functions`` as loaded from one shared library (compiled unless cached)."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise ConfigError("replan.jit = true needs a C compiler (cc or gcc) on the PATH")
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for fn in functions:
            gen.add(fn)
        gen.generate(tmp + os.sep)
        source = Path(tmp, f"{name}.c").read_bytes()
        key = hashlib.sha256(source + " ".join(FLAGS).encode()).hexdigest()[:20]
        folder = cache_folder()
        library = folder / f"{name}_{key}.so"
        if not library.exists():
            folder.mkdir(parents=True, exist_ok=True)
            partial = Path(tempfile.mkstemp(dir=folder, prefix=f".{library.name}.", suffix=".tmp")[1])
            try:
                subprocess.run([compiler, *FLAGS, "-fPIC", "-shared", str(Path(tmp, f"{name}.c")), "-o", str(partial),
                                "-lm"], check=True, capture_output=True)
                os.replace(partial, library)  # atomic: two processes compiling at once both end well
            finally:
                if partial.exists():
                    partial.unlink()
    return [ca.external(fn.name(), str(library)) for fn in functions]

