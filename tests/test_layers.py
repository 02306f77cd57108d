"""The package's import graph: folders are layers, imports point down, and there are no cycles.

Every ``import`` and ``from ... import`` in the package is read with ``ast`` (at module level and
inside functions alike), resolved to the package module it names, and checked against the
layer order of ``mjconsensus/__init__.py``'s docstring and docs/architecture.md.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import mjconsensus

PACKAGE = Path(mjconsensus.__file__).resolve().parent

# Low to high; a module may import its own layer (without cycles) and the layers below.
LAYERS = ["_util", "theory", "scenarios", "simulation", "env", "outputs", "studies", "cli"]
TOP = len(LAYERS)  # mjconsensus/__init__.py and __main__.py: the public API and `python -m`
# What each layer may import from outside the standard library and numpy/scipy (besides its own package).
HEAVY = {"mujoco", "dm_control", "rerun", "matplotlib", "dask", "distributed", "pyarrow"}
HEAVY |= {"dm_env", "gymnasium", "pettingzoo", "shimmy"}  # the environments' libraries
ALLOWED_HEAVY = {
    "_util": set(),
    "theory": set(),
    "scenarios": set(),
    "simulation": {"mujoco", "dm_control"},
    "env": {"mujoco", "dm_control", "dm_env", "gymnasium", "pettingzoo", "shimmy"},  # mc.env
    "outputs": {"mujoco", "rerun", "matplotlib", "pyarrow"},  # frames, the recording, figures, trajectory tables
    "studies": {"mujoco", "matplotlib", "dask", "distributed", "pyarrow"},  # sweeps: Dask, Parquet, figures
    "cli": set(),
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _layer(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1 or parts[1] in ("__main__",):
        return TOP
    return LAYERS.index(parts[1])


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> tuple[set[str], set[str]]:
    """``(package modules, third-party top-level packages)`` that ``module`` imports."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    inside, outside = set(), set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, is_package, node)
            # `from pkg import mod` imports the submodule pkg.mod where there is one
            names = [f"{target}.{a.name}" if f"{target}.{a.name}" in MODULES else target for a in node.names]
        for name in names:
            if name.split(".")[0] == "mjconsensus":
                while name not in MODULES:  # `import mjconsensus.x.y` of a name inside a module
                    name = name.rsplit(".", 1)[0]
                if name != module:
                    inside.add(name)
            else:
                outside.add(name.split(".")[0])
    return inside, outside


GRAPH = {m: _imports(m)[0] for m in MODULES}


def test_every_module_is_in_a_layer():
    for module in MODULES:
        parts = module.split(".")
        assert len(parts) == 1 or parts[1] == "__main__" or parts[1] in LAYERS, f"{module} is in no layer"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    for target in GRAPH[module]:
        if target == "mjconsensus":
            assert _layer(module) == TOP, f"{module} imports the package top, which imports every layer"
        else:
            assert _layer(target) <= _layer(module), (
                f"{module} (layer {LAYERS[_layer(module)] if _layer(module) < TOP else 'top'}) imports "
                f"{target} (layer {LAYERS[_layer(target)]}), a layer above it"
            )


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _layer(m) < TOP))
def test_heavy_libraries_only_where_they_belong(module):
    _, outside = _imports(module)
    layer = LAYERS[_layer(module)]
    for lib in outside & HEAVY:
        assert lib in ALLOWED_HEAVY[layer], f"{module} (layer {layer}) imports {lib}"


def test_no_import_cycles():
    """Depth-first search for a back edge; the message names the cycle."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH[m]):
            if state.get(t) == 1:
                cycle = stack[stack.index(t) :] + [t]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_the_checker_sees_a_cycle_and_an_upward_import(monkeypatch):
    """The checks above can fail: a made-up graph with a cycle and an upward edge is caught."""
    fake = {"mjconsensus.theory.a": {"mjconsensus.theory.b"}, "mjconsensus.theory.b": {"mjconsensus.theory.a"}}
    monkeypatch.setattr(__import__(__name__), "GRAPH", fake)
    with pytest.raises(AssertionError, match="import cycle: mjconsensus.theory.a -> mjconsensus.theory.b"):
        test_no_import_cycles()
    assert _layer("mjconsensus.cli.app") > _layer("mjconsensus.theory.graphs")
    assert _imports("mjconsensus.outputs.registry")[0] >= {"mjconsensus.simulation.runner", "mjconsensus.outputs.paths"}


def test_the_public_api_names_resolve():
    for name in mjconsensus.__all__:
        assert getattr(mjconsensus, name) is not None, name
