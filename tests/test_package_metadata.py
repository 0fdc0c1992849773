"""The ROS package metadata agrees with the code (read from the files, no build).

* Every package.xml parses and validates with catkin_pkg (format 3); its name is
  its folder's, and ``ros_ws/src`` links to it.
* One version everywhere: package.xml, setup.py and ``__version__``.
* ament_python packages: setup.py's name, the ament resource marker, setup.cfg's
  script folder, and console scripts that name an existing function.
* Every ROS package a package's code imports is an ``exec_depend`` of it.
* The pip line in package.xml comments pins what requirements.txt pins.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in ROOT.glob("*/package.xml"))
PYTHON_PACKAGES = [n for n in PACKAGES if (ROOT / n / "setup.py").exists()]
#: ROS Python modules that are not message packages, by the ROS package that provides them
ROS_MODULES = {
    "rclpy": "rclpy",
    "rcl_interfaces": "rcl_interfaces",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "ament_index_python": "ament_index_python",
    "rosidl_runtime_py": "rosidl_runtime_py",
    "builtin_interfaces": "builtin_interfaces",
    "tmkit_ros": "tmkit_planner",  # the shared ROS layer, shipped by tmkit_planner (tmkit_ros/__init__.py says why)
}


def _pkg(name: str):
    return parse_package(str(ROOT / name / "package.xml"))


def _setup_call(name: str) -> ast.Call:
    tree = ast.parse((ROOT / name / "setup.py").read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup"]
    assert len(calls) == 1, f"{name}/setup.py: expected one setup() call"
    return calls[0]


def _kw(call: ast.Call, key: str):
    for k in call.keywords:
        if k.arg == key:
            return k.value
    raise KeyError(key)


def _constants(name: str) -> dict[str, str]:
    tree = ast.parse((ROOT / name / "setup.py").read_text())
    out = {}
    for n in tree.body:
        if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant) and isinstance(n.value.value, str):
            for t in n.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = n.value.value
    return out


def _value(name: str, node: ast.expr) -> str:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return _constants(name)[node.id]
    raise AssertionError(f"{name}/setup.py: cannot read {ast.dump(node)}")


def _python_packages(name: str) -> list[Path]:
    """The Python packages a ROS package ships: its own and any other top-level one (not its tests)."""
    return sorted(d for d in (ROOT / name).iterdir() if (d / "__init__.py").is_file() and d.name != "test")


def _imported_tops(name: str) -> set[str]:
    tops = set()
    for f in (f for d in _python_packages(name) for f in d.rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                tops.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                tops.add(node.module.split(".")[0])
    return tops


def test_every_package_is_found_and_linked_into_the_workspace():
    assert {"tmkit_msgs", "tmkit_planner", "tmkit_executor", "tmkit_cli"} <= set(PACKAGES)
    for name in PACKAGES:
        link = ROOT / "ros_ws" / "src" / name
        assert link.is_symlink() and link.resolve() == (ROOT / name).resolve(), (
            f"ros_ws/src/{name} must link to {name}/"
        )


@pytest.mark.parametrize("name", PACKAGES)
def test_package_xml_is_valid_format_3(name):
    pkg = _pkg(name)
    pkg.validate()
    assert pkg.package_format == 3
    assert pkg.name == name
    assert pkg.description.strip() and pkg.licenses and pkg.maintainers
    assert pkg.get_build_type() in ("ament_python", "ament_cmake")


@pytest.mark.parametrize("name", PYTHON_PACKAGES)
def test_one_version_and_name_everywhere(name):
    pkg = _pkg(name)
    call = _setup_call(name)
    assert _value(name, _kw(call, "name")) == name
    assert _value(name, _kw(call, "version")) == pkg.version, f"{name}: setup.py and package.xml versions differ"
    init = (ROOT / name / name / "__init__.py").read_text()
    m = re.search(r'^__version__ = "([^"]+)"', init, re.M)
    assert m is not None and m.group(1) == pkg.version, f"{name}/__init__.py __version__ must be {pkg.version}"
    assert pkg.get_build_type() == "ament_python"
    assert (ROOT / name / "resource" / name).is_file(), f"{name}: ament resource marker missing"
    cfg = (ROOT / name / "setup.cfg").read_text()
    assert f"script_dir=$base/lib/{name}" in cfg and f"install_scripts=$base/lib/{name}" in cfg


@pytest.mark.parametrize("name", PYTHON_PACKAGES)
def test_console_scripts_name_existing_functions(name):
    eps = _kw(_setup_call(name), "entry_points")
    scripts = next(v for k, v in zip(eps.keys, eps.values, strict=True) if k.value == "console_scripts")
    for elt in scripts.elts:
        script, _, target = elt.value.partition("=")
        module, _, func = target.strip().partition(":")
        parts = module.split(".")
        path = ROOT / name / Path(*parts)
        src = path.with_suffix(".py") if path.with_suffix(".py").exists() else path / "__init__.py"
        assert src.exists(), f"{name}: console script {script.strip()} names missing module {module}"
        defs = {n.name for n in ast.parse(src.read_text()).body if isinstance(n, ast.FunctionDef | ast.ClassDef)}
        assigned = {
            t.id
            for n in ast.parse(src.read_text()).body
            if isinstance(n, ast.Assign)
            for t in n.targets
            if isinstance(t, ast.Name)
        }
        assert func in defs | assigned, f"{name}: console script {script.strip()} names missing {module}:{func}"


@pytest.mark.parametrize("name", PYTHON_PACKAGES)
def test_every_imported_ros_package_is_an_exec_depend(name):
    deps = {d.name for d in _pkg(name).exec_depends} | {name}
    ros_tops = {t for t in _imported_tops(name) if t in ROS_MODULES or t.endswith("_msgs") or t in PACKAGES} - {name}
    missing = sorted(ROS_MODULES.get(t, t) for t in ros_tops if ROS_MODULES.get(t, t) not in deps)
    assert not missing, f"{name}/package.xml lacks exec_depend for {missing}"


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-\[\]]+)==(\S+)", line)
        if m:
            pins[re.sub(r"\[.*\]", "", m.group(1)).lower()] = m.group(2)
    return pins


@pytest.mark.parametrize("name", PYTHON_PACKAGES)
def test_pip_lines_in_package_xml_match_requirements(name):
    text = (ROOT / name / "package.xml").read_text()
    pins = _pins()
    for dist, version in re.findall(r"\b([A-Za-z][A-Za-z0-9_.\-]*)==([0-9][^\s]*)", text):
        assert pins.get(dist.lower()) == version, (
            f"{name}/package.xml pins {dist}=={version}, requirements.txt {pins.get(dist.lower())}"
        )


def test_pip_line_in_the_readme_matches_requirements():
    pins = _pins()
    lines = [ln for ln in (ROOT / "README.md").read_text().splitlines() if ln.startswith("pip install ") and "==" in ln]
    assert lines, "README.md: the pip line for full ROS 2 installs is missing"
    for ln in lines:
        for dist, version in re.findall(r"\b([A-Za-z][A-Za-z0-9_.\-]*)==([0-9][^\s]*)", ln):
            assert pins.get(dist.lower()) == version, (
                f"README.md pins {dist}=={version}, requirements.txt {pins.get(dist.lower())}"
            )
