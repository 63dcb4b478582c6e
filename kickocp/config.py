"""TOML configuration: the schema, defaults, validation and ``--set`` overrides.

A config is validated against :data:`SCHEMA` before anything is built: every key must be known,
every value of the right type and range. Problems raise :class:`ConfigError` with one line that
names the key, which the CLI prints and exits with code 2.
"""

from __future__ import annotations

import copy
import math
import numbers
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

PROBLEMS = ("planar_front_kick", "roundhouse_kick")
METHODS = ("collocation", "ms", "indirect")
SOLVERS = ("ipopt", "fatrop")
INTEGRATORS = ("rk4", "midpoint", "gauss4", "gauss6", "cvodes")  # kickocp.stepping.STEPPERS


class ConfigError(ValueError):
    """An invalid configuration; the message is one line naming the offending key."""


@dataclass(frozen=True)
class Key:
    kind: str  # "float", "int", "str", "bool", "range", "vector" (a list of numbers), "table"
    default: Any
    check: Callable[[Any], str | None] | None = None
    doc: str = ""


def _positive(v):
    return None if v > 0 else "must be positive"


def _leg_scale(v):
    # Far outside, the inertias (m l^2, m r^2) under- or overflow: no leg to solve for.
    return _positive(v) or (None if 1e-6 <= v <= 1e6 else "must be from 1e-06 to 1e+06 (a leg in consistent units)")


def _mesh_size(v):
    # Measured, planar Radau-3: about 65 kB and 10 ms of building and solving per interval
    # (N = 8000: 0.5 GB, 77 s); N = 1e7 ended in std::bad_alloc after gigabytes.
    return _positive(v) or (None if v <= 100_000 else "must be at most 100000 (about 6 GB to solve at that N)")


def _non_negative(v):
    return None if v >= 0 else "must be non-negative"


def _one_of(*choices):
    return lambda v: None if v in choices else f"must be one of {', '.join(map(repr, choices))}"


def _nonzero_vector(v):
    if len(v) != 3:
        return "must be a list of 3 numbers"
    return None if math.fsum(c * c for c in v) > 1e-24 else "must be a non-zero vector"


def _ordered(v):
    if v[0] == INF:
        return "the lower bound cannot be +inf"
    if v[1] == -INF:
        return "the upper bound cannot be -inf"
    return None if v[0] <= v[1] else f"lower bound {v[0]} is above upper bound {v[1]}"


def _positive_lower(v):
    return _ordered(v) or (None if v[0] > 0 else "lower bound must be positive (the horizon must not collapse)")


INF = math.inf
PI = math.pi

