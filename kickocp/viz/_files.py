"""Atomic writes of finished files (figures, pages) with ordinary permissions."""

from __future__ import annotations

import os
from pathlib import Path

from ..result import _atomic_write


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` atomically; mode 0666 minus the umask (mkstemp alone gives 0600)."""
    path = Path(path)
    _atomic_write(path, lambda fh: fh.write(data))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)
    return path
