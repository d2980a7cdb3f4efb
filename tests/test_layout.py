"""The package's module graph has no cycle: every `mtimdp_cli` module is parsed with `ast` and
each import of a `mtimdp_cli` module (at module level, inside functions and under
``TYPE_CHECKING`` alike) is an edge."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "mtimdp_cli"

#: Edges the graph is allowed to keep, each with the reason (none today).
ALLOWED: set[tuple[str, str]] = set()


def _modules() -> dict[str, tuple[Path, list[str]]]:
    """Module name -> (file, the package its relative imports start from)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
            package = parts
        else:
            package = parts[:-1]
        out[".".join(parts)] = (path, package)
    return out


def _resolve(name: str, modules: dict) -> str | None:
    while name not in modules and "." in name:
        name = name.rsplit(".", 1)[0]
    return name if name in modules else None


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {}
    for name, (path, package) in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                # `from pkg import sub` imports the submodule; `from mod import name` the module
                targets.update(f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod
                               for a in node.names)
        resolved = {_resolve(t, modules) for t in targets if t.split(".")[0] == "mtimdp_cli"}
        graph[name] = {t for t in resolved if t is not None and t != name
                       and (name, t) not in ALLOWED}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_the_module_graph_is_acyclic():
    graph = import_graph()
    found = cycles(graph)
    detail = [f"{c}: " + "; ".join(f"{a} -> {sorted(graph[a] & set(c))}" for a in c)
              for c in found]
    assert not found, "import cycles:\n" + "\n".join(detail)


def test_the_graph_sees_function_level_and_relative_imports():
    graph = import_graph()
    assert "mtimdp_cli.config_model" in graph["mtimdp_cli.budget"]  # inside a function
    assert "mtimdp_cli.zonotope" in graph["mtimdp_cli.system"]  # inside a method
    assert "mtimdp_cli.errors" in graph["mtimdp_cli.cli.group"]  # `from ..errors import`
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_names_set_on_enabled_actions_reach_the_modules_that_hold_them(monkeypatch):
    """enabled_actions re-exports the names of its parts; setting one there (as tests'
    monkeypatch does) sets it where the code that reads it lives."""
    import mtimdp_cli.enabled_actions as ea
    from mtimdp_cli import candidates, counting, cover

    before = candidates.CHUNK_CANDIDATES
    with monkeypatch.context() as mp:
        mp.setattr(ea, "CHUNK_CANDIDATES", 7)
        mp.setattr(ea, "_filtered_cover", None)
        assert candidates.CHUNK_CANDIDATES == counting.CHUNK_CANDIDATES == 7
        assert cover._filtered_cover is None and ea._filtered_cover is None
    assert candidates.CHUNK_CANDIDATES == counting.CHUNK_CANDIDATES == before
    assert cover._filtered_cover is ea._filtered_cover is not None
