"""docs/node-parameters.md agrees with the nodes' parameter tables (read from the modules,
no node started): every documented parameter exists on its node with the documented type
and default, every parameter of a node is documented, and every table is well formed."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tmkit_executor.ros import executor_params, monitor_node, recorder_node, sim_node
from tmkit_planner.ros import dispatcher_node, planner_node
from tmkit_planner.service.pool import default_workers

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "node-parameters.md"
TABLES = {
    "planner": planner_node.PARAMETERS,
    "dispatcher": dispatcher_node.PARAMETERS,
    "executor": executor_params.PARAMETERS,
    "monitor": monitor_node.PARAMETERS,
    "recorder": recorder_node.PARAMETERS,
    "sim": sim_node.PARAMETERS,
}


def _rows() -> list[tuple[int, str, list[str], list[str], str]]:
    """(line, node, names, types, default text) of every row of the parameter table."""
    rows = []
    for i, line in enumerate(DOC.read_text().splitlines(), 1):
        cols = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cols) != 5 or cols[0] in ("node", "---") or not cols[1].startswith("`"):
            continue
        names = re.findall(r"`([^`]+)`", cols[1])
        types = [t.strip() for t in cols[2].split(",")]
        rows.append((i, cols[0], names, types, cols[3]))
    return rows


ROWS = _rows()


def _value(text: str, kind: str):
    text = text.strip()
    if text.startswith("`") and text.endswith("`"):
        text = text[1:-1]
    if text == '""':
        return ""
    if kind == "bool":
        return {"true": True, "false": False}[text]
    if kind == "int":
        return default_workers() if text == "cores" else int(text)
    if kind == "float":
        return float(text)
    return text


def test_the_document_lists_every_node():
    assert {node for _, node, _, _, _ in ROWS} >= {"planner", "executor", "monitor", "recorder", "sim"}
    assert len(ROWS) > 40


@pytest.mark.parametrize("row", ROWS, ids=[f"line{r[0]}" for r in ROWS])
def test_a_documented_parameter_has_its_documented_type_and_default(row):
    line, node, names, types, default_text = row
    where = f"{DOC.relative_to(ROOT)}:{line}"
    params = {p.name: p for p in TABLES[node]}
    for name in names:
        assert name in params, f"{where}: {node} has no parameter {name}"
    if len(types) == 1:
        types = types * len(names)
    assert len(types) == len(names), f"{where}: {len(types)} types for {len(names)} parameters"
    if len(names) == 1 and types[0] == "string[]":
        defaults = [tuple(re.findall(r"`([^`]+)`", default_text))]
    else:
        texts = [t.strip() for t in default_text.split(",")]
        assert len(texts) == len(names), f"{where}: {len(texts)} defaults for {len(names)} parameters"
        defaults = [_value(t, k) for t, k in zip(texts, types, strict=True)]
    for name, kind, default in zip(names, types, defaults, strict=True):
        p = params[name]
        assert p.type_name == kind, f"{where}: {node} {name} is a {p.type_name}, the document says {kind}"
        assert p.default == default, f"{where}: {node} {name} defaults to {p.default!r}, the document says {default!r}"


@pytest.mark.parametrize("node", sorted(TABLES))
def test_a_table_names_each_parameter_once_with_a_description(node):
    names = [p.name for p in TABLES[node]]
    assert len(names) == len(set(names)), f"{node}: a parameter is listed twice"
    for p in TABLES[node]:
        assert p.description.strip().endswith((".", ")")), f"{node} {p.name}: the description is not a sentence"


@pytest.mark.parametrize("node", sorted(TABLES))
def test_every_parameter_of_a_node_is_documented(node):
    documented = {name for _, n, names, _, _ in ROWS if n == node for name in names}
    missing = [p.name for p in TABLES[node] if p.name not in documented]
    assert not missing, f"{DOC.relative_to(ROOT)} does not list {node}'s {missing}"


def test_the_check_resolution_has_one_default():
    """The nodes' check_resolution, the settings, the monitor, the checker, the planner and
    ``tmkit check`` take their default from tmkit_planner.defaults, the one home."""
    import inspect

    from tmkit_cli.check_cmd import check as check_command
    from tmkit_executor.execution import ExecutionSettings
    from tmkit_executor.monitoring import Monitor
    from tmkit_planner import defaults
    from tmkit_planner.checker.plan import check_plan, check_plan_with
    from tmkit_planner.motion.planner import MotionPlanner
    from tmkit_planner.tamp import TampOptions

    params = {n: {p.name: p for p in t} for n, t in TABLES.items()}
    found = {
        "executor parameter": params["executor"]["check_resolution"].default,
        "monitor parameter": params["monitor"]["check_resolution"].default,
        "ExecutionSettings": ExecutionSettings().check_resolution,
        "Monitor": inspect.signature(Monitor).parameters["check_resolution"].default,
        "check_plan": inspect.signature(check_plan).parameters["resolution"].default,
        "check_plan_with": inspect.signature(check_plan_with).parameters["resolution"].default,
        "MotionPlanner": inspect.signature(MotionPlanner).parameters["resolution"].default,
        "TampOptions": TampOptions().resolution,
        "tmkit check --resolution": next(p.default for p in check_command.params if p.name == "resolution"),
    }
    assert found == dict.fromkeys(found, defaults.CHECK_RESOLUTION)
    assert params["monitor"]["check_resolution"].fp[0] == defaults.MIN_CHECK_RESOLUTION


#: The ROS node name of each table (what a --params-file section is keyed by).
NODE_NAMES = {f"tmkit_{node}": node for node in TABLES}
PARAMS_FILES = sorted((ROOT / "examples" / "params").glob("*.yaml"))


def test_an_example_params_file_is_shipped():
    assert PARAMS_FILES, "no examples/params/*.yaml"


@pytest.mark.parametrize("path", PARAMS_FILES, ids=[p.name for p in PARAMS_FILES])
def test_example_params_files_set_declared_parameters_of_their_nodes_with_their_types(path):
    import yaml

    doc = yaml.safe_load(path.read_text())
    where = path.relative_to(ROOT)
    for section, body in doc.items():
        node = NODE_NAMES.get(section.lstrip("/"))
        assert node is not None, f"{where}: {section!r} is no tmkit node ({', '.join(sorted(NODE_NAMES))})"
        assert set(body) == {"ros__parameters"}, f"{where}: {section}: expected only ros__parameters"
        params = {p.name: p for p in TABLES[node]}
        for name, value in body["ros__parameters"].items():
            assert name in params, f"{where}: {section} has no parameter {name}"
            want = params[name].type
            got = tuple if isinstance(value, list) else type(value)
            assert got is want, f"{where}: {section} {name} is a {params[name].type_name}, the file gives {value!r}"
