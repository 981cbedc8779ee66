"""The package's import graph: no circles, and no layer imports a higher one.

The graph is read from the sources with ``ast`` (every ``import``, at module level or inside a function, so
an import moved into a function to dodge a circle still counts). Layers, lowest first (docs/architecture.md):
base modules and ``geometry``; ``diagram``; ``periodic`` and ``solid``; ``mechanics``; ``specs`` (the typed
settings of the layers above, built on the lower layers' objects); ``design``, ``grading`` and ``catalog``;
``jobs``, ``commands`` and the CLI. The package's ``__init__`` is the public
facade on top of every layer.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "backend" / "starvoronoi"

LAYERS = {
    "config": 0, "_checks": 0, "_jit_cache": 0, "_folder_lock": 0, "io": 0, "geometry": 0,
    "diagram": 1,
    "periodic": 2, "solid": 2,
    "mechanics": 3,
    "specs": 4,
    "design": 5, "grading": 5, "catalog": 5,
    "jobs": 6, "commands": 6, "cli": 6, "__main__": 6,
}
"""Layer of each top-level module or subpackage of ``starvoronoi``."""


def module_files(package_dir):
    """``{dotted module name: source path}`` of every module of the package."""
    modules = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = ("starvoronoi",) + path.relative_to(package_dir).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _imported_names(tree, module, is_package):
    """Every dotted name the module imports: ``(target, names imported from it)``."""
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module
            yield target, tuple(alias.name for alias in node.names)


def import_graph(package_dir=PACKAGE):
    """``{module: set of package modules it imports}``; ``from m import name`` counts as importing the
    submodule ``m.name`` where that is a module, else ``m`` itself."""
    modules = module_files(package_dir)
    graph = {}
    for module, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        edges = set()
        for target, names in _imported_names(tree, module, path.name == "__init__.py"):
            submodules = [f"{target}.{name}" for name in names if f"{target}.{name}" in modules]
            edges.update(submodules)
            if target in modules and (not names or len(submodules) < len(names)):
                # ``import m``, or names that are not submodules: they come from ``m`` itself
                edges.add(target)
        # importing ``p.q.m`` runs the packages' ``__init__`` first: ``p.q`` (the facade ``starvoronoi`` and the
        # importer's own packages, already running, aside)
        edges.update(parent for edge in list(edges) for parent in _parents(edge)
                     if parent != "starvoronoi" and not module.startswith(parent + "."))
        edges.discard(module)
        graph[module] = edges
    return graph


def _parents(module):
    """``a.b.c`` -> ``a``, ``a.b``."""
    parts = module.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def import_cycles(graph):
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def layer_of(module, graph):
    """The layer of a package module; the facade ``starvoronoi`` is on the highest layer it imports."""
    if module == "starvoronoi":
        return max(layer_of(m, graph) for m in graph[module])
    return LAYERS[module.split(".")[1]]


def upward_imports(graph):
    """``(importer, imported)`` pairs where a module imports one of a higher layer."""
    return sorted((a, b) for a, edges in graph.items() for b in edges
                  if a != "starvoronoi" and layer_of(b, graph) > layer_of(a, graph))


def test_every_top_level_module_has_a_layer():
    tops = {module.split(".")[1] for module in import_graph() if "." in module}
    assert tops <= set(LAYERS), f"assign a layer to {sorted(tops - set(LAYERS))} in LAYERS"


def test_the_package_has_no_import_circles():
    cycles = import_cycles(import_graph())
    assert not cycles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_no_layer_imports_a_higher_one():
    upward = upward_imports(import_graph())
    assert not upward, "imports of a higher layer:\n" + "\n".join(f"{a} -> {b}" for a, b in upward)


@pytest.mark.parametrize("source, cycle", [
    ({"a.py": "from . import b\n", "b.py": "def f():\n    from .a import g\n"}, True),
    ({"a.py": "from .b import x\n", "b.py": "import numpy\n"}, False),
    ({"a.py": "from starvoronoi.c import d\n", "b.py": "", "c/__init__.py": "from .d import y\n",
      "c/d.py": "from starvoronoi.a import z\n"}, True),
    ({"a.py": "import starvoronoi.c.d\n", "c/__init__.py": "from starvoronoi import a\n", "c/d.py": ""}, True),
])
def test_the_graph_sees_relative_absolute_and_function_level_imports(tmp_path, source, cycle):
    """The oracle itself: circles through a function-level import, a relative import and a submodule named
    in ``from package import submodule`` or run by a package's ``__init__`` are found; a plain chain is not a
    circle."""
    for name, text in source.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    (tmp_path / "__init__.py").write_text("")
    assert bool(import_cycles(import_graph(tmp_path))) == cycle


def test_upward_imports_are_found():
    graph = {"starvoronoi": {"starvoronoi.mechanics.m"}, "starvoronoi.mechanics.m": set(),
             "starvoronoi.geometry.g": {"starvoronoi.diagram.d"}, "starvoronoi.diagram.d": {"starvoronoi.geometry.g"},
             "starvoronoi.design.x": {"starvoronoi"}, "starvoronoi.periodic.p": {"starvoronoi"}}
    assert upward_imports(graph) == [("starvoronoi.geometry.g", "starvoronoi.diagram.d"),
                                     ("starvoronoi.periodic.p", "starvoronoi")]
