"""hand-rig-calib over image folders and a bag: rig YAML, report, no overwrite, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from hand_msgs_py.bagio import BagWriter
from hand_msgs_py.camera import load_rig
from hand_msgs_py.contract import image_topic
from hand_msgs_py.convert import numpy_to_image
from hand_rig.calibrate import world_from_board_pose
from hand_rig.charuco import BoardSpec
from hand_rig.cli import main
from hand_rig.config import sources_from_rig_dict
from hand_rig.errors import CaptureConfigError
from hand_rig.render import BoardRenderer, render_views, rig_errors, ring_rig, simulate_views

SPEC = BoardSpec(10, 8, 0.03, 0.018)
BOARD_ARGS = ["--squares", "10x8", "--square-length", "0.03", "--marker-length", "0.018"]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A 4-camera rig and 48 rendered views written as image folders (file stem = view)."""
    rig = ring_rig(4, elevations_deg=(25.0, 45.0), distance=0.5)
    sim = simulate_views(rig, SPEC, 48, np.random.default_rng(5))
    images = render_views(sim, BoardRenderer(SPEC), only_seen=True)
    root = tmp_path_factory.mktemp("views")
    for c in range(4):
        (root / f"cam{c}").mkdir()
    for v, row in enumerate(images):
        for c, img in enumerate(row):
            if img is not None:
                cv2.imwrite(str(root / f"cam{c}" / f"view{v:03d}.png"), img)
    return rig, sim, images, root


@pytest.mark.slow
def test_image_folders_to_rig_yaml(rendered, tmp_path: Path, capsys) -> None:
    rig, sim, _, root = rendered
    out = tmp_path / "rig.yaml"
    report = tmp_path / "report.json"
    assert main(["--images", str(root), *BOARD_ARGS, "--out", str(out), "--report", str(report),
                 "--devices", "0,1,videos/c2.avi,3"]) == 0
    text = capsys.readouterr().out
    assert "cam2" in text and "overall reprojection RMS" in text
    cal = load_rig(out)
    assert [c.name for c in cal.cameras] == ["cam0", "cam1", "cam2", "cam3"]
    rep = json.loads(report.read_text())
    assert rep["rms_px"] < 0.3 and [c["views"] >= 4 for c in rep["cameras"]] == [True] * 4
    assert rep["board"]["squares_x"] == 10
    # World = the board's first pose: the first view (sorted file stems) that survived filtering.
    stems = sorted({p.stem for c in range(4) for p in (root / f"cam{c}").iterdir()})
    first = int(stems[rep["first_view"]][4:])
    assert rep["first_view_name"] == stems[rep["first_view"]]
    err = rig_errors(cal, rig, world_from_board_pose(sim.poses[first]))
    assert err.pos_mm.max() < 3.0 and err.rot_deg.max() < 0.5 and err.focal_pct.max() < 0.5
    # The camera node can read the same YAML: device keys from --devices.
    data = yaml.safe_load(out.read_text())
    assert [c["device"] for c in data["cameras"]] == [0, 1, "videos/c2.avi", 3]
    with pytest.raises(CaptureConfigError, match="does not exist"):
        sources_from_rig_dict(data, tmp_path, str(out))  # videos/c2.avi is not there: a clear config error

    # Never overwrite unless asked.
    before = out.read_bytes()
    assert main(["--images", str(root), *BOARD_ARGS, "--out", str(out)]) == 2
    assert "already exists; pass --force" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert main(["--images", str(root), *BOARD_ARGS, "--out", str(out), "--force", "--world", "cam1"]) == 0
    np.testing.assert_allclose(load_rig(out).by_name("cam1").T_world_cam, np.eye(4), atol=1e-9)


@pytest.mark.slow
def test_bag_input(rendered, tmp_path: Path) -> None:
    _rig, _sim, images, _ = rendered
    bag = tmp_path / "board_bag"
    with BagWriter(bag) as w:
        for v, row in enumerate(images):
            stamp = 1_000_000_000 + v * 100_000_000
            for c, img in enumerate(row):
                if img is not None:
                    w.write(image_topic(c), numpy_to_image(img, "mono8", stamp, f"cam{c}_optical"), stamp)
    board = tmp_path / "board.yaml"
    board.write_text(yaml.safe_dump(SPEC.to_dict()))
    out = tmp_path / "rig.yaml"
    assert main(["--bag", str(bag), "--board", str(board), "--out", str(out)]) == 0
    assert len(load_rig(out)) == 4


@pytest.mark.parametrize("args, needle", [
    (["--squares", "10x8", "--square-length", "0.03", "--marker-length", "0.03"], "must be smaller than"),
    (["--squares", "10", "--square-length", "0.03", "--marker-length", "0.02"], "--squares must look like"),
    (["--squares", "10x8"], "needs --board FILE, or all of"),
    (["--squares", "12x10", "--square-length", "0.03", "--marker-length", "0.02"], "dictionary DICT_4X4_50 has only"),
])
def test_bad_board_spec(rendered, tmp_path: Path, capsys, args: list[str], needle: str) -> None:
    out = tmp_path / "rig.yaml"
    assert main(["--images", str(rendered[3]), *args, "--out", str(out)]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()


def test_input_errors(rendered, tmp_path: Path, capsys) -> None:
    out = tmp_path / "rig.yaml"
    assert main(["--images", str(tmp_path / "none"), *BOARD_ARGS, "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
    empty = tmp_path / "empty"
    (empty / "cam0").mkdir(parents=True)
    (empty / "cam1").mkdir()
    cv2.imwrite(str(empty / "cam0" / "a.png"), np.zeros((48, 64), np.uint8))
    assert main(["--images", str(empty), *BOARD_ARGS, "--out", str(out)]) == 2
    assert "['cam1'] contain no images" in capsys.readouterr().err
    cv2.imwrite(str(empty / "cam1" / "a.png"), np.zeros((48, 64), np.uint8))
    assert main(["--images", str(empty), *BOARD_ARGS, "--out", str(out)]) == 2
    assert "never saw the board" in capsys.readouterr().err
    assert main(["--images", str(rendered[3]), *BOARD_ARGS, "--out", str(out), "--world", "cam9"]) == 2
    assert "--world must be 'board' or one of" in capsys.readouterr().err
    assert not out.exists()


def test_write_board_image(tmp_path: Path, capsys) -> None:
    png = tmp_path / "board.png"
    assert main(["--write-board", str(png), *BOARD_ARGS, "--board-dpi", "100"]) == 0
    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    px = round(0.03 / 0.0254 * 100)
    assert img.shape == (10 * px, 12 * px)  # 8 + 2 margin squares high, 10 + 2 wide
    from hand_rig.charuco import detect
    assert len(detect(SPEC, img)) == SPEC.n_corners
    assert main(["--write-board", str(png), *BOARD_ARGS]) == 2
    assert "already exists" in capsys.readouterr().err
