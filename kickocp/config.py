"""TOML configuration: the schema, defaults, validation and ``--set`` overrides.

A config is validated before anything is built: every key must be known, every value of the
right type and range. The schema is the shared sections below (:data:`SCHEMA`: the method, the
indirect method, the simulation, the solver) plus the sections of the config's problem family
(:data:`kickocp.kicks.PROBLEMS`), so ``problem`` decides which keys exist: a key of another
family (``[target]`` for the planar kick) is refused with one line saying so. Problems raise
:class:`ConfigError` with one line that names the key, which the CLI prints and exits with code 2.
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path
from typing import Any

from .integrators import choices as _integrator_choices
from .kicks import PROBLEMS
from .schema import ConfigError, Key, defaults, lookup, merge, non_negative, one_of, positive
from .schema import DIRECT_METHODS, METHODS  # noqa: F401  (METHODS: kickocp.methods.METHODS solves each)
from .spec import RunSpec

SOLVERS = ("ipopt", "fatrop")
INTEGRATORS = _integrator_choices("simulate")  # the registry's, kickocp.integrators.INTEGRATORS
DEFAULT_PROBLEM = "planar_front_kick"
_positive, _non_negative, _one_of = positive, non_negative, one_of


def _mesh_size(v):
    # Measured, planar Radau-3: about 65 kB and 10 ms of building and solving per interval
    # (N = 8000: 0.5 GB, 77 s); N = 1e7 ended in std::bad_alloc after gigabytes.
    return _positive(v) or (None if v <= 100_000 else "must be at most 100000 (about 6 GB to solve at that N)")


def _registered(v):
    return None if v in PROBLEMS else f"must be one of {', '.join(map(repr, PROBLEMS))}"


# The sections every problem shares; a family's own sections come from kickocp.kicks.PROBLEMS.
SCHEMA: dict[str, Any] = {
    "problem": Key("str", DEFAULT_PROBLEM, _registered, "which kick (a registered problem family)"),
    "method": {
        "name": Key("str", "collocation", _one_of(*METHODS)),
        "N": Key("int", 60, _mesh_size),
        "scheme": Key("str", "radau", _one_of("radau", "legendre")),
        "degree": Key("int", 3, lambda v: None if 1 <= v <= 5 else "must be from 1 to 5"),
        "substeps": Key("int", 4, _positive),
        "controls": Key("str", "points", _one_of("points", "intervals"),
                        "collocation controls at the collocation points, or one per interval"),
        "layout": Key("str", "auto", _one_of("auto", "blocks", "stagewise"),
                      "ms only: NLP ordered block by block, or stage by stage (fatrop's layout; auto: stagewise for fatrop)"),
        "refine_from": Key("int", 30, _non_negative,
                           "when N is at least 4x this, solve at this N first and start from that solution (0: never)"),
    },
    "indirect": {  # Pontryagin shooting (docs/indirect.md); used when method.name = "indirect"
        "direct": Key("str", "collocation", _one_of(*DIRECT_METHODS), "transcription of the warm-start solve"),
        "nodes": Key("int", 1, _positive, "shooting segments: 1 = single shooting"),
        "tolerance": Key("float", 1e-11, _positive, "Newton stops when max |residual| <= tolerance"),
        "max_newton": Key("int", 30, _positive, "Newton iteration limit"),
        "integrator": Key("str", "gbs", _one_of(*_integrator_choices("indirect")), "order-12 extrapolation (fixed steps) or CVODES"),
        "steps": Key("int", 50, _positive, "gbs: macro steps over [0, t1], shared by the segments"),
        "integrator_tol": Key("float", 1e-14, _positive, "cvodes: abstol = reltol (Adams)"),
        "dense_points": Key("int", 2000, _positive, "fine grid for max |H(t)| and the saved trajectory"),
    },
    "simulate": {
        "t_end": Key("float", 10.0, _positive, "length of the simulated horizon [0, t_end]"),
        "step": Key("float", 0.01, _positive, "largest time step (steps are equal within each torque segment)"),
        "integrator": Key("str", "gauss6", _one_of(*INTEGRATORS)),
        "tolerance": Key("float", 1e-12, _positive, "relative and absolute tolerance of cvodes"),
        "initial_configuration": Key("vector", [], None,
                                     "configuration coordinates at t = 0 (empty: the rest pose; quaternions are normalised)"),
        "initial_momentum": Key("vector", [], None, "body-frame momenta at t = 0 (empty: at rest)"),
        "constant_torque": Key("vector", [], None, "a constant torque for the whole run (empty: zero torque)"),
    },
    "verify": {  # what "solved" is checked against (kickocp.verify, docs/direct.md "What solved guarantees")
        "max_defect": Key("float", 5e-4, _positive, "largest node gap to a tight CVODES integration of its interval"),
        "start_max_defect": Key("float", 1e-3, _positive, "the same for the coarse solve a fine solve starts from (method.refine_from)"),
        "boundary_residual": Key("float", 1e-8, _positive, "largest residual of the start and end sets"),
        "constraint_tol": Key("float", 1e-7, _positive,
                              "bounds and inequalities on the returned variables, relative to max(1, |bound|)"),
        "path_tol": Key("float", 1e-2, _positive,
                         "path constraints and state bounds sampled between the nodes (relative, as constraint_tol)"),
        "second_order": Key("bool", True, None, "compute the second-order certificate (and escape saddles)"),
        "active_tol": Key("float", 1e-6, _positive, "a constraint is active within this of its bound with a multiplier above it"),
        "curvature_tol": Key("float", 1e-8, _positive, "eigenvalues within this of 0 (relative to the largest) are zero"),
        "max_escapes": Key("int", 3, _non_negative, "saddle escapes before giving up (0: none)"),
        "escape_step": Key("float", 0.3, _positive, "escape step: largest change of any variable along the negative-curvature direction"),
    },
    "mesh": {  # converged solves (kickocp.mesh_levels, docs/direct.md "Converged solves")
        "refine": Key("bool", False, None, "solve on finer meshes until the discretisation error is below mesh.tolerance"),
        "tolerance": Key("float", 1e-3, _positive, "relative discretisation error of the cost and each headline figure"),
        "factor": Key("int", 2, lambda v: None if 2 <= v <= 4 else "must be from 2 to 4", "N grows by this factor per level"),
        "max_N": Key("int", 640, _mesh_size, "the finest mesh tried"),
        "coarse_max_defect": Key("float", 1e-2, _positive,
                                 "largest node defect of a coarser level (a start and an error-estimate point, not the answer)"),
        "defect_margin": Key("float", 0.5, lambda v: None if 0 < v <= 1 else "must be in (0, 1]",
                             "the finest level's node defect at most this fraction of verify.max_defect (else refine on)"),
        "cross_check": Key("bool", True, None, "collocation: the finest level re-solved with the other control parametrisation, "
                           "each error bar at least the difference (docs/direct.md \"Converged solves\")"),
    },
    "sweep": {  # kickocp sweep (docs/studies.md); a solve ignores this section
        "vary": Key("table", {}, None, "key -> 'lo:hi:n', 'v1,v2,...' or a list: the grid's axes"),
        "points": Key("table", {}, None, "instead of a grid: keys = [...], values = [[...], ...]"),
        "roots": Key("int", 0, _non_negative, "cold-solved roots of the continuation forest (0: one per 8 points)"),
        "workers": Key("int", 0, _non_negative, "worker processes of the local cluster (0: one per core)"),
        "scheduler": Key("str", "", None, "tcp://HOST:PORT of a running Dask scheduler ('': a local cluster)"),
        "starts": Key("int", 0, _non_negative, "K > 0: solve each point from K deterministic starts (kickocp.starts)"),
        "seed": Key("int", 0, _non_negative, "seed of the starts' perturbations"),
    },
    "replan": {  # kickocp replan (docs/replan.md): closed-loop re-planning of an athlete kick; a solve ignores it
        "period": Key("float", 0.005, _positive, "controller period in s (torques held over it)"),
        "N": Key("int", 20, _mesh_size, "intervals of the re-planning NLP over the remaining time"),
        "substeps": Key("int", 2, _positive, "RK4 steps per interval of the re-planning NLP"),
        "hessian": Key("str", "gauss_newton", _one_of("exact", "gauss_newton"),
                       "the QP's Hessian: without the dynamics' and the strength rows' curvature (measured more robust), or the Lagrangian's"),
        "regularisation": Key("float", 1e-8, _positive, "eigenvalue floor of each stage block of the QP's Hessian"),
        "limit_margin": Key("float", 0.005, _non_negative,
                            "the strength rows planned this far inside the limit (torque over T0): one SQP step is exact to first order"),
        "project_torque": Key("bool", True, None,
                              "clip the torque sent onto the strength envelope along the model's prediction of the hold (docs/replan.md)"),
        "soften": Key("bool", True, None,
                      "re-solve a QP HPIPM leaves unusable (not finite, time outside its window) with the terminal set softened"),
        "miss_weight": Key("float", 1e5, _positive,
                           "per m², the miss's weight when an unsolvable QP is re-solved with the terminal set softened"),
        "qp_solver": Key("str", "hpipm", _one_of("hpipm", "qrqp"), "QP solver of the real-time iteration"),
        "hpipm_mode": Key("str", "robust", _one_of("speed_abs", "speed", "balance", "robust"),
                          "HPIPM's mode (speed: front kick 3.8 ms p99; robust: the roundhouse's QPs, which speed stops short on)"),
        "hpipm": Key("table", {}, None, "further HPIPM options (tol_stat, tol_comp, mu0, iter_max, ...), passed through verbatim"),
        "jit": Key("bool", False, None, "compile the stage functions to C (a C compiler; seconds to build, ~10x faster)"),
        "target_motion": Key("str", "jump", _one_of("jump", "constant_velocity", "random", "csv")),
        "jump_time": Key("float", 0.2, _non_negative, "jump: when the target moves, s"),
        "jump_offset": Key("vector", [0.0, 0.0, 0.1], lambda v: None if len(v) == 3 else "must be 3 numbers", "jump: by how much, m"),
        "velocity": Key("vector", [0.0, 0.0, 0.0], lambda v: None if len(v) == 3 else "must be 3 numbers", "constant_velocity: m/s"),
        "ou_sigma": Key("vector", [0.03, 0.0, 0.03], lambda v: None if len(v) == 3 and min(v) >= 0 else "must be 3 numbers >= 0",
                        "random: stationary standard deviation per coordinate, m (ou_state = velocity: m/s)"),
        "ou_state": Key("str", "position", _one_of("position", "velocity"),
                        "random: the OU process is the target's position (rough path) or its velocity (the position its integral)"),
        "ou_time": Key("float", 0.1, _positive, "random: correlation time, s"),
        "predict": Key("str", "none", _one_of("none", "ou_mean", "velocity"),
                       "where the controller aims: the target now, the OU model's conditional mean at the planned impact, or the latest velocity extrapolated"),
        "aim_margin": Key("float", 0.005, _non_negative,
                          "the aim (the predicted target) moved this far inside the leg's workspace when it lies outside, m"),
        "time_reserve": Key("float", 0.0, _non_negative,
                            "plans impact this long before the time budget's end (s) until the reserve is released"),
        "reserve_release": Key("float", 0.1, _non_negative,
                               "the time reserve is released once a plan's remaining time is at most this, s"),
        "seed": Key("int", 0, _non_negative, "random: seed of the target path (and of the torque noise)"),
        "target_csv": Key("str", "", None, "csv: file of t, x, y, z lines (s, m)"),
        "torque_noise": Key("float", 0.0, _non_negative, "standard deviation of the applied torque noise, fraction of T0"),
        "sensing_delay": Key("float", 0.0, _non_negative, "the state measured this long ago, s (a multiple of the period)"),
        "hit_radius": Key("float", 0.02, _positive, "a hit: the toe this close to the target at impact, m"),
        "plant_integrator": Key("str", "cvodes", _one_of(*INTEGRATORS), "the plant's integrator"),
        "plant_step": Key("float", 0.001, _positive, "the plant's largest step, s (cvodes: output grid)"),
        "baselines": Key("bool", True, None, "also run the open loop and the full Ipopt re-solve"),
        "runs": Key("int", 0, _non_negative, "study: seeded target paths (0: one run)"),
        "workers": Key("int", 0, _non_negative, "study: worker processes (0: one per core)"),
    },
    "solver": {
        "name": Key("str", "ipopt", _one_of(*SOLVERS), "NLP solver: ipopt, or fatrop (multiple shooting only)"),
        "max_iter": Key("int", 1000, _positive),
        "tol": Key("float", 1e-10, _positive),
        "print_level": Key("int", 0, lambda v: None if 0 <= v <= 12 else "must be from 0 to 12"),
        "ipopt": Key("table", {}, None, "further Ipopt options, passed through verbatim"),
        "fatrop": Key("table", {}, None, "further fatrop options, passed through verbatim"),
        "jit": Key("bool", False, None, "compile the NLP's functions to C (needs a C compiler; slow to build)"),
        "threads": Key("int", 1, _positive, "threads for the interval-by-interval derivatives (same results; pays for multiple shooting)"),
    },
}


def schema_for(problem: str) -> dict:
    """The full schema of a config whose ``problem`` is ``problem``: shared plus the family's."""
    shared = {k: v for k, v in SCHEMA.items() if k != "problem"}
    return {"problem": SCHEMA["problem"], **PROBLEMS[problem].sections, **shared}


