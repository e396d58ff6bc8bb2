"""ChArUco board specification (validated once), its OpenCV board object, and corner detection in images.

Board frame: origin at the board's outer top-left corner, x along the squares_x direction, y along squares_y
(down in the printed image), z = x cross y, pointing *into* the board; the printed face looks towards -z.
Corner ``i`` of the board is ``BoardSpec.corners[i]`` (OpenCV ChArUco corner id order).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from .errors import BoardSpecError, DetectionError

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

MIN_SQUARES = 3


def dictionary_names() -> list[str]:
    """The predefined ArUco dictionary names cv2.aruco knows (e.g. ``DICT_4X4_50``)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board: squares along x and y, square and marker side lengths in metres, ArUco dictionary."""

    squares_x: int
    squares_y: int
    square_length: float
    marker_length: float
    dictionary: str = "DICT_4X4_50"
    legacy_pattern: bool = False

    def __post_init__(self) -> None:
        for name in ("squares_x", "squares_y"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < MIN_SQUARES:
                raise BoardSpecError(f"board {name} must be an integer >= {MIN_SQUARES}, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("square_length", "marker_length"):
            v = getattr(self, name)
            try:
                f = float(v)
            except (TypeError, ValueError) as exc:
                raise BoardSpecError(f"board {name} must be a number in metres, got {v!r}") from exc
            if not np.isfinite(f) or f <= 0.0:
                raise BoardSpecError(f"board {name} must be a positive length in metres, got {v!r}")
            object.__setattr__(self, name, f)
        if self.marker_length >= self.square_length:
            raise BoardSpecError(f"board marker_length {self.marker_length} m must be smaller than square_length "
                                 f"{self.square_length} m (the marker sits inside a white square)")
        if self.dictionary not in dictionary_names():
            raise BoardSpecError(f"unknown ArUco dictionary {self.dictionary!r}; use one of cv2.aruco.DICT_* "
                                 f"(e.g. DICT_4X4_50, DICT_5X5_100)")
        size = self.dictionary_size
        if self.n_markers > size:
            raise BoardSpecError(f"board {self.squares_x}x{self.squares_y} needs {self.n_markers} markers but "
                                 f"dictionary {self.dictionary} has only {size}; use a larger dictionary")
        object.__setattr__(self, "legacy_pattern", bool(self.legacy_pattern))

    @property
    def n_markers(self) -> int:
        """Markers on the board (one per white square)."""
        return (self.squares_x * self.squares_y) // 2

    @property
    def n_corners(self) -> int:
        """Interior chessboard corners (the ChArUco corners)."""
        return (self.squares_x - 1) * (self.squares_y - 1)

    @property
    def dictionary_size(self) -> int:
        """Markers in the ArUco dictionary."""
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return int(d.bytesList.shape[0])

    @property
    def size_m(self) -> tuple[float, float]:
        """Board width and height in metres."""
        return self.squares_x * self.square_length, self.squares_y * self.square_length

    @cached_property
    def cv_board(self) -> Any:
        """The cv2.aruco.CharucoBoard for this spec."""
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        try:
            board = cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_length,
                                           self.marker_length, d)
        except cv2.error as exc:
            raise BoardSpecError(f"OpenCV rejected the board spec {self}: {exc}") from exc
        board.setLegacyPattern(self.legacy_pattern)
        return board

    @cached_property
    def corners(self) -> F64:
        """(n_corners, 3) corner positions in the board frame (z = 0), indexed by ChArUco corner id."""
        return np.asarray(self.cv_board.getChessboardCorners(), dtype=float).reshape(-1, 3)

    @cached_property
    def _detector(self) -> Any:
        params = cv2.aruco.CharucoParameters()
        params.minMarkers = 2
        det_params = cv2.aruco.DetectorParameters()
        det_params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        return cv2.aruco.CharucoDetector(self.cv_board, params, det_params)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for YAML."""
        return {"squares_x": self.squares_x, "squares_y": self.squares_y, "square_length": self.square_length,
                "marker_length": self.marker_length, "dictionary": self.dictionary,
                "legacy_pattern": self.legacy_pattern}

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> BoardSpec:
        """Validated spec from a dict with the keys of :meth:`to_dict`; names the source on error."""
        if not isinstance(data, dict):
            raise BoardSpecError(f"{source}: board spec must be a mapping")
        if isinstance(data.get("board"), dict):
            data = data["board"]
        allowed = {"squares_x", "squares_y", "square_length", "marker_length", "dictionary", "legacy_pattern"}
        unknown = set(data) - allowed
        if unknown:
            raise BoardSpecError(f"{source}: unknown board keys {sorted(unknown)} (allowed: {sorted(allowed)})")
        missing = {"squares_x", "squares_y", "square_length", "marker_length"} - set(data)
        if missing:
            raise BoardSpecError(f"{source}: board spec is missing {sorted(missing)}")
        try:
            return cls(**data)
        except BoardSpecError as exc:
            raise BoardSpecError(f"{source}: {exc}") from exc

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> BoardSpec:
        """Load a board spec YAML file."""
        p = Path(path)
        if not p.is_file():
            raise BoardSpecError(f"board spec file {p} does not exist")
        try:
            data = yaml.safe_load(p.read_text(encoding="utf-8"))
        except yaml.YAMLError as exc:
            raise BoardSpecError(f"{p}: not valid YAML: {exc}") from exc
        return cls.from_dict(data, str(p))

    def board_image(self, px_per_square: int = 100, margin_px: int = 0) -> NDArray[np.uint8]:
        """Printable mono8 image of the board at ``px_per_square`` pixels per square (plus margins)."""
        w = self.squares_x * px_per_square + 2 * margin_px
        h = self.squares_y * px_per_square + 2 * margin_px
        img = self.cv_board.generateImage((w, h), marginSize=margin_px, borderBits=1)
        return np.asarray(img, dtype=np.uint8)


