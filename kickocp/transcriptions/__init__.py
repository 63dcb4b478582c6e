"""Transcriptions of an optimal-control problem into an NLP; they know nothing about legs.

Adding a transcription: a :class:`Transcription` subclass in a module here (``add_dynamics`` and
``control_basis``; its interval integrator from :mod:`kickocp.integrators`), and its choice in
:func:`make_transcription` (``_choice.py``; a new ``method.name`` goes in :data:`DIRECT_METHODS`).
"""

from ._choice import DIRECT_METHODS, make_transcription
from ._template import Trajectory, Transcription, guess_from_trajectory
from .collocation import Collocation
from .lie_group import LieCollocation, LieMultipleShooting, RotorChart
from .multiple_shooting import MultipleShooting
from .stagewise import StagewiseLieMultipleShooting, StagewiseMultipleShooting

__all__ = ["DIRECT_METHODS", "Collocation", "LieCollocation", "LieMultipleShooting", "MultipleShooting", "RotorChart",
           "StagewiseLieMultipleShooting", "StagewiseMultipleShooting", "Trajectory", "Transcription",
           "guess_from_trajectory", "make_transcription"]
