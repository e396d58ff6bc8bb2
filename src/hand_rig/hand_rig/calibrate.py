"""Multi-camera rig calibration from ChArUco views: intrinsics per camera, extrinsics, bundle adjustment.

Pipeline (numpy in, :class:`RigCalibration` out, no ROS):

1. validate and filter the detections (too few or collinear corners are dropped, counted in the report);
2. per camera: ``cv2.calibrateCamera`` (K and plumb_bob D) on its own views, giving board poses in that camera;
   views at grazing incidence (beyond ``max_incidence_deg``) are dropped and the camera is re-fitted;
3. the view graph (cameras linked by shared views) must be connected; initial extrinsics are chained
   breadth-first from the reference camera with rotation averaging over the shared views;
4. a bundle adjustment (``scipy.optimize.least_squares``, TRF, robust loss, sparse Jacobian) over every camera's
   extrinsics, optionally every camera's intrinsics, and every board pose; the reference camera fixes the gauge;
5. the result is expressed in the requested world frame: the board's first pose, or a chosen camera.

World frame "board": origin at the board's outer top-left corner of the first view in which any camera saw it, x
along the board's squares_x edge, z out of the printed face (so a board lying face-up on a table gives a z-up world,
REP 103), y = z cross x.  That is the board frame of :mod:`hand_rig.charuco` turned by 180 deg about x.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix

from hand_msgs_py.camera import Camera, Intrinsics, Rig, plumb_bob_distort
from hand_msgs_py.transforms import invert_transform, make_transform, rot_x

from .charuco import BoardSpec, Detection, collinear
from .errors import (
    CalibOptionsError,
    CalibrationError,
    CameraNeverSawBoardError,
    DetectionError,
    InputError,
    TooFewCornersError,
    ViewGraphError,
)

F64 = NDArray[np.float64]

#: T_board_world for the "board" world frame: the board frame turned 180 deg about x (z out of the printed face).
T_BOARD_WORLD = make_transform(rot_x(np.pi), np.zeros(3))
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")


@dataclass(frozen=True)
class CalibOptions:
    """Options of :func:`calibrate_rig`, validated once."""

    min_corners: int = 8
    min_views: int = 4
    estimate_distortion: bool = True
    fix_k3: bool = True
    refine_intrinsics: bool = True
    max_incidence_deg: float = 60.0
    loss: str = "soft_l1"
    f_scale_px: float = 1.0
    world: str = "board"
    max_nfev: int = 100
    outlier_factor: float = 3.0

    def __post_init__(self) -> None:
        if self.min_corners < 6:
            raise CalibOptionsError(f"min_corners must be >= 6 (a homography needs well over 4 points), got "
                                    f"{self.min_corners}")
        if self.min_views < 2:
            raise CalibOptionsError(f"min_views must be >= 2 (planar intrinsics need several orientations), got "
                                    f"{self.min_views}")
        if not 0.0 < self.max_incidence_deg <= 90.0:
            raise CalibOptionsError(f"max_incidence_deg must be in (0, 90], got {self.max_incidence_deg}")
        if self.loss not in LOSSES:
            raise CalibOptionsError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        if not self.f_scale_px > 0:
            raise CalibOptionsError(f"f_scale_px must be positive, got {self.f_scale_px}")
        if self.outlier_factor != 0 and self.outlier_factor < 2.0:
            raise CalibOptionsError(f"outlier_factor must be 0 (off) or >= 2 (times the robust RMS), got "
                                    f"{self.outlier_factor}")
        if not self.world:
            raise CalibOptionsError("world must be 'board' or a camera name")


@dataclass
class CameraReport:
    """Per-camera quality: views and corners used, reprojection RMS/max after the bundle adjustment."""

    name: str
    views: int
    corners: int
    rms_px: float
    max_px: float
    intrinsics_rms_px: float
    rejected: dict[str, int] = field(default_factory=dict)


@dataclass
class RigCalibration:
    """The calibrated rig plus the report and the optimised board poses (T_world_board per view, None if unseen)."""

    rig: Rig
    cameras: list[CameraReport]
    rms_px: float
    board_poses: list[F64 | None]
    shared_views: NDArray[np.int64]
    world: str
    seconds: float
    ba_nfev: int
    ba_initial_rms_px: float
    rms_all_px: float
    outliers: int
    observations: int

    def report(self) -> dict[str, Any]:
        """JSON-ready summary: per-camera RMS and coverage, pairwise shared views, overall RMS."""
        return {
            "world": self.world,
            "rms_px": self.rms_px,
            "rms_all_px": self.rms_all_px,
            "observations": self.observations,
            "outliers": self.outliers,
            "ba_initial_rms_px": self.ba_initial_rms_px,
            "ba_nfev": self.ba_nfev,
            "seconds": self.seconds,
            "views_used": int(sum(p is not None for p in self.board_poses)),
            "first_view": next((v for v, p in enumerate(self.board_poses) if p is not None), None),
            "cameras": [{"name": c.name, "views": c.views, "corners": c.corners, "rms_px": c.rms_px,
                         "max_px": c.max_px, "intrinsics_only_rms_px": c.intrinsics_rms_px,
                         "rejected": c.rejected} for c in self.cameras],
            "shared_views": self.shared_views.tolist(),
        }

    def table(self) -> str:
        """Human-readable per-camera table (coverage and reprojection error)."""
        lines = [f"{'camera':<10}{'views':>6}{'corners':>9}{'rms px':>9}{'max px':>9}{'intr rms':>10}  rejected"]
        for c in self.cameras:
            rej = ", ".join(f"{k}={v}" for k, v in c.rejected.items() if v) or "-"
            lines.append(f"{c.name:<10}{c.views:>6}{c.corners:>9}{c.rms_px:>9.3f}{c.max_px:>9.3f}"
                         f"{c.intrinsics_rms_px:>10.3f}  {rej}")
        lines.append(f"overall reprojection RMS {self.rms_px:.3f} px over {self.observations - self.outliers} "
                     f"inlier corners ({self.outliers} outliers dropped; {self.rms_all_px:.3f} px over all; "
                     f"{self.ba_initial_rms_px:.3f} px before BA), world = {self.world}")
        return "\n".join(lines)


def rodrigues(r: F64) -> F64:
    """Batched axis-angle (..., 3) -> rotation matrices (..., 3, 3)."""
    r = np.asarray(r, dtype=float)
    th = np.linalg.norm(r, axis=-1)[..., None, None]
    kx, ky, kz = r[..., 0], r[..., 1], r[..., 2]
    zero = np.zeros_like(kx)
    k = np.stack([np.stack([zero, -kz, ky], -1), np.stack([kz, zero, -kx], -1), np.stack([-ky, kx, zero], -1)], -2)
    small = th < 1e-8
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th ** 2 / 6.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th ** 2 / 24.0, (1.0 - np.cos(ths)) / ths ** 2)
    return np.eye(3) + a * k + b * (k @ k)


def rotvec(m: F64) -> F64:
    """Rotation matrix -> axis-angle 3-vector (OpenCV Rodrigues)."""
    return np.asarray(cv2.Rodrigues(np.asarray(m, dtype=float))[0], dtype=np.float64).ravel()


def _to_T(rvec: F64, tvec: F64) -> F64:
    return make_transform(rodrigues(np.asarray(rvec, float).ravel()), np.asarray(tvec, float).ravel())


def _mean_transform(ts: Sequence[F64]) -> F64:
    """Chordal mean of rotations (SVD projection of their sum) and mean translation."""
    r_sum = np.sum([t[:3, :3] for t in ts], axis=0)
    u, _, vt = np.linalg.svd(r_sum)
    r = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    return make_transform(r, np.mean([t[:3, 3] for t in ts], axis=0))


def _project(pc: F64, intr: F64) -> F64:
    """Project (N, 3) camera points with per-row intrinsics (N, 9) = fx, fy, cx, cy, k1, k2, p1, p2, k3."""
    z = pc[:, 2]
    zs = np.where(np.abs(z) < 1e-9, 1e-9, z)
    x = pc[:, 0] / zs
    y = pc[:, 1] / zs
    xd, yd = plumb_bob_distort(x, y, *intr[:, 4:9].T)
    return np.stack([intr[:, 0] * xd + intr[:, 2], intr[:, 1] * yd + intr[:, 3]], axis=1)


def _intr_vector(intr: Intrinsics) -> F64:
    k, d = intr.K, intr.D
    return np.array([k[0, 0], k[1, 1], k[0, 2], k[1, 2], *d[:5]])


def _check_inputs(spec: BoardSpec, names: Sequence[str], sizes: Sequence[tuple[int, int]],
                  views: Sequence[dict[int, Detection]]) -> None:
    if len(names) != len(sizes):
        raise DetectionError(f"{len(names)} camera names but {len(sizes)} image sizes")
    if not views:
        raise TooFewCornersError("no board views were given")
    for v, obs in enumerate(views):
        for c, det in obs.items():
            if not 0 <= c < len(names):
                raise DetectionError(f"view {v}: camera index {c} is outside the rig (0..{len(names) - 1})")
            if len(det) and (det.ids.min() < 0 or det.ids.max() >= spec.n_corners):
                raise DetectionError(f"view {v}, {names[c]}: corner id {int(det.ids.max())} is not on the "
                                     f"{spec.squares_x}x{spec.squares_y} board ({spec.n_corners} corners); "
                                     f"is the board spec right?")
            w, h = sizes[c]
            if len(det) and (det.corners.min() < -1.0 or det.corners[:, 0].max() > w
                             or det.corners[:, 1].max() > h):
                raise DetectionError(f"view {v}, {names[c]}: corners lie outside the {w}x{h} image")


def _components(n: int, edges: NDArray[np.bool_]) -> list[list[int]]:
    seen = [-1] * n
    comps: list[list[int]] = []
    for s in range(n):
        if seen[s] >= 0:
            continue
        comp, queue = [], deque([s])
        seen[s] = len(comps)
        while queue:
            a = queue.popleft()
            comp.append(a)
            for b in np.flatnonzero(edges[a]):
                if seen[b] < 0:
                    seen[b] = len(comps)
                    queue.append(int(b))
        comps.append(sorted(comp))
    return comps


def _calibrate_intrinsics(spec: BoardSpec, size: tuple[int, int], dets: list[Detection], opt: CalibOptions,
                          name: str) -> tuple[Intrinsics, list[F64], F64, float]:
    """cv2.calibrateCamera on one camera's views: intrinsics, T_cam_board per view, per-view RMS, overall RMS."""
    obj = [spec.corners[d.ids].astype(np.float32) for d in dets]
    img = [d.corners.astype(np.float32).reshape(-1, 1, 2) for d in dets]
    flags = 0
    if not opt.estimate_distortion:
        flags |= cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    elif opt.fix_k3:
        flags |= cv2.CALIB_FIX_K3
    try:
        rms, k, d, rvecs, tvecs, _, _, per_view = cv2.calibrateCameraExtended(  # type: ignore[call-overload]
            obj, img, (int(size[0]), int(size[1])), None, None, flags=flags)
    except cv2.error as exc:
        raise CalibrationError(f"{name}: OpenCV intrinsic calibration failed: {exc}") from exc
    d5 = np.zeros(5)
    d5[: min(5, d.size)] = np.asarray(d).ravel()[:5]
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(d5))):
        raise CalibrationError(f"{name}: intrinsic calibration gave non-finite K or D")
    poses = [_to_T(r, t) for r, t in zip(rvecs, tvecs)]
    return Intrinsics(int(size[0]), int(size[1]), k, d5), poses, np.asarray(per_view).ravel(), float(rms)


