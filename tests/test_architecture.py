"""The shape of the code: layered imports without circles, no reach into another module's
private names, one argument order for the public API, no unexplained long files.

The same checks from the command line (docs/ARCHITECTURE.md):

    python -m tests.test_architecture          # prints the import layers, circles and private reach-throughs
"""

from __future__ import annotations

import ast
import inspect
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "torsion"
SCRIPTS = [REPO / d for d in ("apps", "benchmarks", "tools", "docs/examples")]

#: subpackages whose modules form one unit (they may share private names among themselves)
UNITS = ("torsion.render", "torsion.viewer", "torsion.io", "torsion.apps", "torsion.studies",
         "torsion.heat", "torsion.solvers", "torsion.intrinsic", "torsion.param")

#: import layers, lowest first: a module may import its own layer and the layers below, never above
LAYERS = [
    ("foundation", ["torsion.errors", "torsion._checks", "torsion.allocator"]),
    ("mesh", ["torsion.readers", "torsion.validation", "torsion.metric", "torsion.mesh", "torsion.meshgen"]),
    ("io", ["torsion.io"]),
    ("core", ["torsion.intrinsic", "torsion.dec", "torsion.connection", "torsion.cycles", "torsion.solvers", "torsion.hodge",
              "torsion.singularities", "torsion.trivial_system", "torsion.trivial", "torsion.fields", "torsion.laplacian", "torsion.optimal", "torsion.shape_operator",
              "torsion.aligned", "torsion.heat", "torsion.affine_heat", "torsion.stripes", "torsion.sphere_reference",
              "torsion.batch", "torsion.param", "torsion"]),
    ("pictures", ["torsion.render"]),
    ("studies", ["torsion.studies"]),
    ("applications", ["torsion.apps"]),
    ("viewer", ["torsion.viewer"]),
    ("command", ["torsion.cli", "torsion.__main__"]),
]

#: private names still used across modules while a rework is under way (none now).  The test
#: fails when an entry is no longer needed, so this list can only shrink.
PENDING: set = set()

#: import circles other helpers remove in this round (fails when gone: the list can only shrink)
PENDING_CIRCLES: list = []

#: files over 600 lines that state no reason yet, being reworked by another helper in this round
LONG_PENDING: set = set()


# ------------------------------------------------------------------------------ the module graph
def module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def package_modules() -> dict:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_package(name: str, modules: dict) -> bool:
    return modules.get(name, Path()).name == "__init__.py"


def _resolve(importer: str, node, modules: dict):
    """Yield ``(target module, imported name or None)`` for an import statement."""
    if isinstance(node, ast.Import):
        for a in node.names:
            if a.name == "torsion" or a.name.startswith("torsion."):
                yield a.name, None
        return
    if node.level:
        base = importer.split(".")
        if not _is_package(importer, modules):
            base = base[:-1]
        base = base[: len(base) - (node.level - 1)]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module or ""
    if not (mod == "torsion" or mod.startswith("torsion.")):
        return
    for a in node.names:
        sub = f"{mod}.{a.name}"
        if sub in modules:
            yield sub, None                 # from package import module
        else:
            yield mod, a.name


def import_graph(modules: dict | None = None) -> dict:
    """``{module: {imported module: [line, ...]}}`` over every import (also inside functions)."""
    modules = modules or package_modules()
    graph = {}
    for name, path in modules.items():
        edges = {}
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target, _ in _resolve(name, node, modules):
                    if target in modules and target != name:
                        edges.setdefault(target, []).append(node.lineno)
        graph[name] = edges
    return graph


def import_circles(graph: dict) -> list:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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
                out.append(sorted(comp))

    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))
    for v in graph:
        if v not in index:
            visit(v)
    return out


def layer_of(module: str) -> int:
    best, depth = None, -1
    for k, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > depth:
                best, depth = k, len(p)
    if best is None:
        raise AssertionError(f"{module} is in no layer of tests/test_architecture.py: add it to LAYERS")
    return best


def upward_imports(graph: dict) -> list:
    bad = []
    for m, edges in graph.items():
        for t, lines in edges.items():
            if layer_of(t) > layer_of(m):
                bad.append(f"{m} (layer {LAYERS[layer_of(m)][0]}) imports {t} (layer {LAYERS[layer_of(t)][0]}) "
                           f"at line {lines[0]}")
    return bad


