"""The package's structure: one-way layers, no import cycle, small modules.

Every import of every kickocp module is read from its source (ast: function-level imports
count, ``from . import x`` resolves to the module x), so a lazy import cannot hide a cycle or an
upward dependency.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import kickocp

PACKAGE = Path(kickocp.__file__).parent

# Low to high: a module may import its own layer and the layers below, never one above.
LAYERS = [
    ("foundation", ["kickocp._version", "kickocp.schema", "kickocp.lie", "kickocp.derivatives", "kickocp.progress",
                    "kickocp.threads", "kickocp.block_ldl", "kickocp.spec"]),  # spec: the RunSpec types
    ("models", ["kickocp.models"]),                    # mechanics only: no problem, no solver
    ("problem", ["kickocp.problem"]),                  # the OCP data types
    ("integrators", ["kickocp.integrators"]),          # every integration scheme
    ("nlp", ["kickocp.nlp"]),                          # NLP assembly and structure
    ("transcriptions", ["kickocp.transcriptions"]),    # OCP -> NLP
    ("families", ["kickocp.kicks"]),                   # config sections + builders per problem family
    ("config", ["kickocp.config"]),                    # shared sections, resolve, overrides
    ("result", ["kickocp.result", "kickocp.folders"]),  # the Result data class, its files and folders
    ("verification", ["kickocp.implied_bounds", "kickocp.second_order", "kickocp.augmented_certificate", "kickocp.structured_certificate", "kickocp.verify",
                      "kickocp.escape"]),  # what "solved" is checked against
    ("direct", ["kickocp.nlp_structure", "kickocp.direct"]),  # the direct method: NLP structure and solvers, then the stages
    ("indirect", ["kickocp.indirect"]),                # shooting, warm-started by the direct method
    ("simulation", ["kickocp.simulate", "kickocp.replay", "kickocp.athlete_starts", "kickocp.mesh_levels",
                    "kickocp.athlete_sensitivity"]),  # athlete_starts: the athlete kicks' default start
    ("methods", ["kickocp.methods"]),                  # method.name -> solve function
    ("starts", ["kickocp.starts"]),                    # initial guesses that need solves (torus map, multi-start)
    ("report", ["kickocp.report"]),                    # every printed summary
    ("viz", ["kickocp.viz"]),
    ("studies", ["kickocp.studies"]),                  # sweeps and multi-starts on Dask (drives the solvers, draws with viz)
    ("export", ["kickocp.export"]),                    # results to other tools (OpenSim)
    ("replan", ["kickocp.replan"]),                    # closed-loop re-planning at a moving target (drives solvers, studies, viz)
    ("cli", ["kickocp.cli", "kickocp.__main__", "kickocp.legacy"]),  # legacy: results of the previous layout, their config parsed
    ("api", ["kickocp"]),                              # the package's __init__: the public API
]
MAX_LINES = 500
TOO_LONG_ALLOWED: dict[str, str] = {}  # module -> why it cannot be split (none today)


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imports(name: str, path: Path, known: dict) -> set[str]:
    """The kickocp modules ``name`` imports anywhere in its source."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            subs = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in known]
            names = subs or [base]
        else:
            continue
        for imported in names:
            # the deepest kickocp module that the dotted name lies in
            while imported and imported not in known:
                imported = imported.rpartition(".")[0]
            if imported and imported != name:
                found.add(imported)
    return found


def layer_of(name: str) -> int:
    best, index = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            inside = name == prefix or (prefix != "kickocp" and name.startswith(prefix + "."))  # the API: __init__ only
            if inside and len(prefix) > best:
                best, index = len(prefix), i
    assert index is not None, f"{name} is in no layer: add it to LAYERS in tests/test_structure.py"
    return index


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def test_every_module_has_a_layer():
    for name in modules():
        layer_of(name)


