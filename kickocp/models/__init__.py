"""Mechanical models: they describe G, V and H and derive their flows, nothing else."""

from ._mechanics import HamiltonianModel
from .leg import Leg, LegModel, LegParameters, SegmentParameters
from .planar import PlanarFrontKick
from .roundhouse import RoundhouseKick

__all__ = ["HamiltonianModel", "Leg", "LegModel", "LegParameters", "PlanarFrontKick", "SegmentParameters", "RoundhouseKick"]