# ------------------------------------------------------------------------------ private names
def unit_of(module: str) -> str:
    for u in UNITS:
        if module == u or module.startswith(u + "."):
            return u
    return module


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _private_module_ok(importer: str, target: str) -> bool:
    """A private module ``P._m`` may be imported by the modules of its package ``P`` only."""
    parts = target.split(".")
    for k, part in enumerate(parts):
        if _private(part):
            owner = ".".join(parts[:k])
            if not (importer == owner or importer.startswith(owner + ".")):
                return False
    return True


def private_reach(files: dict, modules: dict) -> list:
    """``(importer, 'module.name', line)`` for every use of another unit's private name:
    ``from torsion.X import _name``, ``import`` of a private module from outside its package,
    and ``alias._name`` with ``alias`` bound to a torsion module."""
    found = []
    for name, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target, imported in _resolve(name, node, modules):
                    if not _private_module_ok(name, target):
                        found.append((name, target, node.lineno))
                    if imported is not None and _private(imported) and unit_of(target) != unit_of(name):
                        found.append((name, f"{target}.{imported}", node.lineno))
                if isinstance(node, ast.Import):
                    for a in node.names:
                        if a.name.startswith("torsion"):
                            aliases[a.asname or a.name.split(".")[0]] = a.asname and a.name or "torsion"
                else:
                    targets = list(_resolve(name, node, modules))
                    for a, (target, imported) in zip(node.names, targets):
                        if imported is None:
                            aliases[a.asname or a.name] = target
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and _private(node.attr):
                target = aliases.get(node.value.id)
                if target is not None and unit_of(target) != unit_of(name):
                    found.append((name, f"{target}.{node.attr}", node.lineno))
    return sorted(set(found))


def script_files() -> dict:
    out = {}
    for d in SCRIPTS:
        for p in sorted(d.rglob("*.py")) if d.exists() else ():
            out[f"script:{p.relative_to(REPO)}"] = p
    return out


# ------------------------------------------------------------------------------ the tests
def test_no_import_circles():
    circles = import_circles(import_graph())
    new = [c for c in circles if set(c) not in PENDING_CIRCLES]
    assert not new, "import circles: " + "; ".join(" ↔ ".join(c) for c in new)
    stale = [sorted(c) for c in PENDING_CIRCLES if sorted(c) not in circles]
    assert not stale, f"PENDING_CIRCLES entries are gone, remove them: {stale}"


def test_imports_follow_the_layers():
    bad = upward_imports(import_graph())
    assert not bad, "imports of a higher layer:\n" + "\n".join(bad)


def test_no_private_reach_through():
    modules = package_modules()
    found = private_reach({**modules, **script_files()}, modules)
    pairs = {(m, t) for m, t, _ in found}
    new = [f"{m}:{line} uses {t}" for m, t, line in found if (m, t) not in PENDING]
    assert not new, ("private names used outside their module (give them a public, documented name):\n"
                     + "\n".join(new))
    stale = sorted(PENDING - pairs)
    assert not stale, f"PENDING entries no longer needed, remove them: {stale}"


def test_the_checker_finds_what_it_looks_for(tmp_path):
    """The private-name and circle checks on a planted example (so that a silent checker fails)."""
    modules = package_modules()
    bad = tmp_path / "bad.py"
    bad.write_text("from torsion.dec import _cache\nimport torsion.dec as d\nx = d._check_dual\n"
                   "from torsion import connection\ny = connection._holonomy_raw\n"
                   "from torsion.apps._common import glyph_mask\n")
    found = {t for _, t, _ in private_reach({"script:bad.py": bad}, modules)}
    assert found == {"torsion.dec._cache", "torsion.dec._check_dual", "torsion.connection._holonomy_raw",
                     "torsion.apps._common"}
    assert import_circles({"a": {"b": [1]}, "b": {"c": [1]}, "c": {"a": [1]}, "d": {"a": [1]}}) == [["a", "b", "c"]]


