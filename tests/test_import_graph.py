"""The package's modules import each other in one direction: no cycle, counting imports made only for type
checking or inside functions, so that every layer can be read and tested without the ones above it."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "torchrl_lb"


def import_graph() -> dict[str, set[str]]:
    """module -> the package's modules it imports (``from a.b import c`` names ``a.b.c`` if that is a module,
    else ``a.b``), from the source alone."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path

    def owner(name: str) -> str:
        while name not in modules:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        imported = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + [base]).strip(".")
                if base.split(".")[0] == "torchrl_lb":
                    imported |= {
                        f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else owner(base)
                        for alias in node.names
                    }
            elif isinstance(node, ast.Import):
                imported |= {owner(alias.name) for alias in node.names if alias.name.split(".")[0] == "torchrl_lb"}
        graph[name] = imported - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in graph.get(node, ()):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while not component or component[-1] != node:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_package_has_no_import_cycle():
    graph = import_graph()
    assert "torchrl_lb.data.writers" in graph and "torchrl_lb.trainer.config" in graph  # it read the package
    assert cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_writer_does_not_import_the_transform_and_the_config_not_the_methods():
    graph = import_graph()
    assert "torchrl_lb.transforms.return_to_go" not in graph["torchrl_lb.data.writers"]
    assert "torchrl_lb.data.writers" in graph["torchrl_lb.transforms.return_to_go"]
    assert not {name for name in graph["torchrl_lb.trainer.config"] if name.startswith("torchrl_lb.trainer.methods")}
