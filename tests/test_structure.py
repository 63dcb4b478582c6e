"""The package's structure: one-way layers, no import cycle, small modules.

Every import of every kickocp module is read from its source (ast: function-level imports
count, ``from . import x`` resolves to the module x), so a lazy import cannot hide a cycle or an
upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import kickocp

PACKAGE = Path(kickocp.__file__).parent

# Low to high: a module may import its own layer and the layers below, never one above.
LAYERS = [
    ("foundation", ["kickocp._version", "kickocp.schema", "kickocp.lie", "kickocp.derivatives", "kickocp.progress",
                    "kickocp.threads", "kickocp.block_ldl"]),
    ("models", ["kickocp.models"]),                    # mechanics only: no problem, no solver
    ("problem", ["kickocp.problem"]),                  # the OCP data types
    ("integrators", ["kickocp.integrators"]),          # every integration scheme
    ("nlp", ["kickocp.nlp"]),                          # NLP assembly and structure
    ("transcriptions", ["kickocp.transcriptions"]),    # OCP -> NLP
    ("families", ["kickocp.kicks"]),                   # config sections + builders per problem family
    ("config", ["kickocp.config"]),                    # shared sections, resolve, overrides
    ("result", ["kickocp.result", "kickocp.folders"]),  # the Result data class, its files and folders
    ("verification", ["kickocp.second_order", "kickocp.structured_certificate", "kickocp.verify", "kickocp.escape"]),  # what "solved" is checked against
    ("direct", ["kickocp.solve"]),                     # the direct method
    ("indirect", ["kickocp.indirect"]),                # shooting, warm-started by the direct method
    ("simulation", ["kickocp.simulate", "kickocp.athlete_starts"]),  # athlete_starts: the athlete kicks' default start
    ("methods", ["kickocp.methods"]),                  # method.name -> solve function
    ("starts", ["kickocp.starts"]),                    # initial guesses that need solves (torus map, multi-start)
    ("report", ["kickocp.report"]),                    # every printed summary
    ("viz", ["kickocp.viz"]),
    ("studies", ["kickocp.studies"]),                  # sweeps and multi-starts on Dask (drives the solvers, draws with viz)
    ("export", ["kickocp.export"]),                    # results to other tools (OpenSim)
    ("cli", ["kickocp.cli", "kickocp.__main__"]),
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
    from kickocp.config import METHODS
    from kickocp.methods import METHODS as REGISTRY

    assert tuple(REGISTRY) == METHODS
