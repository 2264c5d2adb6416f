"""The dependency order of docs/architecture.md, checked against the code: every `crate::` path of
the Rust core and every import of the Python package (function-level ones included) goes to the
module's own layer or below, the imports form no circle, and the tables name every module and
nothing else. The tables in the doc are the one statement of the order; this file only reads them.
Pure Python: no build needed."""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Dict, List, Optional, Set, Tuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
CRATE = ROOT / "crates" / "handeye" / "src"
PACKAGE = ROOT / "python" / "handeye"

Graph = Dict[str, Set[str]]

# Arrows that break the order today, each with why it is not mended yet. The test fails when one
# of them is gone, so that the list stays true.
KNOWN_EXCEPTIONS: Dict[str, Dict[Tuple[str, str], str]] = {
    "rust": {},
    "python": {},
}


def layer_table(language: str) -> Dict[str, int]:
    """Module -> layer number, from the table between the doc's `layers:<language>` markers."""
    text = DOC.read_text(encoding="utf-8")
    start, end = f"<!-- layers:{language}:start -->", f"<!-- layers:{language}:end -->"
    assert start in text and end in text, f"docs/architecture.md lacks the {language} layer table"
    block = text.split(start, 1)[1].split(end, 1)[0]
    rows = re.findall(r"^\|\s*(\d+)[^|]*\|\s*`([^`]+)`\s*\|", block, re.M)
    table: Dict[str, int] = {}
    for layer, module in rows:
        assert module not in table, f"{module} is in the {language} table twice"
        table[module] = int(layer)
    assert table, f"the {language} layer table has no rows"
    return table


# ---- Rust --------------------------------------------------------------------------------------

STRING = re.compile(r'"(?:\\.|[^"\\])*"')


def rust_code(text: str) -> str:
    """The source without string literals and comments (doc comments name modules freely)."""
    lines = []
    for line in text.splitlines():
        line = STRING.sub('""', line)
        lines.append(line.split("//", 1)[0])
    return "\n".join(lines)


def rust_paths(text: str) -> Set[str]:
    """The first name after every `crate::` in the code, `use crate::{a, b}` included."""
    code = rust_code(text)
    names = set(re.findall(r"\bcrate::(\w+)", code))
    for group in re.findall(r"\bcrate::\{([^}]*)\}", code):
        names.update(re.findall(r"(?:^|,)\s*(\w+)", group))
    return names


def root_reexports(lib: str) -> Dict[str, str]:
    """Name -> module for the crate root's `pub use module::{...}` lines."""
    out: Dict[str, str] = {}
    for module, names in re.findall(r"^pub use (\w+)::\{?([^;}]*)\}?;", rust_code(lib), re.M):
        for name in re.findall(r"\w+", names):
            out[name] = module
    return out


def rust_module_of(path: Path) -> Optional[str]:
    """The top-level module a source file belongs to (None for lib.rs)."""
    rel = path.relative_to(CRATE)
    if rel.parts == ("lib.rs",):
        return None
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def rust_graph() -> Graph:
    lib = (CRATE / "lib.rs").read_text(encoding="utf-8")
    modules = set(re.findall(r"^pub mod (\w+);", lib, re.M))
    reexports = root_reexports(lib)
    graph: Graph = {m: set() for m in modules}
    for path in sorted(CRATE.rglob("*.rs")):
        module = rust_module_of(path)
        if module is None:
            continue
        assert module in modules, f"{path.relative_to(ROOT)} is not under a module lib.rs declares"
        for name in rust_paths(path.read_text(encoding="utf-8")):
            target = name if name in modules else reexports.get(name)
            assert target is not None, f"{path.relative_to(ROOT)}: crate::{name} is neither a module nor re-exported"
            if target != module:
                graph[module].add(target)
    return graph


# ---- Python ------------------------------------------------------------------------------------

def python_files() -> Dict[str, Path]:
    """Dotted module name (relative to the package; `handeye` for its __init__) -> file."""
    out: Dict[str, Path] = {}
    for path in sorted(PACKAGE.rglob("*.py")) + [PACKAGE / "_core.pyi"]:
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts) or "handeye"] = path
    return out


def python_imports(source: str, module: str, is_package: bool, known: Set[str]) -> Set[str]:
    """The package's modules that `module` imports (`from .x import y` counts as x.y when that is
    a module, else as x); a target that is no module is reported as `?name`."""
    here = [] if module == "handeye" else module.split(".")
    package = here if is_package else here[:-1]
    found: Set[str] = set()

    def resolve(parts: List[str]) -> str:
        name = ".".join(parts) or "handeye"
        return name if name in known else "?" + name

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                target = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "handeye":
                target = node.module.split(".")[1:]
            else:
                continue
            for alias in node.names:
                sub = ".".join(target + [alias.name])
                found.add(sub if sub in known else resolve(target))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "handeye":
                    found.add(resolve(parts[1:]))
    found.discard(module)
    return found


