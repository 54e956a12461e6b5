"""The layout the README describes holds: imports go down the layers, never in a circle.

The imports of every module of the four packages are read with ``ast`` (module-level and
function-local ones, ``from . import x`` resolved to the module it names) and checked:

- no import circle between modules (strongly connected components of the import graph);
- no module imports its own package's ``__init__`` or an ancestor's (a package's
  ``__init__`` is its façade, above every module of it);
- every import goes to the same or a lower layer of :data:`LAYERS` (lower layers never
  import higher ones: ``reports`` reads data and imports nothing of ``bench``);
- a function-local import of the project's own modules carries a comment saying why it
  is deferred (``# deferred: ...``), and there are none but those.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("formulations", "reference", "reports", "bench")

#: The layers, lowest first: a module belongs to the last layer any of whose prefixes it
#: starts with (a prefix is a module or a package, dotted). Imports may go to the same layer
#: or a lower one.
LAYERS = (
    # formulations: what every layer uses, the parts of a problem, the forms built from them,
    # the imports, the built-in problems, the catalog over them, the optimal control problems
    ("formulations.support",),
    ("formulations.muscles",),
    ("formulations.skeletons",),
    ("formulations.model",),
    ("formulations.kernels",),
    ("formulations.forms", "formulations.collocation", "formulations.opensim"),
    ("formulations.mjcf_import", "formulations.osim_import"),
    ("formulations.mujoco",),
    ("formulations.problems",),
    ("formulations.catalog",),
    ("formulations.ocp",),
    ("formulations.__init__",),
    ("reference",),
    # reports: formatters, then what sections read, then the sections, then the pages
    ("reports.format", "reports.style"),
    ("reports.context",),
    ("reports.core", "reports.adaptive", "reports.gait", "reports.imported", "reports.opensim_native", "reports.optimality", "reports.paper000",
     "reports.redundancy", "reports.scaling", "reports.solvers", "reports.stiffness"),
    ("reports.sections",),
    ("reports.html", "reports.validation"),
    ("reports.export", "reports.__init__"),
    # bench: methods, results, the fixed-step sweeps, studies, batteries, harness, commands
    ("bench.__init__", "bench.methods"),
    ("bench.results",),
    ("bench.sweeps",),
    ("bench.studies",),
    ("bench.validate",),
    ("bench.harness",),
    ("bench.commands",),
    ("bench.cli", "bench.micro"),
)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            out[".".join(rel.parts)] = path
    return out


MODULES = _modules()


def _package(name: str) -> str:
    """The package a module belongs to (``a.b.__init__`` is package ``a.b`` itself)."""
    return name[: -len(".__init__")] if name.endswith(".__init__") else name.rpartition(".")[0]


def _target(name: str) -> str | None:
    """The module a dotted import name refers to (a package: its ``__init__``); None outside."""
    while name:
        if name in MODULES:
            return name
        if f"{name}.__init__" in MODULES:
            return f"{name}.__init__"
        name = name.rpartition(".")[0]
    return None


def _imports(module: str):
    """(target module, line, in a function, comment on that line or the one above) of every
    import of the project's own modules in ``module``."""
    path = MODULES[module]
    source = path.read_text()
    lines = source.splitlines()
    tree = ast.parse(source)
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for name in _names(module, child):
                    target = _target(name)
                    if target and target != module:
                        near = " ".join(lines[max(0, child.lineno - 2):child.end_lineno])
                        found.append((target, child.lineno, in_function, near))
            visit(child, inner)

    visit(tree, False)
    return found


#: The one name the packages install under (``mskbench.bench``, ...; pyproject.toml).
NAME = "mskbench."


def _unprefixed(name: str) -> str:
    """``mskbench.bench.cli`` -> ``bench.cli``, the name :data:`MODULES` and :data:`LAYERS`
    use; a bare ``bench.cli`` is returned as it is (and refused by
    :func:`test_our_modules_are_imported_under_the_installed_name`)."""
    return name[len(NAME):] if name.startswith(NAME) else name


def _names(module: str, node) -> list[str]:
    if isinstance(node, ast.Import):
        return [_unprefixed(a.name) for a in node.names]
    base = _package(module)
    if node.level:
        parts = base.split(".")
        base = ".".join(parts[: len(parts) - (node.level - 1)])
        base = f"{base}.{node.module}" if node.module else base
    else:
        base = _unprefixed(node.module)
    # ``from pkg import name``: the submodule ``pkg.name`` if there is one, else pkg itself
    return [f"{base}.{a.name}" if _target(f"{base}.{a.name}") not in (None, _target(base)) else base
            for a in node.names]


GRAPH = {m: _imports(m) for m in MODULES}


def _layer(module: str) -> int:
    best = None
    for k, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if module == p or module.startswith(p + "."):
                best = k
    assert best is not None, f"{module} is in no layer of LAYERS: add it to the layer it belongs to"
    return best


def test_every_module_has_a_layer():
    for m in MODULES:
        _layer(m)


def test_no_import_circle():
    edges = {m: {t for t, *_ in imps} for m, imps in GRAPH.items()}
    index, low, stack, on, sccs, counter = {}, {}, [], set(), [], [0]

    def connect(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                connect(w)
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
                sccs.append(sorted(comp))

    for v in edges:
        if v not in index:
            connect(v)
    assert not sccs, f"import circles: {sccs}"


def test_no_module_imports_its_own_package():
    bad = []
    for m, imps in GRAPH.items():
        pkg = _package(m)
        for target, line, *_ in imps:
            if target.endswith(".__init__"):
                owner = _package(target)
                if pkg == owner or pkg.startswith(owner + "."):
                    bad.append(f"{m}:{line} imports {owner} (its own package's __init__)")
    assert not bad, "\n".join(bad)


def test_imports_go_down_the_layers():
    bad = []
    for m, imps in GRAPH.items():
        for target, line, *_ in imps:
            if _layer(target) > _layer(m):
                bad.append(f"{m}:{line} imports {target}, a higher layer")
    assert not bad, "\n".join(bad)


def test_function_local_imports_of_our_modules_say_why():
    bad = [f"{m}:{line} imports {target} inside a function without a '# deferred: ...' comment"
           for m, imps in GRAPH.items() for target, line, local, near in imps
           if local and "# deferred:" not in near]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("module", ["bench.cli", "reports.html", "formulations.catalog"])
def test_the_checker_sees_imports(module):
    """The checks above read real imports (a checker that saw none would pass anything)."""
    assert GRAPH[module]


def test_our_modules_are_imported_under_the_installed_name():
    """An absolute import names ``mskbench.<package>``: a bare ``import bench`` works only from
    the checkout's root (it is on ``sys.path`` there) and fails in an installed copy."""
    bad = []
    for m, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and not node.level and node.module else [])
            bad += [f"{m}:{node.lineno} imports {n}; write mskbench.{n}" for n in names
                    if n.split(".")[0] in PACKAGES]
    assert not bad, "\n".join(bad)
