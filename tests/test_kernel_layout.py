"""The kernel layer's shape, read from the sources: kernels take their arrays in typed
bundles (no kernel over 12 parameters), no function of the core is over 100 lines, the
modules of the core and the mesh import no private name of another module, and the
import graph of the package has no circle but the fold-free slide's (a flow of spaces
and strokes that the space and the strokes start on request)."""

import ast
import pathlib

SRC = pathlib.Path(__file__).resolve().parents[1] / "src" / "meshslide"
# The fold-free flow and its guard drive the deformation space step by step, and the
# space offers them as its fold-free mode through lazy imports: the one circle allowed.
FLOWS = ("meshslide.core.flow", "meshslide.core.guard")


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


def test_the_import_graph_has_no_circle_but_the_fold_free_flows():
    mods = list(_modules())
    names = {m for m, _, _ in mods}
    graph = {m: set() for m in names}
    for name, p, tree in mods:
        for target, _ in _imports(name, p, tree, names):
            if target in names and target != name:
                graph[name].add(target)
    packages = {m for m, p, _ in mods if p.name == "__init__.py"}
    circles = set()

    def walk(start, node, path):
        for nxt in graph[node]:
            if nxt in packages:
                continue  # a package's __init__ re-exports its modules: not a dependency of theirs
            if nxt == start:
                circles.add(tuple(sorted(path)))
            elif nxt not in path and nxt > start:
                walk(start, nxt, path + [nxt])

    for m in sorted(names - packages):
        walk(m, m, [m])
    assert all(any(f in c for f in FLOWS) for c in circles), sorted(c for c in circles if not any(f in c for f in FLOWS))
