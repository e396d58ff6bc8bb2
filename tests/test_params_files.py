"""Params files stated once: the generated files match their config modules, and graph.yaml only overrides
parameters that some node declares, with a value of the right type, in range and different from the default."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from hand_msgs_py.params import ParamError, ParamSpec, check_kind

REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "src/hand_eval/config/graph.yaml"


def _params_script() -> Any:
    spec = importlib.util.spec_from_file_location("params_script", REPO / "scripts/params.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["params_script"] = mod
    spec.loader.exec_module(mod)
    return mod


PARAMS = _params_script()
LOADED = {n.path: PARAMS.load(n) for n in PARAMS.NODES}
AVAILABLE = {path: v for path, v in LOADED.items() if not isinstance(v, str)}
DECLARED: dict[str, dict[str, ParamSpec]] = {name: {s.name: s for s in specs} for name, specs in AVAILABLE.values()}


@pytest.mark.parametrize("node", PARAMS.NODES, ids=lambda n: n.path)
def test_generated_params_file_matches_its_config_module(node: Any) -> None:
    loaded = LOADED[node.path]
    if isinstance(loaded, str):
        pytest.skip(loaded)
    name, specs = loaded
    path = REPO / node.path
    assert path.is_file(), f"{node.path} is missing: run `make params`"
    assert path.read_text(encoding="utf-8") == PARAMS.document(node, name, specs), (
        f"{node.path} drifted from {node.module}: run `make params`")


def test_params_check_mode_reports_drift(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    node = PARAMS.NODES[0]
    fake = tmp_path / "carver.yaml"
    fake.write_text("# stale\n")
    monkeypatch.setattr(PARAMS, "ROOT", tmp_path)
    monkeypatch.setattr(PARAMS, "NODES", (PARAMS.NodeParams(node.module, node.package, node.executable,
                                                             "carver.yaml"),))
    assert PARAMS.main(["--check"]) == 1
    assert "carver.yaml" in capsys.readouterr().err
    assert PARAMS.main([]) == 0 and PARAMS.main(["--check"]) == 0


@pytest.mark.parametrize("name", sorted(DECLARED))
def test_every_parameter_is_described(name: str) -> None:
    specs = DECLARED[name]
    assert not [s for s in specs.values() if not s.description], f"{name}: parameters without a description"
    for s in specs.values():
        s.check(s.default)                               # every default lies in its own range


def _graph_sections() -> dict[str, dict[str, Any]]:
    doc = yaml.safe_load(GRAPH.read_text(encoding="utf-8")) or {}
    out = {}
    for key, section in doc.items():
        assert key.startswith("/**/"), f"graph.yaml: section {key!r} must use the /**/<node> wildcard"
        assert set(section) == {"ros__parameters"}, f"graph.yaml: {key} must hold only ros__parameters"
        out[key.removeprefix("/**/")] = section["ros__parameters"] or {}
    return out


def test_graph_overrides_are_declared_typed_in_range_and_not_defaults() -> None:
    problems = []
    for node, values in _graph_sections().items():
        if node not in DECLARED:
            problems.append(f"{node}: no node of that name declares parameters "
                            f"(known: {', '.join(sorted(DECLARED))})")
            continue
        specs = DECLARED[node]
        for name, value in values.items():
            spec = specs.get(name)
            if spec is None:
                problems.append(f"{node}.{name}: not a parameter of {node}")
                continue
            try:
                check_kind(spec, value)
                spec.check(value)
            except ParamError as exc:
                problems.append(f"{node}.{name}: {exc}")
                continue
            if value == spec.default:
                problems.append(f"{node}.{name}: {value!r} is the default; graph.yaml holds overrides only")
    assert not problems, "graph.yaml:\n  " + "\n  ".join(problems)


def test_graph_overrides_each_give_a_reason() -> None:
    lines = [ln for ln in GRAPH.read_text(encoding="utf-8").splitlines() if re.match(r"^ {4}\S", ln)]
    assert lines, "graph.yaml overrides nothing"
    missing = [ln.strip() for ln in lines if "#" not in ln]
    assert not missing, f"graph.yaml overrides without a one-line reason: {missing}"


@pytest.mark.node
@pytest.mark.parametrize("module, factory", [("hand_carver.config", "hand_carver.node:CarverNode"),
                                             ("hand_calib.config", "hand_calib.node:CalibratorNode"),
                                             ("hand_retarget.config", "hand_retarget.node:RetargeterNode")])
def test_generated_params_file_loads_into_its_node(rclpy_context: Any, module: str, factory: str) -> None:
    """rcl parses the generated file and the node starts with exactly the declared defaults."""
    node_params = next(n for n in PARAMS.NODES if n.module == module)
    loaded = LOADED[node_params.path]
    assert not isinstance(loaded, str), loaded
    mod_name, cls_name = factory.split(":")
    cls = getattr(importlib.import_module(mod_name), cls_name)
    node = cls(context=rclpy_context, cli_args=["--ros-args", "--params-file", str(REPO / node_params.path)])
    try:
        for spec in loaded[1]:
            value = node.get_parameter(spec.name).value
            if not isinstance(value, (str, bool, int, float)):
                value = list(value)
            assert value == spec.default, spec.name
    finally:
        node.destroy_node()