def test_no_module_imports_a_higher_layer():
    upward = [f"{m} ({LAYERS[layer_of(m)][0]}) imports {d} ({LAYERS[layer_of(d)][0]})"
              for m, deps in graph().items() for d in sorted(deps) if layer_of(d) > layer_of(m)]
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    g = graph()
    state, stack, cycles = {}, [], []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(g[u]):
            if state.get(v) == 1:
                cycles.append(" -> ".join(stack[stack.index(v):] + [v]))
            elif not state.get(v):
                visit(v)
        stack.pop()
        state[u] = 2

    for m in sorted(g):
        if not state.get(m):
            visit(m)
    assert not cycles, "\n".join(cycles)


def test_the_checker_sees_function_level_and_relative_imports(tmp_path):
    # The walker must not be blind to what it exists to catch: an import inside a function.
    pkg = tmp_path / "kickocp"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "low.py").write_text("def f():\n    from .sub import high\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "high.py").write_text("from .. import low\n")
    known = {"kickocp": pkg / "__init__.py", "kickocp.low": pkg / "low.py", "kickocp.sub": pkg / "sub" / "__init__.py",
             "kickocp.sub.high": pkg / "sub" / "high.py"}
    assert imports("kickocp.low", known["kickocp.low"], known) == {"kickocp.sub.high"}
    assert imports("kickocp.sub.high", known["kickocp.sub.high"], known) == {"kickocp.low"}


def test_no_module_is_too_long():
    long = {name: len(path.read_text().splitlines()) for name, path in modules().items()}
    long = {name: n for name, n in long.items() if n > MAX_LINES and name not in TOO_LONG_ALLOWED}
    assert not long, long


def test_the_method_registry_is_the_configs_choice():
    from kickocp.methods import METHODS as REGISTRY
    from kickocp.schema import METHODS

    assert tuple(REGISTRY) == METHODS


# Config only at the edge (issue 20): the CLI and the API parse a config file plus --set overrides
# once into a kickocp.spec.RunSpec (kickocp.config.build_spec / load_spec), and every module below
# them takes the spec: no other module imports kickocp.config (test_config_only_at_the_edge).
# The edge: the command line (its sweep subcommand too), the API (kickocp.replan takes a TOML path
# too), the results of the previous layout (kickocp.legacy: their saved config parsed), and a
# study's plan (kickocp.studies.plan.prepare with .grid: the config, [sweep] and --vary parsed once
# into every point's resolved config, whose hash names its folder; the engine takes the plan).
CONFIG_EDGE = ("kickocp.cli", "kickocp.legacy", "kickocp.studies.cli", "kickocp.studies.plan", "kickocp.studies.grid",
               "kickocp.replan.run", "kickocp")
# Below the edge a module reads the run spec's attributes (spec.method.N), not config dict keys
# (cfg["method"]["N"]: a spec's transitional dict view, or a resolved dict). What counts: a
# subscript by a config section's name (or "problem") of a name that says it is a config (cfg,
# config, *_cfg, *_config) or of .config.
DICT_EDGE = (*CONFIG_EDGE, "kickocp.config")


def _config_sections() -> set[str]:
    from kickocp.config import SCHEMA
    from kickocp.kicks import PROBLEMS

    return set(SCHEMA) | {section for family in PROBLEMS.values() for section in family.sections}


def _is_config_name(node) -> bool:
    name = node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute) else ""
    return bool(re.fullmatch(r"(\w+_)?(cfg|config)", name))


def dict_readers() -> dict[str, list[int]]:
    sections, out = _config_sections(), {}
    for name, path in modules().items():
        lines = [node.lineno for node in ast.walk(ast.parse(path.read_text()))
                 if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant)
                 and node.slice.value in sections and _is_config_name(node.value)]
        if lines:
            out[name] = sorted(lines)
    return out


def test_below_the_edge_the_spec_is_read_by_attribute():
    below = {m: lines for m, lines in dict_readers().items() if m not in DICT_EDGE}
    assert not below, f"read the run spec's attributes (spec.method.N), not config dict keys: {below}"