def python_graph() -> Graph:
    files = python_files()
    known = set(files)
    return {
        module: python_imports(path.read_text(encoding="utf-8"), module, path.name == "__init__.py", known)
        for module, path in files.items()
    }


# ---- The checks --------------------------------------------------------------------------------

def upward_arrows(graph: Graph, layers: Dict[str, int], allowed: Set[Tuple[str, str]]) -> List[str]:
    return sorted(
        f"{a} (layer {layers[a]}) uses {b} (layer {layers[b]})"
        for a, targets in graph.items()
        for b in targets
        if a in layers and b in layers and layers[b] > layers[a] and (a, b) not in allowed
    )


def find_cycle(graph: Graph, allowed: Set[Tuple[str, str]]) -> Optional[List[str]]:
    """One circle of imports (as a path that ends where it starts), or None."""
    state: Dict[str, int] = {}  # 1: on the current path, 2: done
    path: List[str] = []

    def visit(node: str) -> Optional[List[str]]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if (node, nxt) in allowed:
                continue
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        path.pop()
        return None

    for start in sorted(graph):
        if start not in state:
            found = visit(start)
            if found:
                return found
    return None


GRAPHS = {"rust": rust_graph, "python": python_graph}


@pytest.mark.parametrize("language", sorted(GRAPHS))
def test_the_table_names_every_module_and_nothing_else(language):
    graph, layers = GRAPHS[language](), layer_table(language)
    missing, stale = sorted(set(graph) - set(layers)), sorted(set(layers) - set(graph))
    assert not missing, f"modules without a row in docs/architecture.md ({language}): {missing}"
    assert not stale, f"rows of docs/architecture.md ({language}) naming no module: {stale}"


def test_python_imports_name_real_modules():
    bad = {m: sorted(t for t in targets if t.startswith("?")) for m, targets in python_graph().items()}
    bad = {m: t for m, t in bad.items() if t}
    assert not bad, f"imports of modules that do not exist: {bad}"


@pytest.mark.parametrize("language", sorted(GRAPHS))
def test_no_module_uses_a_layer_above_it(language):
    allowed = set(KNOWN_EXCEPTIONS[language])
    arrows = upward_arrows(GRAPHS[language](), layer_table(language), allowed)
    assert not arrows, "imports against the order of docs/architecture.md:\n" + "\n".join(arrows)


@pytest.mark.parametrize("language", sorted(GRAPHS))
def test_no_circle_of_imports(language):
    cycle = find_cycle(GRAPHS[language](), set(KNOWN_EXCEPTIONS[language]))
    assert cycle is None, "modules using each other: " + " -> ".join(cycle or [])


@pytest.mark.parametrize("language", sorted(GRAPHS))
def test_known_exceptions_still_exist(language):
    graph = GRAPHS[language]()
    gone = [edge for edge in KNOWN_EXCEPTIONS[language] if edge[1] not in graph.get(edge[0], set())]
    assert not gone, f"mended, so remove them from KNOWN_EXCEPTIONS: {gone}"


# ---- The parsers and checks on small inputs, so that a broken parser cannot pass quietly -----------

def test_rust_paths_skip_comments_and_strings():
    text = (
        "use crate::geometry::DualQuat;\n"
        "/// See [`crate::calibrate()`].\n"
        'let s = "crate::stream"; // crate::plan\n'
        "let r = crate::rng::Rng::new(1);\n"
        "use crate::{motion, residuals::within};\n"
    )
    assert rust_paths(text) == {"geometry", "rng", "motion", "residuals"}


def test_python_imports_resolve_relative_and_function_level_imports():
    known = {"handeye", "api", "errors", "io", "io.textfile", "vision", "vision.board"}
    source = (
        "from ..errors import InvalidInputError\n"
        "from . import board\n"
        "from ..io import load_poses\n"
        "def f():\n"
        "    from ..api import calibrate\n"
        "    from ..io.missing import x\n"
        "    import handeye.io.textfile\n"
    )
    found = python_imports(source, "vision.detect", False, known)
    assert found == {"errors", "vision.board", "io", "api", "?io.missing", "io.textfile"}
    assert python_imports("from . import __version__\n", "cli", False, known) == {"handeye"}


def test_the_checks_catch_an_upward_arrow_and_a_circle():
    layers = {"low": 0, "mid": 1, "high": 2}
    graph = {"low": {"high"}, "mid": {"low"}, "high": {"mid"}}
    assert upward_arrows(graph, layers, set()) == ["low (layer 0) uses high (layer 2)"]
    assert upward_arrows(graph, layers, {("low", "high")}) == []
    assert find_cycle(graph, set()) == ["high", "mid", "low", "high"]
    assert find_cycle(graph, {("low", "high")}) is None
