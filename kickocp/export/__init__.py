"""Exports of kickocp results to other tools (OpenSim: :func:`to_opensim`, docs/opensim.md)."""

from .opensim import to_opensim

__all__ = ["to_opensim"]
