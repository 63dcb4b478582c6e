"""The run specification: a resolved config as typed, frozen values, made once at the edge.

:func:`kickocp.config.build_spec` turns a config (a TOML file plus ``--set`` overrides, or a dict)
into a :class:`RunSpec` after checking it once; the CLI and the public API call it, and every
module below them takes the spec (or the section it needs) and never the config module:
``spec.method.N``, ``spec.solver.ipopt``, ``spec.kick.final_time``. Each section is a frozen
dataclass of its own (:func:`section_type`: one class per section and key set, its fields typed
by their values), lists become tuples and tables read-only mappings, so nothing below the edge
can change a spec behind another reader's back; a change is a new spec
(:meth:`RunSpec.with_values`), checked by the edge's validator when the spec came from there.

``spec.to_dict()`` is the resolved config exactly (key order, lists, floats to the last digit):
what a result saves as its ``config`` and what result folders hash (kickocp.folders).

Transitional (issue 20): a spec also reads like the resolved dict (``spec["method"]["N"]``, a
copy), so the modules not yet converted take either; a dict handed below the edge is taken as
already resolved (:func:`as_spec`, no defaults filled, nothing checked).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from functools import lru_cache
from types import MappingProxyType
from typing import Any, Protocol

from .schema import ConfigError


class Validator(Protocol):
    """What the edge (kickocp.config) lends a spec so that a change below it is checked as a
    config file would be: ``with_values(resolved, changes) -> resolved`` and
    ``for_problem(resolved, problem, drop_own) -> resolved``, both raising ConfigError, and
    ``default(problem, "section.key")``, a key's default for a family."""

    def with_values(self, resolved: dict, changes: dict) -> dict: ...

    def for_problem(self, resolved: dict, problem: str, drop_own: bool = False) -> dict: ...

    def default(self, problem: str, dotted: str) -> Any: ...


def _freeze(value):
    if isinstance(value, dict):
        return MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value):
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    return copy.deepcopy(value)


def _annotation(value) -> Any:
    if isinstance(value, Mapping):
        return Mapping[str, Any]
    if isinstance(value, tuple):
        return tuple
    return type(value)


