"""The package layers, read from the source (no imports executed).

* The ROS-free core (``tmkit_planner`` and ``tmkit_executor`` outside their
  ``ros/`` and ``bench/`` subpackages) imports nothing from ROS, neither at
  module level nor inside functions.
* The core never imports the ROS adapters, the benchmarks or the CLI; the
  adapters never import the CLI; the planner never imports the executor.
* No import cycles between modules (lazy imports inside functions and imports only for
  type checkers count too).
* ``tmkit_ros`` (the ROS layer every node shares) imports only the core and itself;
  the executor never imports the planner's ROS layer (``tmkit_planner.ros``).
* The request guard is the planner service's: no other core module and nothing
  of the executor imports it (bounds come from ``tmkit_planner.defaults``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "tmkit_planner": ROOT / "tmkit_planner" / "tmkit_planner",
    "tmkit_ros": ROOT / "tmkit_planner" / "tmkit_ros",
    "tmkit_executor": ROOT / "tmkit_executor" / "tmkit_executor",
    "tmkit_cli": ROOT / "tmkit_cli" / "tmkit_cli",
}
#: top-level modules that belong to ROS 2 (client library, messages, launch)
ROS_TOPS = {
    "rclpy",
    "rosidl_runtime_py",
    "launch",
    "launch_ros",
    "ament_index_python",
    "builtin_interfaces",
    "rosbag2_py",
}


def _is_ros(top: str) -> bool:
    return top in ROS_TOPS or top.endswith("_msgs") or top.endswith("_interfaces")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, base in PACKAGES.items():
        for f in sorted(base.rglob("*.py")):
            rel = f.relative_to(base).with_suffix("")
            parts = [pkg, *rel.parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = f
    return mods


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports (absolute names, resolved relative imports)."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            out.add(mod)
            for a in node.names:  # `from pkg import module`
                if f"{mod}.{a.name}" in MODULES:
                    out.add(f"{mod}.{a.name}")
        elif isinstance(node, ast.If) and _is_type_checking(node.test):
            # imports only for type checkers are not dependencies at run time
            for sub in ast.walk(node):
                sub._tmkit_typing_only = True  # type: ignore[attr-defined]
    typing_only = set()
    for node in ast.walk(tree):
        if getattr(node, "_tmkit_typing_only", False) and isinstance(node, ast.Import | ast.ImportFrom):
            typing_only.update(_names_of(node, here))
    return out - typing_only


def _names_of(node: ast.Import | ast.ImportFrom, here: list[str]) -> set[str]:
    if isinstance(node, ast.Import):
        return {a.name for a in node.names}
    if node.level:
        base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
        mod = ".".join([*base, node.module] if node.module else base)
    else:
        mod = node.module or ""
    return {mod} | {f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in MODULES}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


IMPORTS = {name: _imports(name, path) for name, path in MODULES.items()}


def _all_imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports, those only for type checkers included."""
    tree = ast.parse(path.read_text(), str(path))
    here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            out |= _names_of(node, here)
    return out


#: with imports for type checkers: a cycle through type hints is a cycle of the design
ALL_IMPORTS = {name: _all_imports(name, path) for name, path in MODULES.items()}


def layer(name: str) -> str:
    """core | ros | bench | cli of a module."""
    parts = name.split(".")
    if parts[0] == "tmkit_cli":
        return "cli"
    if parts[0] == "tmkit_ros":
        return "ros"
    if len(parts) > 1 and parts[1] in ("ros", "bench"):
        return parts[1]
    return "core"


def _internal(mod: str) -> str | None:
    """The project module ``mod`` names (itself or the package it is in), if any."""
    while mod:
        if mod in MODULES:
            return mod
        mod = mod.rpartition(".")[0]
    return None


def test_the_tree_has_every_layer():
    layers = {layer(m) for m in MODULES}
    assert layers == {"core", "ros", "bench", "cli"}, layers
    assert len([m for m in MODULES if layer(m) == "core"]) > 20


@pytest.mark.parametrize("name", sorted(m for m in MODULES if layer(m) == "core"))
def test_the_core_imports_nothing_from_ros(name):
    ros = sorted(m for m in IMPORTS[name] if _is_ros(m.split(".")[0]))
    assert not ros, f"{MODULES[name].relative_to(ROOT)} (core) imports ROS: {ros}"


