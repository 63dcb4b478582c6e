"""What every integrator declares, and the error a failed step raises."""

from __future__ import annotations

import numpy as np

# What an integrator can be used for (its ``uses``):
#   "simulate"  forward simulation of a model (``simulate.integrator``; a :class:`Stepper`)
#   "indirect"  the extremal flow and its variational equations (``indirect.integrator``)
#   "interval"  the interval map of a multiple-shooting transcription (symbolic, in the NLP)
#   "reference" the yardstick of the defect check (:class:`ReferenceIntegrator`)
USES = ("simulate", "indirect", "interval", "reference")


class Integrator:
    """An integration scheme: its name, its order, and whether it keeps the state on the group.

    ``order`` is the global order in the step (``None`` for an adaptive method, whose accuracy
    its tolerance sets); ``preserves_group`` says that unit quaternions stay unit to rounding
    without a projection (a quadratic invariant kept exactly, or steps taken in a chart).
    """

    name: str
    order: int | None
    preserves_group: bool = False
    uses: frozenset[str] = frozenset()

    def describe(self) -> str:
        return self.name


class SteppingError(RuntimeError):
    """A step could not be taken; ``states`` holds the trajectory up to the failure."""

    def __init__(self, message: str, states: np.ndarray):
        super().__init__(message)
        self.states = states