class Section:
    """Base of every section class: read by attribute; ``to_dict()`` gives the resolved table
    back; ``section[key]`` reads like the dict (transitional)."""

    __slots__ = ()

    def to_dict(self) -> dict:
        return {f.name: _thaw(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def __getitem__(self, key: str):
        try:
            return _thaw(getattr(self, key))
        except AttributeError:
            raise KeyError(key) from None

    def get(self, key: str, default=None):
        return self[key] if key in self.keys() else default

    def keys(self):
        return [f.name for f in dataclasses.fields(self)]

    def items(self):
        return [(k, self[k]) for k in self.keys()]

    def values(self):
        return [self[k] for k in self.keys()]

    def __contains__(self, key) -> bool:
        return key in self.keys()

    def __iter__(self):
        return iter(self.keys())

    def __len__(self) -> int:
        return len(self.keys())

    def __reduce__(self):  # pickled and copied as its table (the class is made at run time)
        return as_section, (self.section_name, self.to_dict())


@lru_cache(maxsize=None)
def section_type(name: str, fields: tuple[tuple[str, Any], ...]) -> type:
    """The frozen dataclass of section ``name`` with ``fields`` ((key, type) pairs), one class per
    section and key set (the families' sections differ: ``bounds`` of the planar and the
    roundhouse kick are two classes)."""
    title = "".join(part.capitalize() for part in name.split("_")) + "Section"
    return dataclasses.make_dataclass(title, list(fields), bases=(Section,), frozen=True, slots=True,
                                      namespace={"__module__": __name__, "section_name": name})


def as_section(name: str, table) -> Section:
    """``table`` (a resolved section's dict, or a section) as section ``name``'s frozen dataclass."""
    return table if isinstance(table, Section) else _section(name, dict(table))


def _section(name: str, table: dict) -> Section:
    frozen = {k: _freeze(v) for k, v in table.items()}
    cls = section_type(name, tuple((k, _annotation(v)) for k, v in frozen.items()))
    return cls(**frozen)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run's resolved config, typed and frozen: ``problem`` (the family's name) and one
    :class:`Section` per config section, in the config's order, read as attributes."""

    problem: str
    sections: Mapping[str, Section]
    validator: Validator | None = dataclasses.field(default=None, compare=False, repr=False)

    @classmethod
    def from_resolved(cls, resolved: Mapping, validator: Validator | None = None) -> "RunSpec":
        """The spec of an already resolved config (kickocp.config.resolve's output): nothing is
        checked or filled in here."""
        if isinstance(resolved, RunSpec):
            return resolved if validator is None else dataclasses.replace(resolved, validator=validator)
        sections = {name: _section(name, dict(table)) for name, table in resolved.items() if name != "problem"}
        return cls(resolved["problem"], MappingProxyType(sections), validator)

    def __getattr__(self, name: str):
        # only called for names that are not fields: the sections
        sections = object.__getattribute__(self, "sections")
        try:
            return sections[name]
        except KeyError:
            raise AttributeError(f"a {self.problem} run spec has no section {name!r} "
                                 f"(its sections: {', '.join(sections)})") from None

    def __getstate__(self):  # pickled for worker processes (Dask), with the validator (kickocp.config's pickles by name)
        return {"problem": self.problem, "sections": self.to_dict(), "validator": self.validator}

    def __setstate__(self, state):
        spec = RunSpec.from_resolved(state["sections"])
        object.__setattr__(self, "problem", spec.problem)
        object.__setattr__(self, "sections", spec.sections)
        object.__setattr__(self, "validator", state.get("validator"))

    def __deepcopy__(self, memo):
        return self  # frozen all the way down

    def to_dict(self) -> dict:
        """The resolved config: ``problem`` first, then every section, as kickocp.config.resolve
        returns it."""
        return {"problem": self.problem, **{name: section.to_dict() for name, section in self.sections.items()}}

    def with_values(self, changes: Mapping[str, Mapping]) -> "RunSpec":
        """A new spec with ``{section: {key: value}}`` changed, checked by the edge's validator
        (a refused change raises ConfigError and changes nothing); a spec made below the edge
        (:func:`as_spec` of a dict) is changed unchecked."""
        resolved = self.to_dict()
        if self.validator is not None:
            return RunSpec.from_resolved(self.validator.with_values(resolved, dict(changes)), self.validator)
        for section, values in changes.items():
            if section == "problem":
                raise ValueError("a run spec changes problem through for_problem")
            resolved[section].update({k: (v.tolist() if hasattr(v, "tolist") else copy.deepcopy(v)) for k, v in values.items()})
        return RunSpec.from_resolved(resolved)

    def for_problem(self, problem: str, drop_own: bool = False) -> "RunSpec":
        """This run moved to another problem family (the edge's rule: shared keys kept, the new
        family's own at their defaults); needs the edge's validator."""
        if problem == self.problem:
            return self
        if self.validator is None:
            raise ValueError("moving a run spec to another problem needs the spec from kickocp.config.build_spec")
        return RunSpec.from_resolved(self.validator.for_problem(self.to_dict(), problem, drop_own), self.validator)

    def default(self, dotted: str, problem: str | None = None):
        """The default of ``section.key`` for ``problem`` (default: this spec's); needs the edge's validator."""
        if self.validator is None:
            raise ValueError("a key's default needs the spec from kickocp.config.build_spec")
        return self.validator.default(problem or self.problem, dotted)

    # Transitional: read like the resolved dict (a copy), for the modules not yet converted.
    def __getitem__(self, name: str):
        if name == "problem":
            return self.problem
        try:
            return self.sections[name].to_dict()
        except KeyError:
            raise KeyError(name) from None

    def get(self, name: str, default=None):
        return self[name] if name in self else default

    def keys(self):
        return ["problem", *self.sections]

    def items(self):
        return [(k, self[k]) for k in self.keys()]

    def values(self):
        return [self[k] for k in self.keys()]

    def __contains__(self, name) -> bool:
        return name == "problem" or name in self.sections

    def __iter__(self):
        return iter(self.keys())

    def __len__(self) -> int:
        return 1 + len(self.sections)


def as_spec(config) -> RunSpec:
    """``config`` as a :class:`RunSpec`: a spec as it is; a dict taken as already resolved by
    the edge (kickocp.config.resolve; nothing checked or filled in here)."""
    if isinstance(config, RunSpec):
        return config
    if not isinstance(config, Mapping) or "problem" not in config:  # bad input: one line (the CLI's exit 2)
        raise ConfigError("expected a run spec (kickocp.build_spec(config)) or a resolved config "
                          f"(kickocp.resolve(config)), got {type(config).__name__} {config!r}"[:200])
    return RunSpec.from_resolved(config)


def plain(config) -> dict:
    """The resolved config dict of a spec or a dict (a copy of neither is made for a dict)."""
    return config.to_dict() if isinstance(config, RunSpec) else config
