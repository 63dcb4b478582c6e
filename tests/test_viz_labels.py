"""The kick diagram reads as a reader wants (issue: forward / lateral / up, not -e1/e2/e3) and its
figure title clears the panel titles."""

from __future__ import annotations

from kickocp import load
from kickocp.viz.figures import kick3d_figure, kick_diagram
from kickocp.viz.kinematics import track_from_result


def test_the_spatial_kick_diagram_axes_and_titles(roundhouse_dir):
    fig = kick_diagram(load(roundhouse_dir))
    labels = [(ax.get_title(), ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes]
    assert labels == [("side view", "forward [m]", "up [m]"), ("front view", "lateral (+ right) [m]", "up [m]"),
                      ("top view", "forward [m]", "lateral (+ left) [m]")]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)
    assert not any(ax.title.get_window_extent(renderer).overlaps(title) for ax in fig.axes)


def test_the_planar_diagram_and_the_3d_figure_name_their_axes(planar_dir, roundhouse_dir):
    ax = kick_diagram(load(planar_dir)).axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("forward [m]", "up [m]")
    ax3 = kick3d_figure(track_from_result(load(roundhouse_dir))).axes[0]
    assert (ax3.get_xlabel(), ax3.get_ylabel(), ax3.get_zlabel()) == ("backward [m]", "lateral (+ right) [m]", "up [m]")
