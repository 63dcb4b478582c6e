"""The torus SO(2) x SO(2) drawn in space, and curves of angles (α, β) on it (thesis Fig. 3.1)."""

from __future__ import annotations

import numpy as np

MAJOR, MINOR = 2.0, 0.8  # tube centre radius and tube radius of the drawn torus


def torus_point(alpha, beta, major: float = MAJOR, minor: float = MINOR):
    """Point of angles (α about the axis, β around the tube); both 2π-periodic."""
    alpha, beta = np.asarray(alpha, dtype=float), np.asarray(beta, dtype=float)
    ring = major + minor * np.cos(beta)
    return ring * np.cos(alpha), ring * np.sin(alpha), minor * np.sin(beta)


def draw_torus(ax, color, samples: int = 48):
    """A light surface with a coarse wireframe, so curves on it stay readable."""
    a, b = np.meshgrid(np.linspace(0, 2 * np.pi, samples), np.linspace(0, 2 * np.pi, samples // 2))
    x, y, z = torus_point(a, b)
    ax.plot_surface(x, y, z, color=color, alpha=0.18, linewidth=0, shade=False, rstride=1, cstride=1)
    ax.plot_wireframe(x, y, z, color=color, alpha=0.35, linewidth=0.3, rstride=4, cstride=4)
    ax.set_box_aspect((1, 1, 0.45))
    lim = MAJOR + MINOR
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-MINOR * 1.2, MINOR * 1.2))
    ax.set_axis_off()
    ax.view_init(elev=35, azim=-60)
    # Reference circles through the rest pose: the outer equator β = 0, the meridian α = 0.
    s = np.linspace(0, 2 * np.pi, 200)
    ax.plot(*torus_point(s, 0 * s), color="0.35", linestyle="--", linewidth=0.8, label=r"$\beta = 0$")
    ax.plot(*torus_point(0 * s, s), color="0.35", linestyle=":", linewidth=0.9, label=r"$\alpha = 0$")


ANGLE_NOTE = (r"$\alpha$ (hip angle, rad) runs around the torus's axis, "
              r"$\beta$ (knee angle, rad) around its tube")


def draw_curve(ax, alpha, beta, color, label=None, markers=True):
    """The curve (α(t), β(t)) on the torus; returns the line (its 3-D data are the points)."""
    x, y, z = torus_point(alpha, beta)
    (line,) = ax.plot(x, y, z, color=color, label=label, linewidth=2.0)
    if markers:
        ax.scatter([x[0]], [y[0]], [z[0]], color="#2e7d32", s=25, depthshade=False)
        ax.scatter([x[-1]], [y[-1]], [z[-1]], color="#c62828", s=25, marker="s", depthshade=False)
    return line
