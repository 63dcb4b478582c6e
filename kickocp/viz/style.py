"""One look for every figure: rc settings, colours, labels, and an Agg-only figure factory.

Figures are ``matplotlib.figure.Figure`` objects on an Agg canvas (no pyplot, no display, no
global figure registry). Units are those of the thesis parameters (Table 3.1), read as SI.
"""

from __future__ import annotations

from contextlib import contextmanager
from functools import wraps

import numpy as np

RC = {
    "font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
    "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6,
    "axes.spines.top": False, "axes.spines.right": False, "legend.frameon": False,
    "lines.linewidth": 1.6, "savefig.dpi": 150, "savefig.bbox": "tight", "figure.dpi": 100,
    "svg.hashsalt": "kickocp", "pdf.compression": 6,
}
COLORS = {"hip": "#3b6fb6", "knee": "#e07b24", "foot": "#c62828", "leg": "0.25",
          "target": "0.55", "torus": "#9aa7b8", "start": "#2e7d32", "end": "#c62828"}
CYCLE = ["#3b6fb6", "#e07b24", "#2e7d32", "#8e44ad", "#c62828", "#00838f", "#6d4c41"]
LABELS = {
    "t": "time $t$ [s]", "hip_angle": r"hip angle $\alpha$ [rad]", "knee_angle": r"knee angle $\beta$ [rad]",
    "H": "Hamiltonian $H$ [J]", "torque": "torque [N m]", "x": "$-e_1$ [m]", "z": "$e_3$ [m]",
}


@contextmanager
def style():
    import matplotlib

    with matplotlib.rc_context(RC):
        yield


def styled(make):
    """Decorator: build the figure inside :func:`style` so every artist gets the same rc."""
    @wraps(make)
    def wrapper(*args, **kwargs):
        with style():
            return make(*args, **kwargs)
    return wrapper


def new_figure(width: float = 6.4, height: float = 4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig, path, fmt: str, dpi: float | None = None):
    """Save atomically in format ``fmt`` (png, pdf, svg); ``dpi`` for raster output."""
    from io import BytesIO

    from ._files import write_bytes

    buffer = BytesIO()
    with style():
        metadata = {"Software": None} if fmt == "png" else ({"Creator": None, "Producer": None, "CreationDate": None} if fmt == "pdf" else {"Date": None})
        fig.savefig(buffer, format=fmt, metadata=metadata, dpi=dpi or RC["savefig.dpi"])
    return write_bytes(path, buffer.getvalue())


def status_note(fig, result):
    """A red title on a figure of an unconverged result."""
    if result.summary.get("status") not in ("solved", "simulated"):
        fig.suptitle(f"solver status: {result.summary.get('status')} (not a converged solution)", color="#c62828")


def control_series(result):
    """Times and values of each control as the transcription holds them.

    Collocation results hold controls at the collocation points (plotted as lines); a result
    with one control per interval is piecewise constant (plotted as steps).
    """
    t, tc = np.asarray(result["t"]), np.asarray(result["t_control"])
    u = np.asarray(result["control"]).reshape(len(tc), -1)
    steps = len(tc) == len(t) - 1
    return tc, u, steps
