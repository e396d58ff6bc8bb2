"""Board spec validation and corner detection on rendered views."""

from __future__ import annotations

import numpy as np
import pytest

from hand_rig.charuco import BoardSpec, Detection, collinear, detect
from hand_rig.errors import BoardSpecError, DetectionError
from hand_rig.render import BoardRenderer, board_facing, project_board, ring_rig


def test_board_geometry() -> None:
    spec = BoardSpec(10, 8, 0.03, 0.018)
    assert spec.n_corners == 63 and spec.n_markers == 40
    assert spec.corners.shape == (63, 3)
    np.testing.assert_allclose(spec.corners[0], [0.03, 0.03, 0.0])
    np.testing.assert_allclose(spec.corners[1] - spec.corners[0], [0.03, 0.0, 0.0])
    assert BoardSpec.from_dict(spec.to_dict()) == spec


@pytest.mark.parametrize("kwargs, needle", [
    (dict(squares_x=10, squares_y=8, square_length=0.03, marker_length=0.03), "must be smaller than square_length"),
    (dict(squares_x=10, squares_y=8, square_length=0.03, marker_length=0.04), "must be smaller than square_length"),
    (dict(squares_x=12, squares_y=10, square_length=0.03, marker_length=0.02, dictionary="DICT_4X4_50"),
     "needs 60 markers but dictionary DICT_4X4_50 has only 50"),
    (dict(squares_x=2, squares_y=8, square_length=0.03, marker_length=0.02), "squares_x must be an integer >= 3"),
    (dict(squares_x=5, squares_y=5, square_length=-0.03, marker_length=0.02), "square_length must be a positive"),
    (dict(squares_x=5, squares_y=5, square_length=0.03, marker_length=0.02, dictionary="DICT_9X9_1"),
     "unknown ArUco dictionary"),
])
def test_inconsistent_board_spec(kwargs: dict, needle: str) -> None:
    with pytest.raises(BoardSpecError, match=needle):
        BoardSpec(**kwargs)


def test_board_yaml_errors(tmp_path) -> None:
    p = tmp_path / "board.yaml"
    p.write_text("squares_x: 5\nsquares_y: 5\nsquare_length: 0.03\nmarker_size: 0.02\n")
    with pytest.raises(BoardSpecError, match="unknown board keys"):
        BoardSpec.load(p)
    p.write_text("board: {squares_x: 5, squares_y: 4, square_length: 0.04, marker_length: 0.03}\n")
    assert BoardSpec.load(p).n_corners == 12
    with pytest.raises(BoardSpecError, match="does not exist"):
        BoardSpec.load(tmp_path / "nope.yaml")


def test_detection_validation() -> None:
    with pytest.raises(DetectionError, match="2 ids but 3 corners"):
        Detection(np.array([1, 2]), np.zeros((3, 2)))
    with pytest.raises(DetectionError, match="duplicate"):
        Detection(np.array([1, 1]), np.zeros((2, 2)))
    spec = BoardSpec(5, 4, 0.04, 0.03)
    assert collinear(spec, np.array([0, 1, 2, 3]))
    assert collinear(spec, np.array([0, 5, 10]))  # a diagonal
    assert not collinear(spec, np.array([0, 1, 4]))


def test_detect_rendered_view_matches_projection() -> None:
    """Corners found in a rendered, distorted view lie where the camera model projects them."""
    spec = BoardSpec(10, 8, 0.03, 0.018)
    rig = ring_rig(2, distortion=[-0.12, 0.06, 0.001, -0.0008, 0.0])
    cam = rig[0]
    T = board_facing(cam.center, np.array([0.02, -0.01, 0.0]), 0.3, spec)
    img = BoardRenderer(spec).render(cam, T)
    det = detect(spec, img)
    gt = project_board(cam, spec, T)
    assert len(det) >= 0.9 * len(gt) > 40
    _common, i_det, i_gt = np.intersect1d(det.ids, gt.ids, return_indices=True)
    err = np.linalg.norm(det.corners[i_det] - gt.corners[i_gt], axis=1)
    assert np.median(err) < 0.1 and err.max() < 0.5
    # The board turned away from the camera renders as background only.
    back = BoardRenderer(spec).render(cam, board_facing(-cam.center, np.zeros(3), 0.0, spec))
    assert len(detect(spec, back)) == 0 and np.all(back == back[0, 0])
