"""Transcriptions of an optimal-control problem into an NLP; they know nothing about legs."""

from ._template import Trajectory, Transcription, guess_from_trajectory
from .collocation import Collocation
from .multiple_shooting import MultipleShooting

__all__ = ["Collocation", "MultipleShooting", "Trajectory", "Transcription", "guess_from_trajectory"]
