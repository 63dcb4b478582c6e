"""The kicks as optimal-control problems: the only package that knows both legs and OCPs.

Each kick is a function ``resolved config -> OptimalControlProblem`` registered in
:data:`PROBLEMS` under the config's ``problem`` name, and its mechanical model (for the
simulator, which needs the Hamiltonian, the power and the group structure, not an OCP) a
function ``resolved config -> HamiltonianModel`` registered in :data:`MODELS` under the same name.
"""

from __future__ import annotations

from ..config import ConfigError
from ..models import HamiltonianModel
from ..problem import OptimalControlProblem
from .athlete import athlete_kick
from .athlete_limits import build_model as build_athlete_model
from .front import build_model as build_planar_model
from .front import planar_front_kick
from .roundhouse import build_model as build_roundhouse_model
from .roundhouse import roundhouse_kick

PROBLEMS = {"planar_front_kick": planar_front_kick, "roundhouse_kick": roundhouse_kick,
            "athlete_front_kick": athlete_kick, "athlete_roundhouse_kick": athlete_kick}
MODELS = {"planar_front_kick": build_planar_model, "roundhouse_kick": build_roundhouse_model,
          "athlete_front_kick": build_athlete_model, "athlete_roundhouse_kick": build_athlete_model}


def _registered(registry: dict, cfg: dict, what: str):
    try:
        return registry[cfg["problem"]]
    except KeyError:
        raise ConfigError(f"no {what} registered for problem {cfg['problem']!r} (known: {', '.join(registry)})") from None


def build_problem(cfg: dict) -> OptimalControlProblem:
    return _registered(PROBLEMS, cfg, "optimal-control problem")(cfg)


def build_model(cfg: dict) -> HamiltonianModel:
    return _registered(MODELS, cfg, "model")(cfg)