def calibrate_rig(spec: BoardSpec, names: Sequence[str], sizes: Sequence[tuple[int, int]],
                  views: Sequence[dict[int, Detection]], options: CalibOptions | None = None) -> RigCalibration:
    """Calibrate a rig from board detections ``views[v][camera_index]``; see the module docstring.

    Raises :class:`CameraNeverSawBoardError`, :class:`TooFewCornersError`, :class:`ViewGraphError`,
    :class:`DetectionError` or :class:`CalibrationError` with a message naming the cameras concerned.
    """
    t0 = time.perf_counter()
    opt = options if options is not None else CalibOptions()
    n_cam = len(names)
    _check_inputs(spec, names, sizes, views)
    if opt.world != "board" and opt.world not in names:
        raise InputError(f"world must be 'board' or one of the cameras {list(names)}, got {opt.world!r}")

    rejected = [{"few_corners": 0, "collinear": 0, "incidence": 0} for _ in range(n_cam)]
    raw = np.zeros(n_cam, np.int64)
    use: list[dict[int, Detection]] = []
    for obs in views:
        kept = {}
        for c, det in obs.items():
            if len(det) == 0:
                continue
            raw[c] += 1
            if len(det) < opt.min_corners:
                rejected[c]["few_corners"] += 1
            elif collinear(spec, det.ids):
                rejected[c]["collinear"] += 1
            else:
                kept[c] = det
        use.append(kept)
    never = [names[c] for c in range(n_cam) if raw[c] == 0]
    if never:
        raise CameraNeverSawBoardError(f"camera(s) {never} never saw the board in any of the {len(views)} views; "
                                       f"move the board through their field of view")

    def views_of(c: int) -> list[int]:
        return [v for v, obs in enumerate(use) if c in obs]

    def require_views(c: int) -> None:
        vs = views_of(c)
        if len(vs) < opt.min_views:
            raise TooFewCornersError(
                f"{names[c]}: only {len(vs)} view(s) with >= {opt.min_corners} non-collinear corners (need "
                f"{opt.min_views}); {int(raw[c])} view(s) had detections, rejected {rejected[c]}")

    intrinsics: list[Intrinsics] = []
    intr_rms = np.zeros(n_cam)
    pose_cb: list[dict[int, F64]] = []
    cos_max = np.cos(np.deg2rad(opt.max_incidence_deg))
    for c in range(n_cam):
        require_views(c)
        for attempt in range(3):
            vs = views_of(c)
            intr, poses, _, rms = _calibrate_intrinsics(spec, sizes[c], [use[v][c] for v in vs], opt, names[c])
            grazing = [v for v, t in zip(vs, poses)
                       if float(-t[:3, 2] @ (-t[:3, 3] / np.linalg.norm(t[:3, 3]))) < cos_max]
            if not grazing or attempt == 2:
                break
            for v in grazing:
                del use[v][c]
            rejected[c]["incidence"] += len(grazing)
            require_views(c)
        intrinsics.append(intr)
        intr_rms[c] = rms
        pose_cb.append(dict(zip(views_of(c), poses)))

    # View graph on the surviving detections.
    shared = np.zeros((n_cam, n_cam), np.int64)
    for obs in use:
        cs = sorted(obs)
        for a in cs:
            for b in cs:
                shared[a, b] += 1
    edges = (shared > 0) & ~np.eye(n_cam, dtype=bool)
    comps = _components(n_cam, edges)
    if len(comps) > 1:
        groups = [[names[c] for c in comp] for comp in comps]
        raise ViewGraphError(f"the view graph is disconnected: camera groups {groups} share no board view; "
                             f"show the board to cameras of different groups at the same time")

    ref = names.index(opt.world) if opt.world != "board" else int(np.argmax(np.diag(shared)))
    T_ref_cam: dict[int, F64] = {ref: np.eye(4)}
    T_ref_board: dict[int, F64] = {}

    def board_from_known(v: int) -> None:
        ts = [T_ref_cam[c] @ pose_cb[c][v] for c in use[v] if c in T_ref_cam]
        if ts:
            T_ref_board[v] = _mean_transform(ts)

    for v in pose_cb[ref]:
        board_from_known(v)
    while len(T_ref_cam) < n_cam:
        best, best_n = -1, 0
        for c in range(n_cam):
            if c in T_ref_cam:
                continue
            n = sum(v in T_ref_board for v in pose_cb[c])
            if n > best_n:
                best, best_n = c, n
        if best < 0:
            raise ViewGraphError("could not chain the extrinsics through the view graph")
        T_ref_cam[best] = _mean_transform([T_ref_board[v] @ invert_transform(pose_cb[best][v])
                                           for v in pose_cb[best] if v in T_ref_board])
        for v in pose_cb[best]:
            board_from_known(v)
    view_ids = sorted(T_ref_board)

    # Bundle adjustment.
    n_ip = 4 + (0 if not opt.estimate_distortion else (4 if opt.fix_k3 else 5)) if opt.refine_intrinsics else 0
    free_cams = [c for c in range(n_cam) if c != ref]
    cam_col = {c: 6 * k for k, c in enumerate(free_cams)}
    intr_base = 6 * len(free_cams)
    board_base = intr_base + n_ip * n_cam
    n_par = board_base + 6 * len(view_ids)

    oc, ov, oid, ouv = [], [], [], []
    for v in view_ids:
        for c, det in use[v].items():
            oc.append(np.full(len(det), c))
            ov.append(np.full(len(det), view_ids.index(v)))
            oid.append(det.ids)
            ouv.append(det.corners)
    cam_i = np.concatenate(oc)
    view_i = np.concatenate(ov)
    pts = spec.corners[np.concatenate(oid)]
    uv = np.concatenate(ouv)

    x0 = np.zeros(n_par)
    for c in free_cams:
        t = invert_transform(T_ref_cam[c])
        x0[cam_col[c]:cam_col[c] + 3] = rotvec(t[:3, :3])
        x0[cam_col[c] + 3:cam_col[c] + 6] = t[:3, 3]
    intr0 = np.stack([_intr_vector(i) for i in intrinsics])
    if n_ip:
        x0[intr_base:board_base] = intr0[:, :n_ip].ravel()
    for k, v in enumerate(view_ids):
        x0[board_base + 6 * k:board_base + 6 * k + 3] = rotvec(T_ref_board[v][:3, :3])
        x0[board_base + 6 * k + 3:board_base + 6 * k + 6] = T_ref_board[v][:3, 3]

    def unpack(x: F64) -> tuple[F64, F64, F64, F64, F64]:
        cr = np.zeros((n_cam, 3))
        ct = np.zeros((n_cam, 3))
        if free_cams:
            ce = x[:intr_base].reshape(-1, 6)
            cr[free_cams] = ce[:, :3]
            ct[free_cams] = ce[:, 3:]
        intr = intr0.copy()
        if n_ip:
            intr[:, :n_ip] = x[intr_base:board_base].reshape(n_cam, n_ip)
        be = x[board_base:].reshape(-1, 6)
        return cr, ct, intr, be[:, :3], be[:, 3:]

    def residuals_of(x: F64, sel: NDArray[np.bool_]) -> F64:
        cr, ct, intr, br, bt = unpack(x)
        rc = rodrigues(cr)
        rb = rodrigues(br)
        ci, vi = cam_i[sel], view_i[sel]
        pr = np.einsum("nij,nj->ni", rb[vi], pts[sel]) + bt[vi]
        pc = np.einsum("nij,nj->ni", rc[ci], pr) + ct[ci]
        return (_project(pc, intr[ci]) - uv[sel]).ravel()

    def adjust(x_start: F64, sel: NDArray[np.bool_]) -> Any:
        ci, vi = cam_i[sel], view_i[sel]
        cam_start = np.array([cam_col.get(c, -1) for c in range(n_cam)])[ci]
        blocks = [np.where(cam_start[:, None] >= 0, cam_start[:, None] + np.arange(6), -1),
                  intr_base + n_ip * ci[:, None] + np.arange(n_ip),
                  board_base + 6 * vi[:, None] + np.arange(6)]
        cols = np.concatenate(blocks, axis=1)
        obs_rows = np.repeat(np.arange(ci.size), cols.shape[1])
        cols = cols.ravel()
        keep = cols >= 0
        rr = np.concatenate([2 * obs_rows[keep], 2 * obs_rows[keep] + 1])
        cc = np.concatenate([cols[keep], cols[keep]])
        sparsity = coo_matrix((np.ones(rr.size, np.int8), (rr, cc)), shape=(2 * ci.size, n_par)).tocsr()
        sparsity.data[:] = 1
        try:
            sol = least_squares(residuals_of, x_start, jac_sparsity=sparsity, method="trf", loss=opt.loss,
                                f_scale=opt.f_scale_px, x_scale="jac", max_nfev=opt.max_nfev, xtol=1e-8,
                                ftol=1e-8, tr_options={"atol": 1e-8, "btol": 1e-8}, args=(sel,))
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise CalibrationError(f"bundle adjustment failed: {exc}") from exc
        if not np.all(np.isfinite(sol.x)):
            raise CalibrationError("bundle adjustment produced non-finite parameters")
        return sol

    every = np.ones(len(uv), bool)
    initial_rms = float(np.sqrt(np.mean(np.sum(residuals_of(x0, every).reshape(-1, 2) ** 2, axis=1))))
    sol = adjust(x0, every)
    nfev = int(sol.nfev)
    inlier = every
    if opt.outlier_factor > 0:
        norm = np.linalg.norm(sol.fun.reshape(-1, 2), axis=1)
        # Rayleigh-distributed residual norms: RMS = 1.2011 * median; robust to the outliers themselves.
        inlier = norm <= opt.outlier_factor * 1.2011 * np.median(norm)
        if not inlier.all():
            sol = adjust(sol.x, inlier)
            nfev += int(sol.nfev)
    for c in range(n_cam):
        rejected[c]["outliers"] = int(np.sum(~inlier & (cam_i == c)))
    err = np.linalg.norm(residuals_of(sol.x, every).reshape(-1, 2), axis=1)
    cr, ct, intr_x, br, bt = unpack(sol.x)

    T_ref_cams = [invert_transform(_to_T(cr[c], ct[c])) for c in range(n_cam)]
    boards_ref = {v: _to_T(br[k], bt[k]) for k, v in enumerate(view_ids)}
    if opt.world == "board":
        T_world_ref = invert_transform(boards_ref[view_ids[0]] @ T_BOARD_WORLD)
    else:
        T_world_ref = invert_transform(T_ref_cams[ref])
    cams = []
    reports = []
    for c in range(n_cam):
        fx, fy, cx, cy = intr_x[c, :4]
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        try:
            intrinsic = Intrinsics(int(sizes[c][0]), int(sizes[c][1]), K, intr_x[c, 4:9])
            cams.append(Camera(names[c], intrinsic, T_world_ref @ T_ref_cams[c]))
        except ValueError as exc:
            raise CalibrationError(f"{names[c]}: calibrated parameters are invalid: {exc}") from exc
        e = err[(cam_i == c) & inlier]
        reports.append(CameraReport(names[c], int(np.sum([c in use[v] for v in view_ids])), int(e.size),
                                    float(np.sqrt(np.mean(e ** 2))), float(e.max()), float(intr_rms[c]),
                                    rejected[c]))
    board_poses: list[F64 | None] = [T_world_ref @ boards_ref[v] if v in boards_ref else None
                                     for v in range(len(views))]
    return RigCalibration(Rig(tuple(cams)), reports, float(np.sqrt(np.mean(err[inlier] ** 2))), board_poses,
                          shared, opt.world, time.perf_counter() - t0, nfev, initial_rms,
                          float(np.sqrt(np.mean(err ** 2))), int(np.sum(~inlier)), int(err.size))


def world_from_board_pose(T_ref_board: F64) -> F64:
    """T_world_ref for the "board" world convention given the first board pose in any reference frame."""
    return invert_transform(np.asarray(T_ref_board, dtype=float) @ T_BOARD_WORLD)
