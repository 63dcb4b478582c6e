"""A one-line progress display for long solves, fed by Ipopt's iteration callback."""

from __future__ import annotations

import sys
import time

import casadi as ca
import numpy as np


class IpoptProgress(ca.Callback):
    """Prints ``iter, objective, constraint violation`` on one line that rewrites itself.

    Attached as the nlpsol ``iteration_callback``; it only reads, never alters the iterate.
    """

    def __init__(self, nx: int, ng: int, np_: int, lbg, ubg, label: str = "", stream=None):
        super().__init__()
        self.nx, self.ng, self.np_ = nx, ng, np_
        self.lbg, self.ubg = np.asarray(lbg), np.asarray(ubg)
        self.label, self.stream = label, stream or sys.stderr
        self.iteration, self._t0, self._last = 0, time.perf_counter(), 0.0
        self.construct("kickocp_progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = {"x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng, "p": self.np_, "lam_p": self.np_}.get(
            ca.nlpsol_out(i), 1)
        return ca.Sparsity.dense(n, 1)

    def eval(self, arg):
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        violation = float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
        objective = float(arg[ca.nlpsol_out().index("f")])
        now = time.perf_counter()
        if now - self._last > 0.05:  # a terminal redraw per iteration would dominate tiny solves
            self.stream.write(f"\r  {self.label} iter {self.iteration:4d}  objective {objective:.8g}  "
                              f"violation {violation:.1e}  {now - self._t0:6.1f} s ")
            self.stream.flush()
            self._last = now
        self.iteration += 1
        return [0]

    def finish(self):
        self.stream.write("\r" + " " * 90 + "\r")
        self.stream.flush()
