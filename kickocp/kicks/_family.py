"""A problem family: its config sections and its builders, registered in :data:`kickocp.kicks.PROBLEMS`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Family:
    """``sections``: the config sections (``{section: {key: Key}}``) this family reads besides
    the shared ones of :mod:`kickocp.config`; a key outside them is refused. ``build_problem``
    and ``build_model`` take the resolved config."""

    name: str
    sections: dict
    build_problem: Callable
    build_model: Callable
    description: str = ""
