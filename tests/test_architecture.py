"""The package's layering (docs/ARCHITECTURE.md): imports point down, no file-level cycle,
at most 8 top-level modules, and every docstring example runs."""

from __future__ import annotations

import ast
import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import shadowpose

SRC = Path(shadowpose.__file__).parent
#: Layer of each part of the package, lowest first; an import may only point to its own
#: layer or a lower one. The package's own __init__ is the tiny public API over all of it.
LAYERS = [
    ("foundations", ["errors", "registry", "checks", "io", "assets", "runs", "data"]),
    ("core", ["pose", "film", "enhance", "metrics", "signals"]),
    ("product", ["stream", "privacy"]),
    ("experiments", ["experiments"]),
    ("apps", ["cli", "demo", "__init__"]),
]
LAYER_OF = {part: k for k, (_, parts) in enumerate(LAYERS) for part in parts}


def modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        out[".".join(rel.parts).removesuffix(".__init__")] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """Module → the package's modules it imports (inside functions too)."""
    mods = modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                base = package.split(".")
                if node.level:
                    base = base[: len(base) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                names = [target] + [f"{target}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                while name and name not in mods:
                    name = name.rpartition(".")[0]
                # a submodule importing its own package's __init__ is the package's re-export
                if name and name != mod and not (mods[name].name == "__init__.py" and mod.startswith(name + ".")):
                    graph[mod].add(name)
    return graph


def layer(mod: str) -> int:
    parts = mod.split(".")
    return LAYER_OF["__init__" if len(parts) == 1 else parts[1]]


def test_every_part_of_the_package_has_a_layer():
    tops = {m.split(".")[1] for m in modules() if "." in m}
    assert tops <= set(LAYER_OF), f"not in LAYERS (docs/ARCHITECTURE.md): {sorted(tops - set(LAYER_OF))}"


def test_imports_point_down():
    upward = sorted(f"{m} -> {t}" for m, targets in import_graph().items() for t in targets if layer(t) > layer(m))
    assert not upward, "imports that point up a layer:\n" + "\n".join(upward)


def test_no_import_cycle_among_files():
    graph = import_graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state and (cycle := visit(t)):
                return cycle
        state[m] = 2
        stack.pop()
        return None

    for m in sorted(graph):
        if m not in state:
            cycle = visit(m)
            assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_graph_finds_imports_inside_functions_and_upward_ones():
    """The checks above can fail: a lazily imported app module is an upward import."""
    graph = import_graph()
    assert "shadowpose.enhance.weights" in graph["shadowpose.enhance"]          # inside a function
    assert layer("shadowpose.cli") > layer("shadowpose.pose.openpose")
    assert layer("shadowpose.experiments.evaluate") > layer("shadowpose.privacy.audit")


def test_at_most_eight_top_level_modules():
    top = sorted(p.stem for p in SRC.glob("*.py") if p.name != "__init__.py")
    assert len(top) <= 8, top


def _all_modules():
    return sorted(m.name for m in pkgutil.walk_packages(shadowpose.__path__, "shadowpose."))


@pytest.mark.parametrize("name", _all_modules())
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} docstring examples of {name} failed"