#: which layers a layer may import
ALLOWED = {
    "core": {"core"},
    "ros": {"core", "ros"},
    "bench": {"core", "ros", "bench"},
    "cli": {"core", "ros", "bench", "cli"},
}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_layers_only_import_downwards(name):
    bad = []
    for m in IMPORTS[name]:
        target = _internal(m)
        if target is None or target == name:
            continue
        if layer(target) not in ALLOWED[layer(name)]:
            bad.append(target)
        if name.startswith("tmkit_planner") and target.startswith(("tmkit_executor", "tmkit_cli")):
            bad.append(target)
    assert not bad, f"{name} ({layer(name)}) imports {sorted(set(bad))}"


def test_no_import_cycles():
    graph = {n: {t for m in ALL_IMPORTS[n] if (t := _internal(m)) and t != n} for n in MODULES}
    # a package's __init__ re-exporting its own submodules is not a cycle through them
    for n, deps in graph.items():
        graph[n] = {d for d in deps if not (MODULES[d].name == "__init__.py" and n.startswith(d + "."))}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

    def strong(v: str) -> None:  # Tarjan
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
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
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    assert not cycles, f"import cycles: {cycles}"


#: The planner core's packages in the order data flows through them (a goal's path: files and
#: plan files, the scene, the checker, trajectories, motions, the task layer, the semantics, the
#: task-motion loop, the service); a module imports only from its own package or an earlier
#: one. ``dispatch`` and ``sceneinit`` are tools on top.
PLANNER_FLOW = [
    "defaults",
    "files",
    "kernelcache",
    "planfile",
    "scene",
    "checker",
    "trajectory",
    "motion",
    "task",
    "semantics",
    "tamp",
    "service",
    "dispatch",
    "sceneinit",
]


def _planner_stage(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_the_planner_core_has_a_stage_for_every_entry():
    entries = {_planner_stage(m) for m in MODULES if m.startswith("tmkit_planner.") and layer(m) == "core"}
    assert entries <= {*PLANNER_FLOW, "__init__"}, sorted(entries - set(PLANNER_FLOW))


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m.startswith("tmkit_planner.") and layer(m) == "core"))
def test_the_planner_core_imports_only_earlier_stages(name):
    here = PLANNER_FLOW.index(_planner_stage(name))
    bad = []
    for m in IMPORTS[name]:
        target = _internal(m)
        if target is None or target == "tmkit_planner" or not target.startswith("tmkit_planner."):
            continue
        stage = _planner_stage(target)
        if stage in PLANNER_FLOW and PLANNER_FLOW.index(stage) > here:
            bad.append(target)
    assert not bad, f"{name} imports later stages (against the data flow): {sorted(bad)}"


def _private_imports(name: str, path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    return [
        f"{path.relative_to(ROOT)}:{node.lineno} {a.name}"
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        for a in node.names
        if a.name.startswith("_") and not a.name.startswith("__")
    ]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_private_name_is_imported_from_another_module(name):
    bad = _private_imports(name, MODULES[name])
    assert not bad, f"private names imported across modules (make them public or keep them home): {bad}"


MAX_LOOSE_MODULES = 8


# the CLI's root is its commands, one module each, and is not counted
@pytest.mark.parametrize("pkg", sorted(set(PACKAGES) - {"tmkit_cli"}))
def test_a_package_root_holds_few_loose_modules(pkg):
    loose = sorted(p.name for p in PACKAGES[pkg].glob("*.py") if p.name != "__init__.py")
    assert len(loose) <= MAX_LOOSE_MODULES, f"{pkg}: {len(loose)} loose modules {loose}"


#: the planner's request guard: what a request to the planner's service may ask for
GUARD = "tmkit_planner.service.guard"


def _imports_module(name: str, target: str) -> list[str]:
    return sorted(m for m in IMPORTS[name] if m == target or m.startswith(target + "."))


@pytest.mark.parametrize(
    "name", sorted(m for m in MODULES if layer(m) == "core" and not m.startswith("tmkit_planner.service"))
)
def test_no_core_module_but_the_service_imports_the_request_guard(name):
    bad = _imports_module(name, GUARD)
    assert not bad, f"{MODULES[name].relative_to(ROOT)} (core) imports the request guard {bad} (bounds: defaults)"


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m.startswith("tmkit_executor")))
def test_the_executor_imports_neither_the_planners_ros_layer_nor_its_guard(name):
    bad = _imports_module(name, "tmkit_planner.ros") + _imports_module(name, GUARD)
    assert not bad, f"{MODULES[name].relative_to(ROOT)} imports {bad}"


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m.startswith("tmkit_ros")))
def test_the_shared_ros_layer_imports_only_the_core_and_itself(name):
    bad = sorted(
        t
        for m in IMPORTS[name]
        if (t := _internal(m)) and t != name and not t.startswith("tmkit_ros") and layer(t) != "core"
    )
    assert not bad, f"{MODULES[name].relative_to(ROOT)} (the shared ROS layer) imports {bad}"
