"""The package layout: imports point one way (lower layers never import higher ones), no
cycles, and the code cites docs in the repository, never a file outside it."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "quadmpc"
REPO = SRC.parents[1]

#: Layer of each top-level module or subpackage of quadmpc; a module may import only its own
#: layer's siblings' lower layers (and itself). ``quadmpc/__init__.py`` re-exports from
#: everywhere and is exempt.
LAYERS = {
    "errors": 0,
    "_interrupt": 0,
    "_lifeline": 0,
    "_validate": 0,
    "_threads": 0,
    "result": 0,
    "_forkserver": 1,
    "model": 1,
    "references": 1,
    "mpc": 2,
    "estimation": 2,
    "control": 3,
    "adrc": 3,
    "simulation": 4,
    "io": 5,
    "cli": 6,
    "_warmup": 6,
    "__main__": 7,
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, module: str) -> set[str]:
    """Every quadmpc module imported at run time (function-level imports included, blocks
    under ``if TYPE_CHECKING:`` excluded)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names if a.name.startswith("quadmpc"))
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    anchor = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join([*anchor, base] if base else anchor)
                if base.startswith("quadmpc"):
                    found.add(base)
                    found.update(f"{base}.{a.name}" for a in child.names)
            visit(child)

    visit(tree)
    return found


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {
        name: {dep for dep in _imports(path, name) if dep in mods and dep != name}
        for name, path in mods.items()
    }


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def test_every_top_level_part_has_a_layer():
    parts = {p.stem if p.is_file() else p.name for p in SRC.iterdir()}
    parts -= {"__init__", "__pycache__", "scenarios", "py"}
    assert parts == set(LAYERS), sorted(parts ^ set(LAYERS))


def _upward(graph: dict[str, set[str]]) -> list[str]:
    wrong = []
    for module, deps in graph.items():
        here = _layer(module)
        if here is None:
            continue
        for dep in deps:
            there = _layer(dep)
            if there is not None and there > here:
                wrong.append(f"{module} (layer {here}) imports {dep} (layer {there})")
    return wrong


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def dfs(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if dep.startswith(node + "."):
                continue  # a package's __init__ importing its own submodules
            if node.startswith(dep + "."):
                continue  # a submodule importing names of its own package's __init__
            if state.get(dep) == 1:
                cycles.append([*stack[stack.index(dep) :], dep])
            elif state.get(dep) is None:
                dfs(dep)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if state.get(node) is None:
            dfs(node)
    return cycles


def test_imports_point_down_the_layers():
    wrong = _upward(_graph())
    assert not wrong, "\n".join(wrong)


def test_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_the_checks_catch_what_they_look_for(tmp_path):
    """An upward import, a function-level cycle and a TYPE_CHECKING-only import, read from
    real source text: the first two are found, the third is not an import at run time."""
    (tmp_path / "a.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from quadmpc.cli import app\n"
        "def f():\n    from quadmpc.io.scenario import load_scenario\n"
    )
    found = _imports(tmp_path / "a.py", "quadmpc.model.a")
    assert "quadmpc.io.scenario" in found and "quadmpc.cli" not in found
    assert _upward({"quadmpc.model.a": found})
    assert _cycles({"quadmpc.model.a": {"quadmpc.model.b"}, "quadmpc.model.b": {"quadmpc.model.a"}})
    assert not _cycles({"quadmpc.model": {"quadmpc.model.a"}, "quadmpc.model.a": {"quadmpc.model"}})


@pytest.mark.parametrize("path", sorted(SRC.rglob("*.py")), ids=lambda p: p.name)
def test_code_cites_documents_inside_the_repository(path):
    text = path.read_text(encoding="utf-8")
    assert "DESIGN.md" not in text, f"{path} cites DESIGN.md, which is not in the repository"
    for doc in re.findall(r"docs/[\w./-]+\.md", text):
        assert (REPO / doc).is_file(), f"{path} cites {doc}, which does not exist"
