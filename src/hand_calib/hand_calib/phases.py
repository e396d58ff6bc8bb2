"""Phases of the calibration motion: the open hold, then each digit bending toward the palm and back.

Every frame is compared with the open hand as voxel sets on the world lattice:

* the **open hold** is the leading run of frames that overlap the first by ``open_iou`` (IoU) or more and vacate less
  than ``move_fraction`` of its voxels (the same test that later flags a moving digit);
  its voxels present in at least half of the hold frames become the open hull (the surface source, thesis 3.4.2);
* afterwards a frame's **vacated** voxels (in the open hull, not in the frame) show where a digit moved away from, and
  its **added** voxels where it moved to.  The palm frame (PCA of the open hull; +x toward the side the vacated
  voxels lie, the palm normal pointing away from the added voxels since fingers flex palmar) places the vacated
  centroid: digits in the distal part of the hand are the four fingers, ordered across its breadth (index on the
  thumb side), anything proximal or beyond the index's side is the thumb.

The same :class:`PhaseTracker` runs live in the node (one frame at a time, for ``/diagnostics``) and offline.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.skeleton import DIGITS, FINGERS, THUMB

from .config import CalibConfig
from .errors import CalibInputError, EmptyCloudError, NonFiniteCloudError, OutsideWorkspaceError
from .grid import index_keys, keys_to_indices, lattice_indices

F64 = NDArray[np.float64]
KEYS = NDArray[np.int64]

PHASE_OPEN = "open_hold"
PHASE_WAIT = "waiting"


def check_frame(points: ArrayLike, leaf_size: float, config: CalibConfig, label: str = "frame") -> F64:
    """Validate one voxel cloud: non-empty, finite, inside the workspace box, not absurdly large."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise CalibInputError("bad_cloud", f"{label}: voxel centres must be (N, 3), got shape {p.shape}")
    if len(p) == 0:
        raise EmptyCloudError(f"{label}: the voxel cloud is empty -- no hand was carved; check that the hand is in "
                              "view of every camera and that the silhouettes are not blank")
    if not (np.isfinite(leaf_size) and 1e-4 <= leaf_size <= 0.05):
        raise CalibInputError("bad_leaf_size", f"{label}: leaf size {leaf_size} m is outside [0.0001, 0.05] m; "
                                               "check the carver's leaf_size")
    if not np.all(np.isfinite(p)):
        bad = int(np.count_nonzero(~np.all(np.isfinite(p), axis=1)))
        raise NonFiniteCloudError(f"{label}: {bad} of {len(p)} voxel centres are NaN or infinite; the cloud is "
                                  "corrupt -- re-record or re-carve the frame")
    if len(p) > config.max_voxels:
        raise CalibInputError("not_a_hand", f"{label}: {len(p)} voxels (> max_voxels {config.max_voxels}); this is "
                                            "not a hand -- check the silhouettes (background subtraction failed?)")
    lo, hi = config.workspace_bounds
    margin = 0.75 * leaf_size
    out = np.any((p < lo + margin) | (p > hi - margin), axis=1)
    if np.any(out):
        c = p.mean(axis=0)
        raise OutsideWorkspaceError(
            f"{label}: {int(out.sum())} of {len(p)} voxels touch or leave the workspace box "
            f"[{lo.round(3).tolist()}, {hi.round(3).tolist()}] (hand centroid {c.round(3).tolist()}): the hull is cut "
            "off. Move the hand to the centre of the camera volume, or enlarge workspace_size")
    return p


def frame_keys(points: F64, leaf_size: float) -> KEYS:
    """Sorted unique lattice keys of a frame's voxels."""
    return np.unique(index_keys(lattice_indices(points, leaf_size)))


_NEIGHBOUR_OFFSETS = np.array([1 << 42, -(1 << 42), 1 << 21, -(1 << 21), 1, -1], dtype=np.int64)


def solid_mask(keys: KEYS) -> NDArray[np.bool_]:
    """Voxels of a sorted key set with at least 4 of their 6 face neighbours in the set.

    A moving digit vacates a solid chunk; silhouette noise vacates scattered boundary voxels, which this drops.
    """
    n = np.zeros(len(keys), dtype=np.int8)
    for off in _NEIGHBOUR_OFFSETS:
        n += np.isin(keys + off, keys, assume_unique=True)
    return n >= 4


def solid_count(keys: KEYS) -> int:
    """Number of :func:`solid_mask` voxels."""
    return int(np.count_nonzero(solid_mask(keys))) if len(keys) else 0


def iou(a: KEYS, b: KEYS) -> float:
    """Intersection over union of two sorted key sets."""
    inter = np.count_nonzero(np.isin(a, b, assume_unique=True))
    union = len(a) + len(b) - inter
    return inter / union if union else 1.0


@dataclass
class FrameInfo:
    """What one frame showed: its phase label, the moving digit (or None) and the vacated/added voxel counts."""

    index: int
    phase: str
    digit: str | None
    vacated: int
    added: int
    vacated_centroid: F64 | None = None


