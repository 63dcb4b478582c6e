"""The config schema's building blocks: keys, their checks, validation of a table of sections.

The bottom of the configuration: :mod:`kickocp.config` assembles the shared sections and each
problem family (:mod:`kickocp.kicks`) its own from these, so a family is declared in one place.
"""

from __future__ import annotations

import copy
import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable

INF = math.inf
PI = math.pi
# The one list of method.name values (config, CLI, solvers and the registry kickocp.methods.METHODS
# read it; tests/test_structure.py checks the registry against it): the direct transcriptions,
# then the indirect method. Here, at the bottom, so the CLI's parser loads no solver to list them.
DIRECT_METHODS = ("collocation", "ms")
METHODS = (*DIRECT_METHODS, "indirect")


class ConfigError(ValueError):
    """An invalid configuration; the message is one line naming the offending key."""


@dataclass(frozen=True)
class Key:
    kind: str  # "float", "int", "str", "bool", "range", "vector" (a list of numbers), "table"
    default: Any
    check: Callable[[Any], str | None] | None = None
    doc: str = ""


def positive(v):
    return None if v > 0 else "must be positive"


def non_negative(v):
    return None if v >= 0 else "must be non-negative"


def one_of(*choices):
    return lambda v: None if v in choices else f"must be one of {', '.join(map(repr, choices))}"


def ordered(v):
    if v[0] == INF:
        return "the lower bound cannot be +inf"
    if v[1] == -INF:
        return "the upper bound cannot be -inf"
    return None if v[0] <= v[1] else f"lower bound {v[0]} is above upper bound {v[1]}"


def positive_lower(v):
    return ordered(v) or (None if v[0] > 0 else "lower bound must be positive (the horizon must not collapse)")


def _type_error(path, kind, value):
    return ConfigError(f"config key {path}: expected {kind}, got {type(value).__name__} {value!r}")


def _is_number(value) -> bool:
    # numbers.Real takes numpy's scalars too (np.bool_ is not one); bool is an int but not a number here
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def coerce(path: str, key: Key, value):
    """``value`` of config key ``path`` checked against ``key`` and brought to its kind."""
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


def defaults(schema) -> dict:
    return {k: (defaults(v) if isinstance(v, dict) else copy.deepcopy(v.default)) for k, v in schema.items()}


def merge(path: str, schema: dict, given: dict, out: dict, elsewhere: Callable[[str], str] | None = None):
    """Validate ``given`` against ``schema`` into ``out`` (the defaults). An unknown key is
    refused; ``elsewhere(full_key)`` may say where it does belong (another problem family)."""
    if not isinstance(given, dict):
        raise ConfigError(f"a config is a dict of sections (kickocp.load_config(path) reads a TOML file), "
                          f"got {type(given).__name__} {given!r}"[:200])
    for name, value in given.items():
        full = f"{path}{name}"
        if name not in schema:
            where = elsewhere(full) if elsewhere else ""
            if where:
                raise ConfigError(f"config key {full!r} {where}")
            known = ", ".join(sorted(schema))
            raise ConfigError(f"unknown config key {full!r} (known here: {known})")
        spec = schema[name]
        if isinstance(spec, dict):
            if not isinstance(value, dict):
                raise _type_error(full, "a table", value)
            merge(f"{full}.", spec, value, out[name], elsewhere)
        else:
            out[name] = coerce(full, spec, value)


def lookup(schema: dict, dotted: str):
    """The Key (or section) at ``dotted`` in ``schema``, or None."""
    node = schema
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node
