"""A study planned before it runs: the points' configs, their hashes, and what needs a build.

This is the study's part of the edge (with :mod:`.grid`): :func:`prepare` parses the study's
config, its ``[sweep]`` overrides and ``--vary`` values once, into every point's resolved config,
before anything runs; the engine below takes the plan. A point's config is the study's config
with the point's values; its hash (of the resolved
config) names its result folder and lets a rerun skip it. The *structure* of a point is what a
:class:`kickocp.DirectSolver` is built for: the point's config with the varied keys that a
re-solve can change (the problem's parameters, e.g. ``cost.a``; the ``bounds`` and ``path``
sections) put back to the study's values. Points with equal structures share one build per
worker; a varied ``method.N`` or ``model.m1`` gives each of its values its own build.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass

from ..config import CHECKS, ConfigError, resolve, schema_for, with_values
from ..spec import RunSpec, Section, as_section
from .grid import Grid, choose_roots, continuation_forest, parse_values

RESOLVED_BY_BOUNDS = ("bounds", "path")  # DirectSolver takes these sections as new NLP bounds


def config_hash(cfg: dict, extra: dict | None = None) -> str:
    text = json.dumps({"config": cfg, **(extra or {})}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def _nested(values: dict[str, object]) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for dotted, value in values.items():
        section, key = dotted.split(".", 1)
        out.setdefault(section, {})[key] = value
    return out


def resolvable_keys(cfg: dict) -> set[str]:
    """The keys a DirectSolver of ``cfg`` re-solves with (no rebuild): its problem's parameters
    and the bound sections."""
    from ..kicks import build_problem

    names = set(build_problem(cfg).parameters.names)
    schema = schema_for(cfg["problem"])
    return names | {f"{section}.{key}" for section in RESOLVED_BY_BOUNDS for key in schema.get(section, {})}


@dataclass
class Point:
    index: int
    values: dict
    config: dict
    config_hash: str
    structure: dict
    structure_key: str
    changes: dict
    start_index: int | None = None  # --starts: which start

    @property
    def spec(self) -> RunSpec:
        """The point's run spec, with the edge's checks (a start's torus guess moves it to the planar kick)."""
        return RunSpec.from_resolved(self.config, CHECKS)

    @property
    def folder_name(self) -> str:
        start = "" if self.start_index is None else f"-s{self.start_index}"
        return f"p{self.index:04d}{start}-{self.config_hash[:10]}"


def study_base(config: dict) -> dict:
    """The config each point starts from: the study's, its [sweep] section back at the defaults
    (how a study runs does not change what a point solves, nor its hash)."""
    base = copy.deepcopy(resolve(config))
    base["sweep"] = resolve({})["sweep"]
    return base


def grid_of(sweep: dict, vary: dict | None, problem: str | None = None) -> Grid:
    """The grid of ``--vary`` (given) or of the config's ``[sweep]`` section."""
    if vary:
        return Grid.product(vary)
    if sweep["vary"] and sweep["points"]:
        raise ConfigError("sweep.vary and sweep.points both given: a study is a grid or a list of points")
    if sweep["points"]:
        pts = sweep["points"]
        if set(pts) != {"keys", "values"} or not isinstance(pts["keys"], list) or not isinstance(pts["values"], list):
            raise ConfigError("sweep.points is a table of keys = [\"section.key\", ...] and values = [[...], ...]")
        return Grid.listed(pts["keys"], pts["values"], problem)
    return Grid.product({dotted: parse_values(dotted, spec, problem) for dotted, spec in sweep["vary"].items()})


def plan_points(base: dict, grid: Grid, starts: int = 0, seed: int = 0) -> list[Point]:
    """Every point's config, validated here, before anything runs (bad values: one ConfigError)."""
    if base["method"]["name"] == "indirect":
        raise ConfigError("kickocp sweep solves by the direct method (DirectSolver): method.name = 'indirect' is not supported")
    resolvable = resolvable_keys(base) if not starts else set()
    points = []
    for i in range(len(grid)):
        values = grid.values(i)
        try:
            cfg = with_values(base, _nested(values))
            if any(k not in resolvable for k in values):
                resolvable_keys(cfg)  # builds the problem: a value no problem takes fails here, with its reason
        except ConfigError as exc:
            raise ConfigError(f"study point {i} ({_label(values)}): {exc}") from None
        fixed = {k: v for k, v in values.items() if k not in resolvable}
        structure = with_values(base, _nested(fixed))
        changes = _nested({k: v for k, v in values.items() if k in resolvable})
        for k in range(starts or 1):
            extra = {"start": k, "seed": seed} if starts else None
            index = i * starts + k if starts else i
            points.append(Point(index, values, cfg, config_hash(cfg, extra), structure, config_hash(structure),
                                changes, k if starts else None))
    return points


def _label(values: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in values.items())


def forest_of(grid: Grid, roots: int, points: list[Point] | None = None) -> tuple[list[int], list[int | None]]:
    """The continuation forest; its edges stay within one problem structure (points in grid order)."""
    group = [p.structure_key for p in points] if points and points[0].start_index is None else None
    return continuation_forest(grid, choose_roots(grid, roots), group)


@dataclass
class Plan:
    """A study, parsed and planned: its grid, points, continuation forest and ``[sweep]`` section."""

    grid: Grid
    points: list[Point]
    roots: list[int]
    parent: list[int | None]
    sweep: Section


def prepare(config, vary: dict | None = None, **overrides) -> Plan:
    """The plan of a study of ``config`` (a config dict, resolved or not, or a run spec) over
    ``vary`` (``{"cost.a": [0.5, 1.0], ...}`` or ``--vary`` strings; default: the config's
    ``[sweep]`` section); ``overrides`` (``workers``, ``scheduler``, ``starts``, ``seed``,
    ``roots``; None: the section's) checked like the section. Bad input: one ConfigError."""
    cfg = resolve(config)
    sw = dict(cfg["sweep"])
    sw.update({name: value for name, value in overrides.items() if value is not None})
    sw = as_section("sweep", resolve({"sweep": sw})["sweep"])  # the overrides validated like the section
    if isinstance(vary, dict):
        vary = {k: parse_values(k, v, cfg["problem"]) for k, v in vary.items()}
    grid = grid_of(sw.to_dict(), vary, cfg["problem"])
    if not grid.keys:
        raise ConfigError("nothing to vary: give --vary SECTION.KEY=VALUES or a [sweep] vary table")
    base = study_base(cfg)
    if sw.starts:
        choose_roots(grid, sw.roots)  # checked alike
        if base["problem"] != "roundhouse_kick":
            raise ConfigError("--starts applies to the roundhouse kick only (kickocp.starts)")
    points = plan_points(base, grid, sw.starts, sw.seed)
    roots, parent = forest_of(grid, sw.roots, points)
    return Plan(grid, points, roots, parent, sw)