SCHEMA: dict[str, Any] = {
    "problem": Key("str", "planar_front_kick", _one_of(*PROBLEMS), "which kick"),
    "model": {
        "l1": Key("float", 1.0, _leg_scale, "thigh length"),
        "l2": Key("float", 0.5, _leg_scale, "knee to shank centre of mass (half the shank)"),
        "m1": Key("float", 1.0, _leg_scale, "thigh mass"),
        "m2": Key("float", 1.0, _leg_scale, "shank mass"),
        "g": Key("float", 0.98, _non_negative, "gravity"),
        "radius": Key("float", 0.2, _leg_scale, "limb radius for the axial inertias (SPEC §3)"),
        "torque_convention": Key("str", "joint", _one_of("joint", "thesis")),
    },
    "cost": {
        "a": Key("float", 1.0, _non_negative, "hip effort weight"),
        "b": Key("float", 0.5, _non_negative, "knee effort weight"),
        "power_weight": Key("float", 0.0, _non_negative, "w: terminal reward -w/2 nu(t1)^2"),
    },
    "terminal": {
        "mode": Key("str", "hard", _one_of("hard", "soft")),
        "soft_weight": Key("float", 100.0, _positive, "d: soft end cost d/2 (cos^2 a + sin^2 b + e^2)"),
    },
    "target": {  # roundhouse kick only: the terminal hip rotation w_α(t1) = ±exp(angle/2 · axis)
        "hip_axis": Key("vector", [0.0, 1 / math.sqrt(2), 1 / math.sqrt(2)], _nonzero_vector,
                        "axis of the terminal hip rotation (normalised; SPEC §3 default (0,1,1)/sqrt 2)"),
        "hip_angle": Key("float", math.pi, None, "angle of the terminal hip rotation (rad)"),
    },
    "bounds": {
        "final_time": Key("range", [0.1, 20.0], _positive_lower),
        "hip_angle": Key("range", [-INF, INF], _ordered),
        "knee_angle": Key("range", [-PI, 0.0], _ordered),
        "hip_torque": Key("range", [-INF, INF], _ordered),
        "knee_torque": Key("range", [-INF, INF], _ordered),
    },
    "path": {
        "hip_rate": Key("range", [-INF, INF], _ordered, "bounds on the hip rate e along the path"),
    },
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
        "direct": Key("str", "collocation", _one_of("collocation", "ms"), "transcription of the warm-start solve"),
        "nodes": Key("int", 1, _positive, "shooting segments: 1 = single shooting"),
        "tolerance": Key("float", 1e-11, _positive, "Newton stops when max |residual| <= tolerance"),
        "max_newton": Key("int", 30, _positive, "Newton iteration limit"),
        "integrator": Key("str", "gbs", _one_of("gbs", "cvodes"), "order-12 extrapolation (fixed steps) or CVODES"),
        "steps": Key("int", 50, _positive, "gbs: macro steps over [0, t1], shared by the segments"),
        "integrator_tol": Key("float", 1e-14, _positive, "cvodes: abstol = reltol (Adams)"),
        "dense_points": Key("int", 2000, _positive, "fine grid for max |H(t)| and the saved trajectory"),
    },
    "guess": {
        "kind": Key("str", "smooth", _one_of("smooth", "linear", "rest")),
        "final_time": Key("float", 2.0, _positive),
        "knee_flexion": Key("float", 1.0, None, "peak knee flexion of the smooth guess (rad)"),
        "thigh_twist": Key("float", 0.0, None, "roundhouse only: peak twist of the thigh about its axis (rad)"),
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


def _type_error(path, kind, value):
    return ConfigError(f"config key {path}: expected {kind}, got {type(value).__name__} {value!r}")


def _is_number(value) -> bool:
    # numbers.Real takes numpy's scalars too (np.bool_ is not one); bool is an int but not a number here
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _coerce(path: str, key: Key, value):
    kind = key.kind
    if kind == "float":
        if not _is_number(value):
            raise _type_error(path, "a number", value)
        value = float(value)
        if math.isnan(value):
            raise ConfigError(f"config key {path}: NaN is not allowed")
        if math.isinf(value):  # no scalar setting means anything at infinity (bounds are ranges)
            raise ConfigError(f"config key {path} = {value!r}: must be finite")
    elif kind == "int":
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise _type_error(path, "an integer", value)
        value = int(value)
    elif kind == "str":
        if not isinstance(value, str):
            raise _type_error(path, "a string", value)
    elif kind == "bool":
        if not isinstance(value, bool):
            raise _type_error(path, "true or false", value)
    elif kind == "range":
        if not (isinstance(value, list) and len(value) == 2
                and all(_is_number(v) for v in value)):
            raise _type_error(path, "a [lower, upper] pair of numbers", value)
        value = [float(v) for v in value]
        if any(math.isnan(v) for v in value):
            raise ConfigError(f"config key {path}: NaN is not allowed")
    elif kind == "vector":
        if not (isinstance(value, list)
                and all(_is_number(v) for v in value)):
            raise _type_error(path, "a list of numbers", value)
        value = [float(v) for v in value]
        if not all(math.isfinite(v) for v in value):
            raise ConfigError(f"config key {path}: values must be finite")
    elif kind == "table":
        if not isinstance(value, dict):
            raise _type_error(path, "a table", value)
    if key.check is not None:
        problem = key.check(value)
        if problem:
            raise ConfigError(f"config key {path} = {value!r}: {problem}")
    return value


def _defaults(schema) -> dict:
    return {k: (_defaults(v) if isinstance(v, dict) else copy.deepcopy(v.default)) for k, v in schema.items()}


def _merge(path: str, schema: dict, given: dict, out: dict):
    if not isinstance(given, dict):
        raise ConfigError(f"a config is a dict of sections (kickocp.load_config(path) reads a TOML file), "
                          f"got {type(given).__name__} {given!r}"[:200])
    for name, value in given.items():
        full = f"{path}{name}"
        if name not in schema:
            known = ", ".join(sorted(schema))
            raise ConfigError(f"unknown config key {full!r} (known here: {known})")
        spec = schema[name]
        if isinstance(spec, dict):
            if not isinstance(value, dict):
                raise _type_error(full, "a table", value)
            _merge(f"{full}.", spec, value, out[name])
        else:
            out[name] = _coerce(full, spec, value)


def resolve(given: dict | None = None) -> dict:
    """Validate ``given`` against the schema and fill in every default."""
    out = _defaults(SCHEMA)
    _merge("", SCHEMA, given or {}, out)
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


def with_values(config: dict, changes: dict[str, dict]) -> dict:
    """``config`` with ``{section: {key: value}}`` merged in, validated like a config file."""
    merged = copy.deepcopy(config)
    plain = {section: ({key: (value.tolist() if hasattr(value, "tolist") else value) for key, value in values.items()}
                       if isinstance(values, dict) else values)  # not a table: _merge says so
             for section, values in changes.items()}  # numpy scalars and arrays count as numbers and lists
    _merge("", SCHEMA, plain, merged)
    return merged


def apply_override(config: dict, assignment: str) -> dict:
    """Apply one ``section.key=VALUE`` (VALUE in TOML syntax) and re-validate."""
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
    merged = copy.deepcopy(config)
    _merge("", SCHEMA, tree, merged)
    return merged


# The athlete kicks' sections (SPEC §7) live in their own module; merged here so that one
# validator reads every config.
from .athlete_schema import ATHLETE_PROBLEMS, ATHLETE_SCHEMA  # noqa: E402

PROBLEMS = PROBLEMS + ATHLETE_PROBLEMS
SCHEMA["problem"] = Key("str", "planar_front_kick", _one_of(*PROBLEMS), "which kick")
SCHEMA.update(ATHLETE_SCHEMA)