def test_long_files_state_why():
    """Files over ~600 lines say why at their top ("Why this file is long: …")."""
    bad = []
    for p in sorted(PACKAGE.rglob("*.py")):
        rel = str(p.relative_to(REPO))
        n = len(p.read_text(encoding="utf-8").splitlines())
        if n > 620 and rel not in LONG_PENDING:
            doc = ast.get_docstring(ast.parse(p.read_text(encoding="utf-8"))) or ""
            if "Why this file is long:" not in doc:
                bad.append(f"{rel} ({n} lines)")
    assert not bad, "long files without a reason at their top: " + ", ".join(bad)
    for rel in LONG_PENDING:
        p = REPO / rel
        doc = ast.get_docstring(ast.parse(p.read_text(encoding="utf-8"))) if p.exists() else ""
        assert p.exists() and len(p.read_text(encoding="utf-8").splitlines()) > 620 \
            and "Why this file is long:" not in (doc or ""), f"{rel} is done: remove it from LONG_PENDING"


# ------------------------------------------------------------------------------ argument order
#: public callables of ``torsion`` that take no mesh, and why
NO_MESH = {
    "load_mesh": "takes a file path",
    "wrap_angle": "takes angles",
    "TorsionError": "exception", "MeshError": "exception", "InputError": "exception",
    "SolverError": "exception",
    "TorsionWarning": "warning",
    "TrivialConnection": "result record (mesh first all the same)",
    "IntrinsicForm": "result record: a per-edge array and the triangulation it lives on",
}


def public_callables():
    import torsion

    for name in sorted(n for n in dir(torsion) if not n.startswith("_")):
        obj = getattr(torsion, name)
        if inspect.ismodule(obj) or not callable(obj):
            continue
        if not getattr(obj, "__module__", "").startswith("torsion"):
            continue
        yield name, obj


def test_every_public_function_takes_the_mesh_first():
    """``(V, F, ...)`` or ``(mesh, ...)`` everywhere (README: "(V, F) or a Mesh first")."""
    wrong = []
    for name, obj in public_callables():
        if name in NO_MESH:
            continue
        params = list(inspect.signature(obj).parameters)
        first = params[:2]
        if not (first[:1] == ["mesh"] or first == ["V", "F"]):
            wrong.append(f"{name}{inspect.signature(obj)}")
    assert not wrong, "public functions whose first argument is not the mesh:\n" + "\n".join(wrong)


def test_sec33_edits_take_the_mesh_first_and_the_old_order_warns(meshes):
    import torsion
    from torsion import hodge

    m = meshes("torus")
    lc = torsion.levi_civita(m)
    f = np.sin(m.face_barycenters[:, 0])
    p = np.cos(m.V[:, 1])
    c = np.arange(hodge.harmonic_basis(m).shape[1], dtype=float)
    for fn, arg, expected in ((torsion.add_exact, f, lc + torsion.exact_form(m, f)),
                              (torsion.add_coexact, p, lc + torsion.coexact_form(m, p)),
                              (torsion.add_harmonic, c, lc + hodge.harmonic_basis(m) @ c)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")               # the mesh-first call is silent
            new = fn(m, lc, arg)
        np.testing.assert_allclose(new, expected, atol=1e-12)
        with pytest.warns(DeprecationWarning, match=f"{fn.__name__}\\(mesh, alpha"):
            old = fn(lc, m, arg)
        np.testing.assert_array_equal(old, new)
        with pytest.raises(torsion.InputError, match="needs a torsion.Mesh"):
            fn(lc, lc, arg)


if __name__ == "__main__":      # python -m tests.test_architecture
    graph = import_graph()
    for k, (layer, prefixes) in enumerate(LAYERS):
        print(f"layer {k} {layer:13s} " + ", ".join(prefixes))
    circles = import_circles(graph)
    print("import circles:", "; ".join(" ↔ ".join(c) for c in circles) or "none")
    print("imports of a higher layer:", "; ".join(upward_imports(graph)) or "none")
    mods = package_modules()
    reach = private_reach({**mods, **script_files()}, mods)
    print("private reach-through:", "; ".join(f"{m}:{line} {t}" + (" (pending)" if (m, t) in PENDING else "")
                                              for m, t, line in reach) or "none")
