"""The layout of r3lib (issue 9): imports run one way, no private names cross modules, modules stay small."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "r3lib"
LAYERS = ["version", "errors", "quiet", "codecache", "paper", "tables", "footer", "report", "model", "problem", "collocation", "indirect", "hybrid", "studies", "benchmark",
          "plots", "sweep", "cli", "__main__"]
"""The layers from the bottom up: a module may import only from its own layer or from lower ones."""

MAX_LINES = 450


def _modules() -> dict[str, Path]:
    return {".".join(p.relative_to(ROOT.parent).with_suffix("").parts): p for p in ROOT.rglob("*.py")}


def _imports(name: str, path: Path) -> list[tuple[str, list[str]]]:
    """(imported r3lib module, imported names) of every import statement in a module."""
    package = name.removesuffix(".__init__") if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "r3lib" or (node.level and not node.module):  # from . import a, b: the modules a, b
                out += [(f"{target}.{a.name}", []) for a in node.names]
            elif target.startswith("r3lib"):
                out.append((target, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names if a.name.startswith("r3lib")]
    return out


def _layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 else len(LAYERS)


@pytest.mark.parametrize("name", sorted(_modules()))
def test_imports_run_from_the_model_up(name):
    if name == "r3lib.__init__":
        return  # the public API re-exports every layer
    for target, _ in _imports(name, _modules()[name]):
        assert _layer(target) <= _layer(name), f"{name} (layer {_layer(name)}) imports {target}"


def test_no_import_cycles():
    graph = {name: {t for t, _ in _imports(name, path)} for name, path in _modules().items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt not in graph:
                continue
            assert state.get(nxt) != 1, "import cycle: " + " -> ".join(trail + [node, nxt])
            if nxt not in state:
                visit(nxt, trail + [node])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


@pytest.mark.parametrize("name", sorted(_modules()))
def test_no_private_names_cross_modules(name):
    for target, names in _imports(name, _modules()[name]):
        private = [n for n in names if n.startswith("_") and not n.endswith("__")]
        assert not private, f"{name} imports private names {private} from {target}"


@pytest.mark.parametrize("name", sorted(_modules()))
def test_modules_stay_small(name):
    lines = len(_modules()[name].read_text().splitlines())
    assert lines <= MAX_LINES, f"{name} has {lines} lines"
