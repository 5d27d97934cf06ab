"""The layering: no import circle, no private attribute read across modules, light imports.

Parsed from the sources (``ast``), so imports inside functions count as much as those at
the top of a module.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("auv_coord_env", "baselines")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> str | None:
    """The absolute module an ``ImportFrom`` names (None for a non-project module)."""
    if node.level:
        base = module.split(".") if _is_package(module) else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    return target if target.split(".")[0] in PACKAGES else None


def _imports(name: str) -> set[str]:
    """The project modules ``name`` imports anywhere in its source (a ``from pkg import
    sub`` of a submodule counts as an import of the submodule)."""
    tree = ast.parse(MODULES[name].read_text())
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] in PACKAGES)
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(name, node)
            if target is None:
                continue
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in MODULES]
            if subs:
                out.update(subs)
            if len(subs) < len(node.names):
                out.add(target)
    return {m for m in out if m in MODULES and m != name}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle_counting_imports_inside_functions():
    graph = {m: _imports(m) for m in MODULES}
    assert sum(len(v) for v in graph.values()) > 100  # the scan sees the imports
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _private_names_defined(tree: ast.AST) -> set[str]:
    """``_name``s a module defines: functions, classes, assignments, attributes of
    ``self``/``cls`` and dataclass fields."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            out.add(node.attr)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            out.add(node.value)  # e.g. setattr(obj, "_x", ...) or a names tuple
    return {n for n in out if n.startswith("_") and not n.startswith("__")}


# Reads of a third-party library's internals, each documented where it is made.
THIRD_PARTY_INTERNALS = {
    # numba's cache stamp, so that an edit of dynamics/equations.py invalidates the
    # cached kernels that inline it (kernel.cache_depends_on)
    "auv_coord_env.dynamics.kernel": {"_cache", "_cache_file", "_source_stamp"},
}


def test_no_module_reads_another_modules_private_attribute():
    bad = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text())
        own = _private_names_defined(tree)
        project_aliases = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and _resolve(name, node) is not None:
                for a in node.names:
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        bad.append(f"{name}:{node.lineno} imports {a.name}")
                    project_aliases.add(a.asname or a.name)
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] in PACKAGES:
                        project_aliases.add(a.asname or a.name.split(".")[0])
        stdlib_aliases = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                stdlib_aliases.update((a.asname or a.name) for a in node.names
                                      if a.name.split(".")[0] not in PACKAGES)
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                continue
            v = node.value
            if isinstance(v, ast.Name) and v.id in ("self", "cls"):
                continue
            if isinstance(v, ast.Name) and v.id in stdlib_aliases:
                continue  # e.g. argparse._SubParsersAction: not ours
            if isinstance(v, ast.Call) and ast.unparse(v.func) == "super":
                continue
            if node.attr in own and not (isinstance(v, ast.Name) and v.id in project_aliases):
                continue  # this module's own private name, e.g. another instance's field
            if node.attr in THIRD_PARTY_INTERNALS.get(name, ()):
                continue
            bad.append(f"{name}:{node.lineno} reads {ast.unparse(v)}.{node.attr}")
    assert bad == []


@pytest.mark.parametrize("module", ["auv_coord_env.dynamics", "auv_coord_env.graph",
                                    "auv_coord_env.control", "auv_coord_env.faults",
                                    "auv_coord_env.metrics", "auv_coord_env"])
def test_core_imports_are_light(module):
    code = (f"import sys; import {module}; "
            "print(sorted(m for m in ('gymnasium', 'pettingzoo', 'torch', 'numba', "
            "'stable_baselines3', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout.strip()
    assert out == "[]"


def test_gymnasium_ids_register_in_either_import_order():
    for first, second in (("auv_coord_env", "gymnasium"), ("gymnasium", "auv_coord_env")):
        code = (f"import {first}, {second}, gymnasium; "
                "print(gymnasium.make('auv_coord_env/DepthControl-v0').spec.max_episode_steps)")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             cwd=ROOT, check=True).stdout.strip()
        assert out == "6000", (first, second)


def test_registered_episode_length_is_the_presets():
    from auv_coord_env.envs.config import EnvConfig
    from auv_coord_env.registration import MAX_EPISODE_STEPS

    for preset in ("single", "paper"):  # DepthControl-v0, FleetDepthControl-v0
        assert EnvConfig.from_kwargs(preset=preset).n_steps == MAX_EPISODE_STEPS
