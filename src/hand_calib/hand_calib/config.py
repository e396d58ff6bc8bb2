"""Calibration parameters, validated once (built from ROS parameters, CLI flags or defaults)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

from hand_msgs_py.contract import WORKSPACE_CENTRE, WORKSPACE_SIZE

from .errors import CalibConfigError


@dataclass(frozen=True)
class CalibConfig:
    """Every tunable of the calibration.  Lengths in metres, angles in radians.

    ``workspace_*``: the carving box; a hand whose voxels touch its faces is cut off (``outside_workspace``).
    ``min_frames``: fewest frames a session needs.  ``open_iou``/``min_open_frames``: the open hold is the leading run
    of frames whose voxel set overlaps the first frame's by at least ``open_iou`` (intersection over union).
    ``move_fraction``: a frame shows a moving digit when at least this fraction of the open hand's voxels is vacated.
    ``min_moving_frames``: frames a digit must move in to count as calibrated.  ``fit_frames``: frames per finger used
    by the joint fit (spread over the finger's motion, most bent first).  ``inside_weight``: weight of model points
    that fall deeper inside the observed hull than they were in the open hand (the hull bulges in concavities, so
    this error is less trustworthy than a model point outside the hull).  ``joint_blend``: width (m) of the smooth
    hand-over between two links' rotations at a joint during the fit.  ``max_nfev``: least-squares evaluations.
    ``max_model_points``: surface points per finger in the fit (evenly thinned).
    ``model``: the fit objective (``hull``: the open hull's surface must keep its signed depth in every frame;
    ``core``: round cones of the measured girth x ``core_scale`` must lie inside every frame's hull, thesis Eq. 3.1;
    ``auto``: ``hull`` when the open hull's finger cross-sections are round (bulge < ``auto_bulge``), else
    ``core``).  ``proportion_prior``: weight of a weak prior on the distal/middle phalanx ratio (Table C.1 hands).
    ``carve_surface``: drop open-hull finger voxels that the fitted motion refutes (see calibrate.py).
    """

    workspace_centre: tuple[float, float, float] = WORKSPACE_CENTRE
    workspace_size: tuple[float, float, float] = WORKSPACE_SIZE
    min_frames: int = 20
    open_iou: float = 0.9
    min_open_frames: int = 5
    move_fraction: float = 0.01
    min_moving_frames: int = 4
    fit_frames: int = 12
    max_model_points: int = 600
    inside_weight: float = 0.5
    joint_blend: float = 0.002
    max_nfev: int = 40
    loss_scale: float = 0.002
    max_voxels: int = 400_000
    model: str = "auto"
    auto_bulge: float = 1.4
    core_scale: float = 0.8
    core_inside_weight: float = 0.0
    proportion_prior: float = 0.15
    carve_surface: bool = True

    def __post_init__(self) -> None:
        for name in ("workspace_centre", "workspace_size"):
            v = np.asarray(getattr(self, name), dtype=float).ravel()
            if v.size == 1:
                v = np.repeat(v, 3)
            if v.size != 3 or not np.all(np.isfinite(v)):
                raise CalibConfigError(name, f"must be 1 or 3 finite numbers, got {getattr(self, name)!r}")
            if name == "workspace_size" and np.any(v <= 0):
                raise CalibConfigError(name, f"must be positive, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        for name, lo in (("min_frames", 3), ("min_open_frames", 1), ("min_moving_frames", 1), ("fit_frames", 2), ("max_model_points", 50),
                         ("max_nfev", 1), ("max_voxels", 100)):
            v = getattr(self, name)
            if int(v) != v or v < lo:
                raise CalibConfigError(name, f"must be an integer >= {lo}, got {v!r}")
        for name, lo, hi in (("open_iou", 0.0, 1.0), ("move_fraction", 0.0, 0.5), ("inside_weight", 0.0, 1.0),
                             ("joint_blend", 0.0, 0.02), ("loss_scale", 1e-5, 0.05),
                             ("proportion_prior", 0.0, 10.0), ("auto_bulge", 1.0, 5.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise CalibConfigError(name, f"must be a number in [{lo}, {hi}], got {v!r}")
        if self.model not in ("auto", "hull", "core"):
            raise CalibConfigError("model", f"must be 'auto', 'hull' or 'core', got {self.model!r}")
        if not (0.3 <= self.core_scale <= 1.2 and 0.0 <= self.core_inside_weight <= 1.0):
            raise CalibConfigError("core_scale", f"core_scale must be in [0.3, 1.2] and core_inside_weight in "
                                                 f"[0, 1], got {self.core_scale}, {self.core_inside_weight}")
        if self.min_open_frames >= self.min_frames:
            raise CalibConfigError("min_open_frames", f"{self.min_open_frames} must be below min_frames "
                                                      f"({self.min_frames})")

    @staticmethod
    def from_mapping(values: Mapping[str, Any]) -> "CalibConfig":
        """Build from a plain mapping; unknown keys are an error naming the known ones."""
        known = {f.name for f in fields(CalibConfig)}
        unknown = set(values) - known
        if unknown:
            raise CalibConfigError(sorted(unknown)[0], f"unknown parameter; known: {', '.join(sorted(known))}")
        return CalibConfig(**dict(values))

    @property
    def workspace_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) corners of the workspace box."""
        c = np.asarray(self.workspace_centre)
        s = np.asarray(self.workspace_size)
        return c - s / 2, c + s / 2
