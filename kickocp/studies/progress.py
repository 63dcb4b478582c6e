"""The study's progress line on stderr: done, failed, running, elapsed, estimated time left."""

from __future__ import annotations

import sys
import time


class StudyProgress:
    """Rewrites one line of ``stream``; silent unless ``stream`` is a terminal (or ``force``)."""

    def __init__(self, total: int, skipped: int = 0, stream=None, force: bool = False):
        self.stream = stream or sys.stderr
        self.active = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self.total, self.skipped = total, skipped
        self.t0 = time.perf_counter()
        self.done = self.failed = 0

    def line(self, running: int) -> str:
        elapsed = time.perf_counter() - self.t0
        finished = self.done + self.failed
        left = self.total - self.skipped - finished
        eta = f"~{elapsed / finished * left:.0f} s left" if finished else "estimating"
        resumed = f" ({self.skipped} from before)" if self.skipped else ""
        return (f"  study: {self.skipped + finished}/{self.total} done{resumed}, {self.failed} failed, "
                f"{running} running, {elapsed:.1f} s elapsed, {eta}")

    def update(self, running: int, solved: bool | None = None):
        if solved is True:
            self.done += 1
        elif solved is False:
            self.failed += 1
        if self.active:
            self.stream.write("\r" + self.line(running).ljust(100))
            self.stream.flush()

    def finish(self):
        if self.active:
            self.stream.write("\r" + " " * 100 + "\r")
            self.stream.flush()
