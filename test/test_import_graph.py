"""The package's import graph: no import cycle and no private name imported across packages
(DESIGN "Layers": dependencies go one way, no private name crosses a package).

An ``ast`` walk of every import of eaob_teleop, at module level and inside functions, relative
imports resolved. What the layout redesign still has to remove is listed in ``KNOWN_PRIVATE``
(docs/redesign_plan.md); anything beyond it fails, and an entry that no longer occurs fails
too, so the list only shrinks.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "eaob_teleop"

#: (importing module, imported module, name): private names imported across packages today
KNOWN_PRIVATE: set[tuple[str, str, str]] = set()


def _unit(module: str) -> str:
    """The package a module belongs to: eaob_teleop.<first component>."""
    parts = module.split(".")
    return ".".join(parts[:2])


def _modules() -> dict[str, Path]:
    out = {}
    for f in PKG.rglob("*.py"):
        rel = f.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _imports(mods: dict[str, Path]):
    """(importer, imported module, name or None) for every import statement, and for every
    ``alias._name`` attribute read on an imported package module (``from .. import plots as P;
    P._plt``: a private name reached across packages all the same)."""
    for mod, f in mods.items():
        is_pkg = f.name == "__init__.py"
        tree = ast.parse(f.read_text(encoding="utf-8"), str(f))
        aliases: dict[str, str] = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("eaob_teleop"):
                        if a.asname:
                            aliases[a.asname] = a.name
                        yield mod, a.name, None
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = base[:len(base) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if not target.startswith("eaob_teleop"):
                    continue
                for a in node.names:
                    sub = f"{target}.{a.name}"
                    if sub in mods:                    # `from . import config`: a module
                        aliases[a.asname or a.name] = sub
                        yield mod, sub, None
                    else:
                        yield mod, target, a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                yield mod, aliases[node.value.id], node.attr


def _graph():
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    private = set()
    for src, dst, name in _imports(mods):
        while dst not in mods and "." in dst:          # a name of a package's __init__
            dst = dst.rsplit(".", 1)[0]
        if dst in mods and dst != src:
            edges[src].add(dst)
        if _unit(src) == _unit(dst):
            continue
        last = dst.rsplit(".", 1)[-1]
        if name is not None and name.startswith("_") and not name.startswith("__"):
            private.add((src, dst, name))
        elif last.startswith("_") and not last.startswith("__"):
            private.add((src, dst, name or "*"))
    return mods, edges, private


def _sccs(edges: dict[str, set[str]]) -> list[set[str]]:
    """Tarjan's strongly connected components with more than one module."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    import sys
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, 10_000))
    try:
        for v in edges:
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(old)
    return out


def test_the_walk_sees_the_package():
    mods, edges, _ = _graph()
    assert len(mods) > 70 and sum(len(v) for v in edges.values()) > 200
    assert "eaob_teleop.safety" in edges["eaob_teleop.nodes.device"]      # a known edge


def test_no_import_cycle():
    _, edges, _ = _graph()
    assert _sccs(edges) == []


def test_no_new_private_import_across_packages():
    _, _, private = _graph()
    assert private - KNOWN_PRIVATE == set(), sorted(private - KNOWN_PRIVATE)
    assert KNOWN_PRIVATE - private == set(), ("gone: take them off KNOWN_PRIVATE",
                                              sorted(KNOWN_PRIVATE - private))


#: DESIGN "Layers": a package may import its own layer and the layers before it, never a later
#: one (models -> estimation / control / network -> sim -> scenario -> run -> replay / bench /
#: launch -> cli / nodes). native/ serves estimation and sim; safety/ serves the nodes and replay.
LAYERS = [
    {"eaob_teleop", "eaob_teleop.errors", "eaob_teleop.checks"},
    {"eaob_teleop.native", "eaob_teleop.models"},
    {"eaob_teleop.estimation", "eaob_teleop.control", "eaob_teleop.network"},
    {"eaob_teleop.sim"},
    {"eaob_teleop.scenario"},
    {"eaob_teleop.run", "eaob_teleop.bag", "eaob_teleop.safety"},
    {"eaob_teleop.replay", "eaob_teleop.launch"},
    {"eaob_teleop.nodes"},
    {"eaob_teleop.bench", "eaob_teleop.cli"},
]

#: (importing package, imported package): the deliberate exceptions, with the reason
UPWARD_ALLOWED = {
    # the graph-up probe the launcher starts runs as a node process and dies with the launcher
    ("eaob_teleop.launch", "eaob_teleop.nodes"),
}


def _layer(module: str) -> int:
    unit = _unit(module)
    for i, layer in enumerate(LAYERS):
        if unit in layer:
            return i
    raise AssertionError(f"{unit} is in no layer of LAYERS (DESIGN 'Layers'): place it")


def test_imports_follow_the_layer_order():
    mods, edges, _ = _graph()
    upward = sorted((src, dst) for src, dsts in edges.items() for dst in dsts
                    if _layer(dst) > _layer(src) and (_unit(src), _unit(dst)) not in UPWARD_ALLOWED)
    assert upward == [], upward


def test_bag_is_format_only():
    """bag/ imports nothing of the package but errors and itself."""
    _, edges, _ = _graph()
    out = sorted((s, d) for s, ds in edges.items() if _unit(s) == "eaob_teleop.bag" for d in ds
                 if _unit(d) not in ("eaob_teleop.bag", "eaob_teleop.errors"))
    assert out == [], out
