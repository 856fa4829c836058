"""The layering of docs/architecture.md, enforced: every ``lanro`` import (at the top of a module or
inside a function) goes down the layers or stays inside its own package, with no sideways step between
the stages, and no modules import each other in a circle."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "src"

# layer of each part of the package; a part may import its own modules and any lower layer
FOUNDATION = (
    "lanro",
    "version",
    "atomic",
    "ownership",
    "settings",
    "locking",
    "file_hashes",
    "commands",
    "progress",
    "stopping",
    "threads",
    "devices",
)
LAYERS: dict[str, int] = {
    **dict.fromkeys(FOUNDATION, 0),
    "env": 1,
    "datasets": 2,
    "agent": 3,
    "hipss": 3,
    "hindsight": 3,
    "runtime": 4,
    "collect": 5,
    "relabel": 5,
    "train": 5,
    "eval": 5,
    "demo": 6,
    "entry": 6,
}
# the package itself registers the environment ids on import, as gymnasium users expect (docs/environment.md)
ROOT_HOOKS = {("lanro", "lanro.env.registration")}


def module_name(path: Path) -> str:
    """``lanro.x.y`` for ``src/lanro/x/y.py`` (a package's ``__init__`` is the package)."""
    parts = list(path.relative_to(SOURCE).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def part_of(module: str) -> str:
    """The part of the package a module belongs to: ``lanro.train.cli`` -> ``train``; the console
    scripts' package ``lanro_entry`` (outside ``lanro``, docs/architecture.md) -> ``entry``."""
    if module.split(".")[0] == "lanro_entry":
        return "entry"
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "lanro"


def imports_of(path: Path) -> set[str]:
    """Every ``lanro`` module ``path`` imports, wherever in the file (``from a import b`` counts ``a.b``
    when ``a.b`` is a module)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.split(".")[0] == "lanro")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "lanro":
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the ``lanro`` modules it imports (only names that are modules)."""
    files = {module_name(path): path for path in SOURCE.rglob("*.py")}
    return {module: imports_of(path) & files.keys() - {module} for module, path in files.items()}


def violations(graph: dict[str, set[str]]) -> list[str]:
    """Every import that goes up a layer or sideways into another part."""
    found = []
    for module, targets in sorted(graph.items()):
        here = part_of(module)
        for target in sorted(targets):
            there = part_of(target)
            if here == there or (module, target) in ROOT_HOOKS:
                continue
            if LAYERS[there] >= LAYERS[here] and not (LAYERS[here] == LAYERS[there] == 0):
                found.append(f"{module} imports {target} ({here} may not use {there})")
    return found


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return groups


def test_every_part_of_the_package_has_a_layer():
    parts = {part_of(module) for module in import_graph()}
    unplaced = parts - LAYERS.keys()
    assert not unplaced, f"give these a layer here and in docs/architecture.md: {unplaced}"


def test_imports_only_go_down_the_layers():
    assert violations(import_graph()) == []


def test_the_console_scripts_import_nothing_of_the_package_before_their_guard():
    """A console script imports its entry module before calling it; only a module outside ``lanro``
    can catch the Ctrl-C that ``lanro/__init__.py`` holds back while gymnasium loads."""
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    assert {target.split(":")[0] for target in scripts.values()} == {"lanro_entry"}
    tree = ast.parse((SOURCE / "lanro_entry" / "__init__.py").read_text(encoding="utf-8"))
    top_level = [n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]
    names = [getattr(n, "module", None) or a.name for n in top_level for a in n.names]
    assert not [name for name in names if name.split(".")[0] == "lanro"]


def test_no_modules_import_each_other_in_a_circle():
    assert circles(import_graph()) == []


def test_the_architecture_document_names_every_part():
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    missing = [part for part in LAYERS if part != "lanro" and f"`{part}`" not in text]
    assert missing == []


@pytest.mark.parametrize(
    ("module", "target"),
    [
        ("lanro.eval.policy_eval", "lanro.train.online"),  # a stage into another stage
        ("lanro.collect.episodes", "lanro.eval.policy_eval"),
        ("lanro.datasets.reader", "lanro.runtime.seeds"),  # upwards
        ("lanro.agent.policy", "lanro.hipss.model"),  # sideways between libraries
        ("lanro.env.core", "lanro.datasets.episode"),
    ],
)
def test_the_rule_catches_a_wrong_import(module, target):
    graph = import_graph()
    graph[module] = graph[module] | {target}
    here, there = part_of(module), part_of(target)
    assert violations(graph) == [f"{module} imports {target} ({here} may not use {there})"]


def test_the_rule_catches_a_circle_within_a_part():
    graph = import_graph()
    graph["lanro.collect.config"] = graph["lanro.collect.config"] | {"lanro.collect.collector"}
    assert any("lanro.collect.config" in group for group in circles(graph))
    assert violations({"lanro.train.online": {"lanro.hindsight.relabelling"}}) == []  # a library below


def test_no_stage_imports_another_stage():
    wrong = violations({"lanro.train.online": {"lanro.relabel.pipeline"}})
    assert wrong == ["lanro.train.online imports lanro.relabel.pipeline (train may not use relabel)"]
