"""A study's points: ``--vary KEY=VALUES`` parsed into a grid, and the continuation forest over it.

A grid is the Cartesian product of the varied keys' values (or an explicit list of points).
The continuation forest is fixed by the grid alone, before anything runs: its roots are solved
from the default start, every other point from its parent's solution. Because the forest does not
depend on the number of workers or on the order in which tasks finish, neither do the results.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..config import DEFAULT_PROBLEM, ConfigError, Key, schema_for

MAX_POINTS = 100_000  # far above any study a cluster runs in a day; a typo (1:2:1e9) stops here
POINTS_PER_ROOT = 8   # "auto" roots: one cold solve per this many points (see docs/studies.md)


def schema_key(dotted: str, problem: str | None = None) -> Key:
    """The schema entry of ``section.key`` for ``problem``'s configs; a ConfigError naming the
    key if there is none."""
    if dotted.split(".")[0] == "sweep":
        raise ConfigError(f"--vary {dotted}: a study cannot vary its own [sweep] settings")
    if dotted == "problem":
        raise ConfigError("--vary problem: a study solves one problem (the families' keys differ)")
    node = schema_for(problem or DEFAULT_PROBLEM)
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"--vary {dotted}: not a config key of problem {problem or DEFAULT_PROBLEM!r}")
        node = node[part]
    if isinstance(node, dict):
        raise ConfigError(f"--vary {dotted}: a section, not a key")
    return node


def _scalar(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()  # a bare word is a string (method.name=collocation,ms), as for --set


SHORT_DIGITS = 12  # lo:hi:n values to 12 significant digits: 1.2, not linspace's 1.2000000000000002


def short_values(values) -> list[float]:
    """``values`` rounded to SHORT_DIGITS significant digits, so that each has a short repr (the
    value the point's config holds and study.csv prints, read back exactly), unless the rounding
    would merge neighbours (a grid finer than that): then the values as they are."""
    exact = [float(v) for v in values]
    short = [float(f"{v:.{SHORT_DIGITS}g}") for v in exact]
    return short if len(set(short)) == len(set(exact)) else exact


def parse_values(dotted: str, spec, problem: str | None = None) -> list:
    """``lo:hi:n`` (n values, linspace), ``v1,v2,...``, or a list (from a config file)."""
    key = schema_key(dotted, problem)
    if isinstance(spec, list):
        values = list(spec)
    elif isinstance(spec, str) and spec.count(":") == 2 and "," not in spec:
        lo, hi, n = (_scalar(p) for p in spec.split(":"))
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (lo, hi)):
            raise ConfigError(f"--vary {dotted}={spec}: lo:hi:n needs numbers lo and hi")
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_POINTS:
            raise ConfigError(f"--vary {dotted}={spec}: n must be an integer from 1 to {MAX_POINTS}")
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError(f"--vary {dotted}={spec}: lo and hi must be finite")
        values = short_values(np.linspace(lo, hi, n))
    elif isinstance(spec, str) and ":" in spec and '"' not in spec and "'" not in spec:
        raise ConfigError(f"--vary {dotted}={spec}: expected lo:hi:n (three parts) or v1,v2,...")
    elif isinstance(spec, str):
        try:  # a TOML array's items: numbers, "strings", [ranges] (bounds.final_time=[0.1,2],[0.1,5])
            values = tomllib.loads(f"v = [{spec}]")["v"]
        except tomllib.TOMLDecodeError:  # bare words: method.name=collocation,ms
            values = [_scalar(p) for p in spec.split(",") if p.strip()]
    else:
        raise ConfigError(f"sweep.vary.{dotted}: expected 'lo:hi:n', 'v1,v2,...' or a list, got {spec!r}")
    if not values:
        raise ConfigError(f"--vary {dotted}: no values")
    if key.kind == "int":  # 30:90:3 gives floats; integral ones are the integers meant
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and float(v).is_integer() for v in values):
            raise ConfigError(f"--vary {dotted}: {dotted} is an integer, got {values}")
        values = [int(v) for v in values]
    if key.kind == "float":  # 1,2.5: the point's value as its config holds it
        values = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in values]
    if len(set(map(repr, values))) != len(values):
        raise ConfigError(f"--vary {dotted}: repeated values {values}")
    return values


def parse_vary(assignments: list[str], problem: str | None = None) -> dict[str, list]:
    """``["cost.a=0.5:2:4", ...]`` -> ``{"cost.a": [0.5, 1.0, 1.5, 2.0], ...}`` (order kept)."""
    axes: dict[str, list] = {}
    for assignment in assignments:
        if "=" not in assignment:
            raise ConfigError(f"--vary expects SECTION.KEY=VALUES, got {assignment!r}")
        dotted, spec = (p.strip() for p in assignment.split("=", 1))
        if dotted in axes:
            raise ConfigError(f"--vary {dotted} given twice")
        axes[dotted] = parse_values(dotted, spec, problem)
    return axes


@dataclass(frozen=True)
class Grid:
    """The points of a study: ``keys`` and one tuple of values per point.

    A product grid also has ``shape`` (one axis per key) and its points in C order; a list of
    points has ``shape = None`` and its neighbours are the points next to each other in the list.
    """

    keys: tuple[str, ...]
    points: tuple[tuple, ...]
    shape: tuple[int, ...] | None

    @classmethod
    def product(cls, axes: dict[str, list]) -> "Grid":
        size = math.prod(len(v) for v in axes.values())
        if size > MAX_POINTS:
            raise ConfigError(f"the study has {size} points, more than {MAX_POINTS}")
        return cls(tuple(axes), tuple(itertools.product(*axes.values())), tuple(len(v) for v in axes.values()))

    @classmethod
    def listed(cls, keys: list[str], points: list[list], problem: str | None = None) -> "Grid":
        for dotted in keys:
            schema_key(dotted, problem)
        for p in points:
            if len(p) != len(keys):
                raise ConfigError(f"sweep.points: each point has one value per key of sweep.keys ({len(keys)}), got {p!r}")
        if len(points) > MAX_POINTS:
            raise ConfigError(f"the study has {len(points)} points, more than {MAX_POINTS}")
        return cls(tuple(keys), tuple(tuple(p) for p in points), None)

    def __len__(self):
        return len(self.points)

    def values(self, index: int) -> dict:
        return dict(zip(self.keys, self.points[index]))

    def neighbours(self, index: int) -> list[int]:
        if self.shape is None:
            return [j for j in (index - 1, index + 1) if 0 <= j < len(self)]
        where = np.unravel_index(index, self.shape)
        out = []
        for axis, n in enumerate(self.shape):
            for step in (-1, 1):
                c = list(where)
                c[axis] += step
                if 0 <= c[axis] < n:
                    out.append(int(np.ravel_multi_index(c, self.shape)))
        return out


def choose_roots(grid: Grid, roots: int = 0) -> list[int]:
    """``roots`` points spread over the grid (0: one per POINTS_PER_ROOT points): the centres of
    equal blocks of the grid's longest axis (of the list, for listed points)."""
    if roots < 0:
        raise ConfigError(f"sweep.roots must be non-negative (got {roots})")
    k = roots or max(1, math.ceil(len(grid) / POINTS_PER_ROOT))
    shape = grid.shape or (len(grid),)
    axis = int(np.argmax(shape))
    k = min(k, shape[axis])
    centre = [(n - 1) // 2 for n in shape]
    out = []
    for b in range(k):  # block b of the axis: [lo, hi); its centre
        lo, hi = (b * shape[axis]) // k, ((b + 1) * shape[axis]) // k
        c = list(centre)
        c[axis] = (lo + hi - 1) // 2
        out.append(int(np.ravel_multi_index(c, shape)))
    return out


def continuation_forest(grid: Grid, roots: list[int], group: list | None = None) -> tuple[list[int], list[int | None]]:
    """``(roots, parent)``: ``parent[i]`` of each point (None for a root), breadth-first from all
    roots at once, the neighbours of a point taken in a fixed order, so every point hangs off a
    closest root. Edges join points of the same ``group`` only (the same problem structure: a
    solution of N = 20 cannot start N = 30); a group the roots do not reach gets its own root,
    the middle one of its points."""
    group = group or [0] * len(grid)
    parent: list[int | None] = [None] * len(grid)
    seen = [False] * len(grid)
    roots = list(roots)

    def grow(queue):
        while queue:
            i = queue.popleft()
            for j in grid.neighbours(i):
                if not seen[j] and group[j] == group[i]:
                    seen[j], parent[j] = True, i
                    queue.append(j)

    for r in roots:
        seen[r] = True
    grow(deque(roots))
    for i in range(len(grid)):
        if seen[i]:
            continue
        component, queue = [i], deque([i])  # the unreached component of i (same group)
        members = {i}
        while queue:
            k = queue.popleft()
            for j in grid.neighbours(k):
                if j not in members and not seen[j] and group[j] == group[k]:
                    members.add(j)
                    component.append(j)
                    queue.append(j)
        root = sorted(component)[(len(component) - 1) // 2]
        roots.append(root)
        seen[root] = True
        grow(deque([root]))
    return roots, parent
