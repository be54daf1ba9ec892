"""The kernel layer's shape, read from the sources: kernels take their arrays in typed
bundles (no kernel over 12 parameters), no function of the core is over 100 lines, the
modules of the core and the mesh import no private name of another module, and the
import graph of the package has no circle: every ``import`` and ``from`` statement
anywhere in a module counts, those inside functions too, and a package's
``__init__`` is a module like any other."""

import ast
import pathlib

SRC = pathlib.Path(__file__).resolve().parents[1] / "src" / "meshslide"


def _modules():
    for p in sorted(SRC.rglob("*.py")):
        rel = p.relative_to(SRC.parent).with_suffix("")
        yield ".".join(rel.parts).removesuffix(".__init__"), p, ast.parse(p.read_text())


def _imports(name, p, tree, names):
    pkg = name if p.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                full = f"{target}.{a.name}"
                yield (full if full in names else target), a.name


def test_no_kernel_takes_more_than_twelve_parameters():
    over = [(name, fn.name, len(fn.args.args)) for name, _, tree in _modules() for fn in ast.walk(tree)
            if isinstance(fn, ast.FunctionDef) and any("kernel" in ast.unparse(d) for d in fn.decorator_list)
            and len(fn.args.args) > 12]
    assert not over, over


def test_no_function_of_the_core_is_over_a_hundred_lines():
    long = [(name, fn.name, fn.end_lineno - fn.lineno + 1) for name, _, tree in _modules() if ".core." in name
            for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef) and fn.end_lineno - fn.lineno + 1 > 100]
    assert not long, long


def test_the_core_and_the_mesh_import_no_private_name_of_another_module():
    mods = list(_modules())
    names = {m for m, _, _ in mods}
    private = [(name, target, n) for name, p, tree in mods if name.startswith(("meshslide.core", "meshslide.mesh"))
               for target, n in _imports(name, p, tree, names)
               if target.startswith("meshslide") and n.startswith("_") and not n.startswith("__") and target != name]
    assert not private, private


def _import_targets(name, p, tree, names):
    """Every module of the package that ``name`` imports, by any statement anywhere in it."""
    for target, _ in _imports(name, p, tree, names):
        yield target
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                target = a.name
                while target not in names and "." in target:
                    target = target.rsplit(".", 1)[0]
                yield target


def import_circles(mods):
    """The circles of the import graph of ``mods`` ((name, path, tree) each): its strongly
    connected parts of more than one module, each sorted."""
    names = {m for m, _, _ in mods}
    graph = {m: sorted({t for t in _import_targets(m, p, tree, names) if t in names and t != m})
             for m, p, tree in mods}
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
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
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                circles.append(sorted(part))

    for m in sorted(names):
        if m not in index:
            visit(m)
    return circles


def test_the_import_graph_has_no_circle():
    assert import_circles(list(_modules())) == []


def test_the_circle_finder_sees_a_lazy_import_and_a_plain_import():
    src = {"meshslide.a": "import meshslide.b\n", "meshslide.b": "def f():\n    from . import a\n",
           "meshslide.c": "import numpy\n"}
    mods = [(m, pathlib.Path(m.replace(".", "/") + ".py"), ast.parse(code)) for m, code in src.items()]
    assert import_circles(mods) == [["meshslide.a", "meshslide.b"]]