def test_the_dict_reader_check_can_fail(tmp_path):
    path = tmp_path / "m.py"
    path.write_text("def f(cfg, spec):\n    return cfg['method']['N'], result.config['solver'], spec.method.N, d['method']\n")
    nodes = [n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Subscript)
             and isinstance(n.slice, ast.Constant) and n.slice.value in _config_sections() and _is_config_name(n.value)]
    assert len(nodes) == 2  # cfg['method'] and result.config['solver']; not d['method'], not cfg['method']['N'] twice


# What only reads a result: never the config, the families, the mechanics or CasADi (the views
# draw a result's geometry block; tests/test_result_schema.py runs them in a process without CasADi).
VIEWS = ("kickocp.viz",)
VIEWS_MAY_IMPORT = ("kickocp._version", "kickocp.schema", "kickocp.result", "kickocp.viz")


def config_readers() -> set[str]:
    return {m for m, deps in graph().items() if "kickocp.config" in deps}


def test_config_only_at_the_edge():
    below = sorted(config_readers() - set(CONFIG_EDGE))
    assert not below, f"import kickocp.config only at the edge (CONFIG_EDGE: the CLI, the API); below it: {below}"
    assert set(CONFIG_EDGE) <= set(modules()), "CONFIG_EDGE names a module that does not exist"


def _third_party(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            found.add(node.module.split(".")[0])
    return found - {"kickocp"}


def test_the_views_read_a_result_alone():
    known, g = modules(), graph()
    for name in sorted(known):
        if not any(name == v or name.startswith(v + ".") for v in VIEWS):
            continue
        wrong = sorted(d for d in g[name] if not any(d == a or d.startswith(a + ".") for a in VIEWS_MAY_IMPORT))
        assert not wrong, f"{name} imports {wrong}: a view reads the result (its geometry), not the mechanics"
        assert "casadi" not in _third_party(known[name]), f"{name} imports casadi"


def _architecture_items() -> list[tuple[str, list[str]]]:
    """README.md's Architecture list: (layer name, the kickocp/ paths it names) per numbered item."""
    text = (PACKAGE.parent / "README.md").read_text()
    section = text.split("\n## Architecture\n", 1)[1].split("\n## ", 1)[0].split("\nAdding:", 1)[0]
    items = re.split(r"(?:^|\n)\d+\. ", "1. " + section.split("\n1. ", 1)[1])
    out = []
    for item in items[1:]:
        name = re.match(r"\*\*([a-z_]+)\*\*", item).group(1)
        out.append((name, re.findall(r"`(kickocp/[^`]*)`", item)))
    return out


def _module_of(path: str) -> str | None:
    stem = path.rstrip("/").removesuffix(".py")
    name = stem.replace("/", ".").removesuffix(".__init__")
    return name if name in modules() else None


def test_the_readme_architecture_is_the_layers():
    items = _architecture_items()
    assert [name for name, _ in items] == [name for name, _ in LAYERS], "README.md's Architecture list is not LAYERS"
    for (name, paths), (_, prefixes) in zip(items, LAYERS):
        named = {_module_of(p) for p in paths} - {None}
        assert named == set(prefixes), f"README.md's {name} layer names {sorted(named)}, LAYERS has {prefixes}"


def test_the_package_docstring_defers_to_the_layers():
    # It gives no layer order of its own (one description of the layers: LAYERS, and README's
    # checked copy): it points here, and names no run of modules that could disagree with it.
    doc = kickocp.__doc__
    assert "tests/test_structure.py" in doc and "LAYERS" in doc
    listed = {m for m in re.findall(r"kickocp\.[a-z_]+", doc) if m in modules() and m[8:] not in kickocp.__all__}
    assert len(listed) <= 1, f"the package docstring names modules {sorted(listed)}: their order is LAYERS'"