def _elsewhere(problem: str):
    """For an unknown key: the other families that have it, so the message says why it is refused."""

    def where(dotted: str) -> str:
        owners = [name for name in PROBLEMS if name != problem and lookup(schema_for(name), dotted) is not None]
        return f"does not apply to problem {problem!r} (only to {', '.join(owners)})" if owners else ""

    return where


def _checked_problem(value) -> str:
    out = {"problem": DEFAULT_PROBLEM}
    merge("", {"problem": SCHEMA["problem"]}, {"problem": value}, out)
    return out["problem"]


def resolve(given: dict | None = None) -> dict:
    """Validate ``given`` against the schema of its problem and fill in every default."""
    given = {} if given is None else given
    if isinstance(given, RunSpec):  # checked when it was made
        return given.to_dict()
    if not isinstance(given, dict):
        merge("", {}, given, {})  # refused: says what a config is
    problem = _checked_problem(given.get("problem", DEFAULT_PROBLEM))
    schema = schema_for(problem)
    out = defaults(schema)
    merge("", schema, given, out, _elsewhere(problem))
    return out


def load_config(path) -> dict:
    """Read and resolve a TOML config file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {path} is not UTF-8 text (byte {exc.start}): TOML files are") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
    return resolve(data)


def with_values(config: dict, changes: dict[str, dict], resolved: bool = False) -> dict:
    """``config`` with ``{section: {key: value}}`` merged in, validated like a config file
    (``resolved``: ``config`` is known to be resolved, so only the changes are checked)."""
    plain = {section: ({key: (value.tolist() if hasattr(value, "tolist") else value) for key, value in values.items()}
                       if isinstance(values, dict) else values)  # not a table: merge says so
             for section, values in changes.items()}  # numpy scalars and arrays count as numbers and lists
    return _changed(config, plain, resolved)


def apply_override(config: dict, assignment: str, resolved: bool = False) -> dict:
    """Apply one ``section.key=VALUE`` (VALUE in TOML syntax) and re-validate (``resolved``:
    ``config`` is known to be resolved, so only the change is checked)."""
    if not isinstance(assignment, str) or "=" not in assignment:
        raise ConfigError(f"--set expects section.key=VALUE, got {assignment!r}")
    dotted, raw = (part.strip() for part in assignment.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        # A bare word is taken as a string, so --set method.name=ms works without quotes.
        value = raw
    keys = dotted.split(".")
    tree: dict = {}
    node = tree
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value
    return _changed(config, tree, resolved)


def _changed(config: dict, tree: dict, resolved: bool = False) -> dict:
    """``config`` (resolved) with the nested ``tree`` of changes; a changed ``problem`` first
    moves the config to that family's schema (:func:`for_problem`). ``resolved``: ``config``
    is known to be resolved (a run spec's dict), so it is not validated again, only the changes."""
    config = config if resolved else resolve(config)
    if isinstance(tree, dict) and "problem" in tree:
        config = for_problem(config, _checked_problem(tree["problem"]))
        tree = {k: v for k, v in tree.items() if k != "problem"}
    problem = config["problem"]
    merged = copy.deepcopy(config)
    merge("", schema_for(problem), tree, merged, _elsewhere(problem))
    return merged


def _same(a, b) -> bool:
    """Equal, numbers to rounding (1e-12 relative): a TOML file's sqrt(0.5) is 1/sqrt(2) + 1 ulp."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    return a == b


def for_problem(config: dict, problem: str, drop_own: bool = False) -> dict:
    """A resolved ``config`` moved to another problem family: the shared and common keys kept,
    the new family's own keys at their defaults, the old family's own keys dropped where they
    are at its defaults (a key set to anything else is refused, as it would silently vanish,
    unless ``drop_own`` says to drop them whatever their values)."""
    config = resolve(config)
    old = config["problem"]
    if problem == old:
        return config
    new_schema, old_defaults = schema_for(problem), defaults(schema_for(old))
    kept: dict = {"problem": problem}
    for section, values in config.items():
        if section == "problem":
            continue
        if section not in new_schema:
            if not _same(values, old_defaults.get(section)) and not drop_own:
                raise ConfigError(f"config section [{section}] does not apply to problem {problem!r} "
                                  f"(only to {old}); remove it to switch problems")
            continue
        kept[section] = {}
        for key, value in values.items():
            if key in new_schema[section]:
                kept[section][key] = value
            elif not _same(value, old_defaults[section].get(key)) and not drop_own:
                raise ConfigError(f"config key '{section}.{key}' = {value!r} does not apply to problem {problem!r} "
                                  f"(only to {old}); remove it to switch problems")
    return resolve(kept)


# Keys of the flat schema of earlier versions (every section in every config) that a family no
# longer has: a result saved then carries them at values that had no effect on it (the planar
# kick refused a non-default [target] and ignored guess.thigh_twist; the roundhouse kick refused
# finite bounds.hip_angle and path.hip_rate). None: the whole section.
_LEGACY_KEYS: dict[str, tuple | None] = {"target": None, "path": None, "bounds": ("hip_angle",), "guess": ("thigh_twist",)}


def from_saved(config):
    """A config as saved in a result's summary.json, earlier layouts included: the legacy keys
    that are not the saved problem's are dropped. Not resolved here (the caller resolves)."""
    if not isinstance(config, dict) or config.get("problem", DEFAULT_PROBLEM) not in PROBLEMS:
        return config
    schema = schema_for(config.get("problem", DEFAULT_PROBLEM))
    out = {}
    for section, values in config.items():
        if section in _LEGACY_KEYS and section not in schema and _LEGACY_KEYS[section] is None:
            continue
        if section in _LEGACY_KEYS and isinstance(values, dict) and isinstance(schema.get(section), dict):
            values = {k: v for k, v in values.items() if k in schema[section] or k not in (_LEGACY_KEYS[section] or ())}
        out[section] = values
    return out


class _Checks:
    """The validator a spec made here carries (kickocp.spec.Validator): changes below the edge
    are checked as a config file's would be, without those modules importing this one."""

    @staticmethod
    def with_values(resolved: dict, changes: dict) -> dict:
        return with_values(resolved, changes, resolved=True)  # a spec's dict: only the changes are checked

    @staticmethod
    def for_problem(resolved: dict, problem: str, drop_own: bool = False) -> dict:
        return for_problem(resolved, problem, drop_own)

    @staticmethod
    def default(problem: str, dotted: str):
        """The default of the config key ``section.key`` for ``problem``."""
        section, key = dotted.split(".")
        return copy.deepcopy(schema_for(problem)[section][key].default)


CHECKS = _Checks()


def build_spec(given=None) -> RunSpec:
    """The run spec of ``given`` (a config dict, resolved or not, or a spec): checked and filled
    in once (:func:`resolve`), then frozen; a spec is returned as it is."""
    if isinstance(given, RunSpec):
        return given if given.validator is not None else RunSpec.from_resolved(given, CHECKS)
    return RunSpec.from_resolved(resolve(given), CHECKS)


def load_spec(path, overrides=()) -> tuple[RunSpec, RunSpec]:
    """The run spec of the TOML file ``path`` with ``overrides`` (``section.key=VALUE``, a changed
    ``problem`` applied first) and the spec of the file as written: the file is read once."""
    written = load_config(path)
    cfg = written
    # A changed problem first: it decides which keys the other overrides may set.
    for assignment in sorted(overrides, key=lambda a: not isinstance(a, str) or a.split("=", 1)[0].strip() != "problem"):
        cfg = apply_override(cfg, assignment, resolved=True)  # each override checked, the rest once, by load_config
    return RunSpec.from_resolved(cfg, CHECKS), RunSpec.from_resolved(written, CHECKS)
