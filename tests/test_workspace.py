"""The workspace itself: every package is a real ament_python package and `colcon build` succeeds."""

from __future__ import annotations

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
REQUIRED = {"hand_msgs_py", "hand_carver", "hand_calib", "hand_ukf", "hand_retarget", "hand_sim", "hand_eval"}


def test_required_packages_present() -> None:
    assert REQUIRED <= set(PACKAGES)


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
