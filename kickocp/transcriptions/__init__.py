"""Transcriptions of an optimal-control problem into an NLP; they know nothing about legs."""

from ._template import Trajectory, Transcription, guess_from_trajectory
from .collocation import Collocation
from .lie_group import LieCollocation, LieMultipleShooting, RotorChart
from .multiple_shooting import MultipleShooting
from .stagewise import StagewiseLieMultipleShooting, StagewiseMultipleShooting

__all__ = ["Collocation", "LieCollocation", "LieMultipleShooting", "MultipleShooting", "RotorChart", "StagewiseLieMultipleShooting", "StagewiseMultipleShooting", "Trajectory", "Transcription", "guess_from_trajectory"]
