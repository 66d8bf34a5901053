"""The package's import graph has no cycle, counting imports inside functions too (a lazy
import that breaks a cycle at run time still ties the two modules together)."""

import ast
from pathlib import Path

import warpballoon

ROOT = Path(warpballoon.__file__).parent
SCENES = ROOT.parent / "scenes"


def modules() -> dict[str, Path]:
    found = {}
    for base, prefix in ((ROOT, "warpballoon"), (SCENES, "warpballoon.scenes")):
        for f in base.rglob("*.py"):
            parts = list(f.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if prefix == "warpballoon" and parts[:1] == ["scenes"]:
                continue
            found[".".join([prefix, *parts])] = f
    return found


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        out |= {t for t in targets if t in known and t != name}
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_graph_sees_the_imports():
    mods = modules()
    graph = {n: imports(n, p, set(mods)) for n, p in mods.items()}
    assert "warpballoon.model" in graph["warpballoon.membrane"]
    assert "warpballoon.scenes" in graph["warpballoon.cli"]  # an import inside main()
    assert "warpballoon.reference.ogden" in graph["warpballoon.reference.plates"]  # relative, one level
    assert "warpballoon.materials" in graph["warpballoon.reference.hgo"]  # relative, two levels
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]


def test_no_import_cycle():
    mods = modules()
    graph = {n: imports(n, p, set(mods)) for n, p in mods.items()}
    assert cycles(graph) == []
