"""The import graph of ``solvers/`` and ``flail_addon/`` flows one way: no cycles, no imports inside functions.

Read from the source with ``ast`` (nothing is imported, so no Blender is needed). An edge A → B is an
import in A of module B of the two packages, or of a name from it; importing ``pkg.mod`` also runs
``pkg/__init__.py``, so a module outside ``pkg`` gets an edge to the package too.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("solvers", "flail_addon")

# Imports inside a function body that are allowed, as (module, the import statement) pairs, each with why.
# None is needed: the add-on imports bpy at the top of its modules (Blender runs it, the tests install it
# into Blender), and bpy's gpu, gpu_extras and blf import headless too (bpy 5.0.1 and 4.2 as a module,
# `blender -b`). The solvers import only numpy/scipy and each other.
ALLOWED_DEFERRED: dict[tuple[str, str], str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The modules of the two packages an import statement in ``module`` loads (its own package's
    parents excluded: they are already loading)."""
    if isinstance(node, ast.Import):
        bases = [alias.name for alias in node.names]
        names: list[str] = []
    else:
        if node.level:
            package = module.split(".") if _is_package(module) else module.split(".")[:-1]
            package = package[: len(package) - (node.level - 1)]
            base = ".".join([*package, node.module] if node.module else package)
        else:
            base = node.module or ""
        bases = [base]
        names = [f"{base}.{alias.name}" if base else alias.name for alias in node.names]
    found = set()
    for target in [*bases, *names]:
        parts = target.split(".")
        for k in range(1, len(parts) + 1):  # the target and every package it runs on the way
            prefix = ".".join(parts[:k])
            if prefix in MODULES and not (module == prefix or module.startswith(prefix + ".")):
                found.add(prefix)
    return sorted(found)


def _imports(module: str) -> tuple[set[str], list[tuple[int, str]]]:
    """(modules imported at module level, [(line, target) of imports inside a function])."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    edges: set[str] = set()
    deferred: list[tuple[int, str]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                text = ast.unparse(child)
                if in_function:
                    deferred.append((child.lineno, text))
                else:
                    edges.update(_resolve(module, child))
            visit(child, in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda))

    visit(tree, False)
    return edges, deferred


def _graph() -> dict[str, set[str]]:
    return {module: _imports(module)[0] for module in MODULES}


def test_the_modules_are_found() -> None:
    assert {"solvers.strike_chain", "solvers.strike", "solvers.quality.report", "flail_addon.bake"} <= set(MODULES)
    assert "solvers.flail" in _graph()["solvers.strike_chain"]
    assert "solvers.quality" in _graph()["solvers.strike_chain"]  # importing solvers.quality.x runs its __init__


def test_no_import_inside_a_function() -> None:
    assert all(module.startswith("flail_addon.") for module, _ in ALLOWED_DEFERRED)  # never in solvers/
    found = []
    for module in MODULES:
        for line, text in _imports(module)[1]:
            if (module, text) not in ALLOWED_DEFERRED:
                found.append(f"{MODULES[module].relative_to(ROOT)}:{line}: {text}")
    assert not found, "imports inside a function body (move them to the top, or a shared leaf down):\n" + "\n".join(
        found
    )


def test_no_import_cycle() -> None:
    graph = _graph()
    cycles = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def walk(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" → ".join([*path[path.index(nxt) :], nxt]))
            elif nxt not in state:
                walk(nxt)
        path.pop()
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            walk(module)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def _unshipped() -> list[str]:
    """The packages and modules of solvers/ and flail_addon/ that blender_manifest.toml leaves out of the zip
    (a folder pattern, or a file's)."""
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text(encoding="utf-8"))
    out = []
    for pattern in manifest["build"]["paths_exclude_pattern"]:
        path = pattern.strip("/")
        name = (path.removesuffix(".py") if path.endswith(".py") else path).replace("/", ".")
        if pattern.startswith("/") and (pattern.endswith("/") or pattern.endswith(".py")) and name in MODULES:
            out.append(name)
    return out


def test_no_shipped_module_imports_one_the_zip_leaves_out() -> None:
    unshipped = _unshipped()
    assert "solvers.bench" in unshipped  # the benchmarks' reference solvers and grids
    assert "flail_addon.native_rig" in unshipped  # the benchmarks' Blender-side yardstick

    def left_out(module: str) -> bool:
        return any(module == u or module.startswith(u + ".") for u in unshipped)

    found = [
        f"{module} imports {target}"
        for module, targets in _graph().items()
        if not left_out(module)
        for target in sorted(targets)
        if left_out(target)
    ]
    assert not found, "a shipped module imports one the extension zip leaves out:\n" + "\n".join(found)
