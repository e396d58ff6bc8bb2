"""The workspace itself: every package is a real ament_python package, its package.xml lists exactly what its modules
import (or launch), the import graph points the documented way, and `colcon build` succeeds."""

from __future__ import annotations

import ast
import configparser
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.name for p in (REPO / "src").iterdir() if (p / "package.xml").is_file())
REQUIRED = {"hand_msgs_py", "hand_sim", "hand_carver", "hand_calib", "hand_ukf", "hand_retarget", "hand_rig",
            "hand_eval", "hand_lab"}
#: the stages that run on a robot: each may import hand_msgs_py only (hand_calib also hand_carver, for offline
#: carving), never the simulator, the evaluator, the lab or another stage
STAGES = ("hand_carver", "hand_calib", "hand_ukf", "hand_retarget", "hand_rig")
STAGE_EXTRA = {"hand_calib": {"hand_carver"}}
#: third-party Python modules -> their package.xml (rosdep) keys
THIRD_PARTY = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "cv2": "python3-opencv",
    "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "numba": "python3-numba",
    "lz4": "python3-lz4",
    # PyPI only (pinned in requirements.txt); the rosdep-style names they would get
    "rosbags": "python3-rosbags", "filterpy": "python3-filterpy", "open3d": "python3-open3d",
    "mcap": "python3-mcap", "mcap_ros2": "python3-mcap-ros2-support", "backports": "python3-backports-zstd",
    "foxglove": "python3-foxglove-sdk", "websockets": "python3-websockets",
    # not in requirements.txt: bench.dex_retargeting runs in its own venv (scripts/compare_env.sh)
    "dex_retargeting": "python3-dex-retargeting",
    # zstd is the standard library's ``compression.zstd`` from Python 3.14, ``backports.zstd`` before
    "compression": "python3-backports-zstd",
}
#: ROS 2 packages imported under their own name
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "rosgraph_msgs", "std_msgs", "std_srvs",
                "sensor_msgs", "geometry_msgs", "diagnostic_msgs", "visualization_msgs", "trajectory_msgs",
                "tf2_msgs", "rosidl_adapter", "rosidl_parser", "rosidl_generator_type_description"}
#: a string naming a workspace module to start as a process (``python -m hand_calib.cli``, a launcher table)
_LAUNCH_RE = re.compile(r"hand_[a-z0-9_]+(\.[a-z0-9_]+)*")


def _modules(pkg: str) -> list[Path]:
    return sorted(p for p in (REPO / "src" / pkg / pkg).rglob("*.py") if "egg-info" not in str(p))


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the string constants that are docstrings (module, class, function) or bare string statements."""
    out: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            for stmt in body:
                if isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant):
                    out.add(id(stmt.value))
    return out


def package_uses(pkg: str) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(top-level module imported -> files importing it, workspace package launched -> files naming it)."""
    imports: dict[str, set[str]] = {}
    launched: dict[str, set[str]] = {}
    for path in _modules(pkg):
        rel = str(path.relative_to(REPO))
        tree = ast.parse(path.read_text(encoding="utf-8"), rel)
        skip = _docstrings(tree)
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif (isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip
                  and _LAUNCH_RE.fullmatch(node.value)):
                top = node.value.split(".")[0]
                if top in PACKAGES and top != pkg:
                    launched.setdefault(top, set()).add(rel)
            for name in names:
                top = name.split(".")[0]
                if top != pkg and top not in sys.stdlib_module_names and top != "__future__":
                    imports.setdefault(top, set()).add(rel)
    return imports, launched


def exec_depends(pkg: str) -> set[str]:
    """The runtime dependencies of ``pkg``'s package.xml (``exec_depend`` and ``depend``)."""
    root = ET.parse(REPO / "src" / pkg / "package.xml").getroot()
    return {d.text.strip() for d in root if d.tag in ("exec_depend", "depend") and d.text}


def _key(module: str) -> str | None:
    if module in PACKAGES or module in ROS_PACKAGES:
        return module
    return THIRD_PARTY.get(module)


def test_required_packages_present() -> None:
    assert set(PACKAGES) >= REQUIRED