@dataclass(frozen=True)
class Detection:
    """Board corners found in one image: ChArUco ids (M,) and their pixel positions (M, 2)."""

    ids: I64
    corners: F64

    def __post_init__(self) -> None:
        ids = np.asarray(self.ids, dtype=np.int64).ravel()
        uv = np.asarray(self.corners, dtype=float).reshape(-1, 2)
        if ids.shape[0] != uv.shape[0]:
            raise DetectionError(f"detection has {ids.shape[0]} ids but {uv.shape[0]} corners")
        if not np.all(np.isfinite(uv)):
            raise DetectionError("detection has non-finite corner coordinates")
        if np.unique(ids).size != ids.size:
            raise DetectionError("detection has duplicate corner ids")
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "corners", uv)

    def __len__(self) -> int:
        return int(self.ids.shape[0])


def detect(spec: BoardSpec, image: NDArray[Any]) -> Detection:
    """Detect the board's ChArUco corners in a mono8 or bgr8 image; an empty Detection when none are found."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise DetectionError(f"detect needs a uint8 mono or bgr image, got {img.dtype} {img.shape}")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    cc, ci, _, _ = spec._detector.detectBoard(img)
    if cc is None or ci is None or len(ci) == 0:
        return Detection(np.zeros(0, np.int64), np.zeros((0, 2)))
    return Detection(np.asarray(ci).ravel(), np.asarray(cc, dtype=float).reshape(-1, 2))


def collinear(spec: BoardSpec, ids: I64) -> bool:
    """True when the corners ``ids`` lie on one line of the board (a degenerate view for pose and calibration)."""
    ids = np.asarray(ids, dtype=np.int64)
    if ids.size < 3:
        return True
    p = spec.corners[ids, :2]
    sv = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    return bool(sv[-1] < 1e-6 * max(sv[0], 1e-12))


def detect_views(spec: BoardSpec, images: list[list[NDArray[Any] | None]]) -> list[dict[int, Detection]]:
    """Detect the board in ``images[v][c]`` (None = camera c has no image in view v): ``views[v][c]``."""
    out: list[dict[int, Detection]] = []
    for row in images:
        dets = {}
        for c, img in enumerate(row):
            if img is None:
                continue
            d = detect(spec, img)
            if len(d):
                dets[c] = d
        out.append(dets)
    return out