@dataclass
class PalmAxes:
    """Palm frame from the open hull: centroid, unit axes (x toward the fingers, y toward the thumb, z dorsal)."""

    centroid: F64
    axes: F64                      # (3, 3) rows x, y, z
    x_range: tuple[float, float]
    finger_y_range: tuple[float, float]

    def local(self, pts: ArrayLike) -> F64:
        """World points -> palm-frame coordinates (relative to the centroid)."""
        return (np.asarray(pts, dtype=float) - self.centroid) @ self.axes.T


@dataclass
class PhaseTracker:
    """Incremental phase detection (see the module docstring); ``add`` one frame at a time."""

    leaf_size: float
    config: CalibConfig = field(default_factory=CalibConfig)
    frames: list[KEYS] = field(default_factory=list)
    infos: list[FrameInfo] = field(default_factory=list)
    open_end: int | None = None
    open_keys: KEYS | None = None
    open_points: F64 | None = None
    axes: PalmAxes | None = None
    _x_sign_votes: float = 0.0
    _z_sign_votes: float = 0.0
    _pending: list[tuple[int, F64, F64]] = field(default_factory=list)

    # ------------------------------------------------------------------ feeding
    def add(self, points: F64) -> FrameInfo:
        """Register one validated frame and return what it showed."""
        k = len(self.frames)
        keys = frame_keys(points, self.leaf_size)
        self.frames.append(keys)
        if self.open_end is None:
            first = self.frames[0]
            vacated = solid_count(first[~np.isin(first, keys, assume_unique=True)])
            if (vacated < max(self.config.move_fraction * len(first), 10)
                    and iou(keys, first) >= self.config.open_iou):
                info = FrameInfo(k, PHASE_OPEN, None, 0, 0)
                self.infos.append(info)
                return info
            self._close_open_hold(k)
        info = self._classify(k, keys)
        self.infos.append(info)
        return info

    @property
    def palm(self) -> PalmAxes:
        """The palm axes (set when the open hold ends)."""
        if self.axes is None:
            raise RuntimeError("the palm axes are known only once the open hold has ended")
        return self.axes

    @property
    def hull_keys(self) -> KEYS:
        """Lattice keys of the open hull (set when the open hold ends)."""
        if self.open_keys is None:
            raise RuntimeError("the open hull is known only once the open hold has ended")
        return self.open_keys

    @property
    def hull_points(self) -> F64:
        """Voxel centres of the open hull (set when the open hold ends)."""
        if self.open_points is None:
            raise RuntimeError("the open hull is known only once the open hold has ended")
        return self.open_points

    def _close_open_hold(self, end: int) -> None:
        """The hold ended at frame ``end``: build the open hull and its unsigned PCA axes."""
        self.open_end = end
        hold = np.concatenate(self.frames[:end])
        uniq, counts = np.unique(hold, return_counts=True)
        self.open_keys = uniq[counts * 2 >= end]
        pts = np.asarray((keys_to_indices(self.open_keys) + 0.5) * self.leaf_size, dtype=np.float64)
        self.open_points = pts
        c = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
        self.axes = PalmAxes(c, vt.copy(), (0.0, 0.0), (0.0, 0.0))
        self._refresh_ranges()

    def _refresh_ranges(self) -> None:
        ax = self.palm
        loc = ax.local(self.hull_points)
        x0, x1 = float(loc[:, 0].min()), float(loc[:, 0].max())
        distal = loc[loc[:, 0] > x0 + 0.6 * (x1 - x0)]
        ax.x_range = (x0, x1)
        ax.finger_y_range = (float(np.percentile(distal[:, 1], 1)), float(np.percentile(distal[:, 1], 99)))

    @property
    def hold_frames(self) -> int:
        """Frames in the open hold so far (all frames while it lasts)."""
        return len(self.frames) if self.open_end is None else self.open_end

    def _classify(self, k: int, keys: KEYS) -> FrameInfo:
        hull = self.hull_keys
        vac_mask = ~np.isin(hull, keys, assume_unique=True)
        add_mask = ~np.isin(keys, hull, assume_unique=True)
        nv, na = int(vac_mask.sum()), int(add_mask.sum())
        if solid_count(hull[vac_mask]) < max(self.config.move_fraction * len(hull), 10):
            return FrameInfo(k, PHASE_WAIT, None, nv, na)
        h = self.leaf_size
        vc = self.hull_points[vac_mask].mean(axis=0)
        ac = ((keys_to_indices(keys[add_mask]) + 0.5) * h).mean(axis=0) if na else self.palm.centroid
        self._x_sign_votes += float((vc - self.palm.centroid) @ self.palm.axes[0]) * nv
        self._z_sign_votes += float((self.palm.centroid - ac) @ self.palm.axes[2]) * na
        self._orient()
        digit = self.digit_of(vc)
        self._pending.append((k, vc, ac))
        return FrameInfo(k, digit, digit, nv, na, vc)

    def _orient(self) -> None:
        """Flip the PCA axes so x points to the fingers and z dorsal (y = z x x, toward the thumb of a right hand)."""
        a = self.palm.axes
        x = a[0] * (1.0 if self._x_sign_votes >= 0 else -1.0)
        z = a[2] * (1.0 if self._z_sign_votes >= 0 else -1.0)
        y = np.cross(z, x)
        new = np.stack([x, y, z])
        if not np.allclose(new, a):
            self.palm.axes = new
            self._refresh_ranges()

    def _is_thumb(self, c: F64) -> bool:
        x0, x1 = self.palm.x_range
        return bool(c[0] < x0 + 0.5 * (x1 - x0) or c[1] > self.palm.finger_y_range[1])

    def _nearest_finger(self, y: float) -> str:
        """Finger whose expected lateral position is nearest ``y`` (palm frame).

        The vacated centroid of a bending finger lies about half way along it, where the four fingers of a flat hand
        sit at (3/4, 1/4, -1/4, -3/4) x 0.6 of the half-breadth of the spread fingertips (measured distal band).
        """
        ylo, yhi = self.palm.finger_y_range
        centre, half = 0.5 * (yhi + ylo), 0.5 * (yhi - ylo)
        expected = centre + half * 0.6 * np.array([0.75, 0.25, -0.25, -0.75])
        return FINGERS[int(np.argmin(np.abs(expected - y)))]

    def digit_of(self, vacated_centroid: F64) -> str:
        """The digit whose motion vacates voxels around ``vacated_centroid`` (world): the live, per-frame rule."""
        c = self.palm.local(vacated_centroid[None])[0]
        return THUMB if self._is_thumb(c) else self._nearest_finger(float(c[1]))

    def relabel(self) -> None:
        """Re-label the moving frames once the motion is over, per episode rather than per frame.

        Episodes are runs of moving frames (gaps of at most 2 frames) whose vacated centroid stays within 8 mm
        laterally.  Thumb episodes are those in the proximal half of the hand.  Finger episodes within 6 mm of each
        other are one finger; when exactly four remain they are index..pinky in lateral order, otherwise each takes
        the nearest expected finger position.
        """
        if not self._pending:
            return
        eps: list[list[tuple[int, F64]]] = []
        last = -10
        for k, vc, _ in self._pending:
            c = self.palm.local(vc[None])[0]
            if eps and k - last <= 3 and abs(c[1] - np.mean([e[1][1] for e in eps[-1]])) < 0.008:
                eps[-1].append((k, c))
            else:
                eps.append([(k, c)])
            last = k
        labels: dict[int, str] = {}
        groups: list[tuple[float, list[int]]] = []
        for ep in eps:
            w = np.array([self.infos[k].vacated for k, _ in ep], dtype=float)
            c = np.average(np.stack([c for _, c in ep]), axis=0, weights=w)
            ks = [k for k, _ in ep]
            if self._is_thumb(c):
                labels.update(dict.fromkeys(ks, THUMB))
                continue
            for g in groups:
                if abs(g[0] - c[1]) < 0.006:
                    g[1].extend(ks)
                    break
            else:
                groups.append((float(c[1]), ks))
        if len(groups) == len(FINGERS):
            for f, (_, ks) in zip(FINGERS, sorted(groups, key=lambda g: -g[0])):
                labels.update(dict.fromkeys(ks, f))
        else:
            for y, ks in groups:
                labels.update({k: self._nearest_finger(y) for k in ks})
        for k, d in labels.items():
            self.infos[k].phase = d
            self.infos[k].digit = d

    # ------------------------------------------------------------------ reporting
    def moving_frames(self) -> dict[str, list[int]]:
        """Frame indices per digit in which that digit moved."""
        out: dict[str, list[int]] = {d: [] for d in DIGITS}
        for i in self.infos:
            if i.digit is not None:
                out[i.digit].append(i.index)
        return out

    def missing(self, digits: tuple[str, ...] = FINGERS) -> list[str]:
        """Digits (of ``digits``) not yet seen moving in enough frames."""
        mv = self.moving_frames()
        return [d for d in digits if len(mv[d]) < self.config.min_moving_frames]

    def current_phase(self) -> str:
        """The phase of the latest frame (``open_hold``, ``waiting`` or a digit name); ``idle`` before any frame."""
        return self.infos[-1].phase if self.infos else "idle"

    def status(self, digits: tuple[str, ...] = FINGERS) -> dict[str, str]:
        """Key/values for diagnostics: phase, hold length, frames per digit, what is missing."""
        mv = self.moving_frames()
        need = []
        if self.hold_frames < self.config.min_open_frames:
            need.append(f"open hold ({self.hold_frames}/{self.config.min_open_frames} frames)")
        need += [f"{d} bend" for d in self.missing(digits)]
        out = {"phase": self.current_phase(), "frames": str(len(self.frames)),
               "open_hold_frames": str(self.hold_frames)}
        out.update({f"{d}_frames": str(len(mv[d])) for d in DIGITS})
        out["missing"] = ", ".join(need) if need else "nothing"
        return out