@pytest.mark.parametrize("pkg", PACKAGES)
def test_ament_python_layout(pkg: str) -> None:
    root = REPO / "src" / pkg
    tree = ET.parse(root / "package.xml").getroot()
    assert tree.tag == "package" and tree.get("format") == "3"
    assert tree.findtext("name") == pkg
    assert tree.find("export/build_type").text == "ament_python"
    deps = {d.text for d in tree.iter() if d.tag.endswith("depend")}
    assert deps, f"{pkg} declares no dependencies"
    for dep in deps:
        if dep.startswith("hand_"):
            assert dep in PACKAGES, f"{pkg} depends on unknown workspace package {dep}"
    assert (root / "resource" / pkg).is_file()
    cfg = configparser.ConfigParser()
    cfg.read(root / "setup.cfg")
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"
    assert (root / pkg / "__init__.py").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("pkg", PACKAGES)
def test_console_scripts_resolve(pkg: str) -> None:
    text = (REPO / "src" / pkg / "setup.py").read_text()
    for name, target in re.findall(r"'([\w-]+) = ([\w.]+:\w+)'", text):
        module, func = target.split(":")
        spec = subprocess.run([sys.executable, "-c", f"import {module} as m; assert callable(m.{func})"],
                              capture_output=True, text=True, timeout=60)
        assert spec.returncode == 0, f"{pkg}: console script {name} -> {target} does not import: {spec.stderr[-500:]}"


def test_colcon_meta_names_packages() -> None:
    meta = json.loads((REPO / "colcon.meta").read_text())
    assert set(meta) <= {"names", "paths"}
    assert set(meta["names"]) <= set(PACKAGES)


@pytest.mark.slow
def test_colcon_build(tmp_path: Path) -> None:
    colcon = Path(sys.executable).parent / "colcon"
    env = dict(os.environ)
    proc = subprocess.run([str(colcon), "--log-base", str(tmp_path / "log"), "build", "--base-paths", "src",
                           "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
                           "--event-handlers", "console_cohesion-"], cwd=REPO, capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    for pkg in PACKAGES:
        assert (tmp_path / "install" / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()
    assert (tmp_path / "install" / "hand_carver" / "lib" / "hand_carver" / "carver").is_file()


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_lists_exactly_what_the_modules_use(pkg: str) -> None:
    """Every import (and every workspace package started as a process) is an exec_depend, and every exec_depend is
    used; a third-party module must be in THIRD_PARTY so its rosdep key is stated once."""
    imports, launched = package_uses(pkg)
    unmapped = {m: sorted(f) for m, f in imports.items() if _key(m) is None}
    assert not unmapped, f"{pkg}: imports without a known package.xml key (add them to THIRD_PARTY): {unmapped}"
    used = {_key(m): files for m, files in imports.items()} | launched
    declared = exec_depends(pkg)
    missing = {k: sorted(f) for k, f in used.items() if k not in declared}
    assert not missing, f"{pkg}/package.xml lacks exec_depend for {missing}"
    unused = sorted(declared - set(used))
    assert not unused, f"{pkg}/package.xml declares exec_depend {unused} that no module of {pkg} imports"


def _workspace_imports(pkg: str) -> dict[str, set[str]]:
    imports, _ = package_uses(pkg)
    return {m: f for m, f in imports.items() if m in PACKAGES}


@pytest.mark.parametrize("pkg", STAGES)
def test_stage_imports_only_the_contract(pkg: str) -> None:
    """A stage imports hand_msgs_py only (hand_calib also hand_carver): no simulator, evaluator, lab or other stage."""
    allowed = {"hand_msgs_py"} | STAGE_EXTRA.get(pkg, set())
    bad = {m: sorted(f) for m, f in _workspace_imports(pkg).items() if m not in allowed}
    assert not bad, f"{pkg} imports {bad}; a stage may import only {sorted(allowed)}"


@pytest.mark.parametrize("pkg", [p for p in PACKAGES if p != "hand_lab"])
def test_nothing_imports_the_lab(pkg: str) -> None:
    """What runs on a robot (or evaluates it) never imports what only measures it."""
    files = _workspace_imports(pkg).get("hand_lab")
    assert not files, f"{pkg} imports hand_lab in {sorted(files)}"


def test_the_contract_and_the_simulator_point_down() -> None:
    """hand_msgs_py imports no workspace package; hand_sim imports hand_msgs_py only."""
    assert not _workspace_imports("hand_msgs_py")
    assert set(_workspace_imports("hand_sim")) <= {"hand_msgs_py"}
