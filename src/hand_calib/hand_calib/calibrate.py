"""The ROS-free calibration pipeline: frames of voxels -> a validated :class:`HandProfile` with fit scores.

Order of work (thesis 3.4.2, automated):

1. validate every frame (:func:`hand_calib.phases.check_frame`) and detect the phases (open hold, each finger);
2. initialize from the open hull (:mod:`hand_calib.segment`) and fit each finger's MCP/PIP/DIP positions jointly
   with its per-frame angles (:mod:`hand_calib.fit`);
3. palm geometry and the CM-MCP (metacarpal) lengths (:func:`solve_palm`): the skin barely shows where a metacarpal
   starts, so the CMC joints are placed by the project's anthropometric palm (``hand_msgs_py.profile.make_profile``:
   CMC positions and metacarpal splay scale with the mean metacarpal) and the wrist frame and the four metacarpal
   lengths are solved so that this palm puts the MCPs exactly where the fit found them.  The lateral MCP spacing
   fixes the palm's scale, the MCP positions along the hand the individual lengths;
4. the thumb keeps anthropometric lengths (fractions of the index metacarpal); its open pose is fitted to the open
   hull so its voxels are stored at the right place;
5. the open hull becomes the surface (:mod:`hand_calib.surface`), less the finger voxels that the fitted motion
   refutes (``carve_surface``: moved with their link they leave at least two frames' hulls by more than a voxel --
   phantom bulges of the open visual hull); scores go into ``profile.fit``.
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.profile import HandProfile, check_name, make_profile
from hand_msgs_py.skeleton import FINGERS, JOINT_INDEX, KEYPOINT_INDEX, N_JOINTS, THUMB
from hand_msgs_py.transforms import make_transform
from hand_msgs_py.voxels import SIZE_RTOL, VoxelCloud

from .config import CalibConfig
from .errors import CalibInputError, FingerNeverMovesError, NoOpenHoldError, TooFewFramesError
from .fit import FingerFit, fit_finger, model_for
from .grid import Box, index_keys, lattice_indices, sample, signed_distance
from .phases import PhaseTracker, check_frame
from .segment import HandInit, initialize
from .surface import assign_links, build_surface

F64 = NDArray[np.float64]
REF_METACARPAL = 0.0715      # the mean metacarpal of make_profile's reference palm (hand_msgs_py.profile)
LATERAL_WEIGHT = 0.3
Progress = Callable[[str, float], None]


def software_version() -> str:
    """The installed hand_calib version (what goes into a profile's provenance)."""
    try:
        return metadata.version("hand_calib")
    except metadata.PackageNotFoundError:
        return "unknown"


@dataclass
class CalibrationResult:
    """The profile plus everything that explains it."""

    profile: HandProfile
    fits: dict[str, FingerFit]
    tracker: PhaseTracker
    hand: HandInit
    wrist: F64                    # (4, 4) world <- wrist frame at the open hold
    q_open: F64                   # (29,) joint vector of the open hold
    timings: dict[str, float] = field(default_factory=dict)


def track_phases(frames: Sequence[ArrayLike], leaf_size: float, config: CalibConfig,
                 progress: Progress | None = None) -> PhaseTracker:
    """Validate all frames and run the phase detection over them (the batch pass)."""
    if len(frames) < config.min_frames:
        raise TooFewFramesError(f"only {len(frames)} voxel frames; calibration needs at least {config.min_frames} "
                                "(an open-hand hold, then every finger bending toward the palm in turn): record a "
                                "longer calibration motion")
    tracker = PhaseTracker(leaf_size, config)
    for i, f in enumerate(frames):
        tracker.add(check_frame(f, leaf_size, config, label=f"frame {i}"))
        if progress:
            progress("phases", (i + 1) / len(frames))
    tracker.relabel()
    if tracker.hold_frames < config.min_open_frames:
        raise NoOpenHoldError(f"the motion starts with only {tracker.hold_frames} still open-hand frame(s) (need "
                              f">= {config.min_open_frames} frames overlapping the first by IoU >= "
                              f"{config.open_iou}): start the calibration with the flat, open hand held still for "
                              "about a second")
    if tracker.open_end is None:
        raise FingerNeverMovesError(list(FINGERS), "no finger ever moves: after the open hold, bend each finger "
                                                   "toward the palm in turn")
    return tracker


def _mcp_world(fi, ff: FingerFit) -> F64:
    return fi.to_world(np.array([[ff.u_joints[0], 0.0, 0.0]]))[0]


def solve_palm(hand: HandInit, fits: dict[str, FingerFit]) -> tuple[F64, dict[str, float], float]:
    """Wrist frame (4x4, world) and metacarpal lengths consistent with the anthropometric palm (module docstring).

    Unknowns: the wrist origin in the palm plane (x0, y0) and the four metacarpal lengths; residuals: the 8 in-plane
    MCP coordinates (the lateral ones down-weighted: a visual hull's finger axes are least reliable across the
    palm) and the proximal end of the hull, which is the palm's wrist edge (this assumes no forearm in the hull).
    The wrist x axis is the mean finger direction of the open hold (a free yaw trades against the individual
    metacarpal lengths and is not observable from four MCPs).  Returns (T_world_wrist, lengths, rms residual in m).
    """
    z = hand.palm_z
    x = hand.palm_x
    y = np.cross(z, x)
    mcps = np.stack([_mcp_world(hand.fingers[f], fits[f]) for f in FINGERS])
    c = mcps.mean(axis=0)
    rel = mcps - c
    meas = np.stack([rel @ x, rel @ y], axis=1)
    z0 = 0.0
    lengths = {f: fits[f].lengths for f in FINGERS}

    def model(p: F64) -> F64:
        l1 = p[2:6]
        prof = make_profile("solve", {f: (l1[i], *lengths[f]) for i, f in enumerate(FINGERS)})
        kp = HandKinematics(prof).keypoints(np.zeros(N_JOINTS))[0]
        return np.stack([kp[KEYPOINT_INDEX[f"{f}_mcp"], :2] for f in FINGERS])

    # The proximal end of the hull is the wrist edge of the palm, taken at x = 0.006 - thickness / 2 = 0.006 - 0.013 s
    # of the wrist frame (s = mean metacarpal / 0.0715 m): the palm slab of the simulator's hand (hand_sim.primitives)
    # with make_profile's palm thickness.  For real hands this is the assumption that the wrist joint sits about
    # half a palm thickness distal of where the hand's volume ends.
    x_end = float(np.percentile((hand.open_points - c) @ x, 0.5))
    w_lat = np.array([1.0, LATERAL_WEIGHT])

    def fun(p: F64) -> F64:
        mcp = ((model(p) - (meas - p[:2])) * w_lat).ravel()
        s = float(np.mean(p[2:6])) / REF_METACARPAL
        return np.append(mcp, (x_end - p[0]) - (0.006 - 0.013 * s))

    p0 = np.r_[-float(np.mean(model(np.r_[0, 0, np.full(4, 0.07)])[:, 0])), 0.0, np.full(4, 0.07)]
    res = least_squares(fun, p0, bounds=(np.r_[-0.3, -0.2, np.full(4, 0.02)], np.r_[0.3, 0.2, np.full(4, 0.15)]),
                        x_scale=0.01)
    x0, y0 = res.x[:2]
    origin = c + x0 * x + y0 * y + z0 * z
    t = make_transform(np.stack([x, y, z], axis=1), origin)
    l1 = {f: float(res.x[2 + i]) for i, f in enumerate(FINGERS)}
    return t, l1, float(np.sqrt(np.mean(res.fun ** 2)))


def open_pose(hand: HandInit, wrist: F64) -> F64:
    """Joint vector of the open hold: each finger's MCP abduction/flexion from its axis in the wrist frame."""
    q = np.zeros(N_JOINTS)
    r = wrist[:3, :3]
    for f in FINGERS:
        d = r.T @ hand.fingers[f].ex
        q[JOINT_INDEX[f"{f}_mcp_abd"]] = float(np.arctan2(d[1], d[0]))
        q[JOINT_INDEX[f"{f}_mcp_flex"]] = float(-np.arcsin(np.clip(d[2], -1, 1)))
    return q


def fit_thumb_pose(hand: HandInit, profile: HandProfile, wrist: F64, q: F64) -> F64:
    """Thumb joint angles of the open hold: the thumb bones placed as deep inside the open hull as they fit."""
    h = hand.leaf_size
    idx = lattice_indices(hand.open_points, h)
    box = Box.around(idx, h, pad=6)
    sdf = signed_distance(box.occupancy(idx), h)[None]
    names = [f"{THUMB}_{j}" for j in ("cmc_flex", "cmc_abd", "mcp_flex", "ip")]
    ji = [JOINT_INDEX[n] for n in names]
    kin = HandKinematics(profile)
    ts = np.linspace(0.0, 1.0, 6)
    kps = [KEYPOINT_INDEX[f"{THUMB}_{k}"] for k in ("cmc", "mcp", "ip", "tip")]
    lo, hi = (np.array([profile.joint_limits[n][i] for n in names]) for i in (0, 1))

    def fun(v: F64) -> F64:
        qq = q.copy()
        qq[ji] = v
        kp = kin.fk(qq[None], wrist[None]).keypoints[0][kps]
        pts = np.concatenate([kp[s] + np.outer(ts, kp[s + 1] - kp[s]) for s in range(3)])
        d = sample(sdf, np.zeros(len(pts)), box.to_grid(pts), outside=0.05)
        return (d + 0.5 * profile.radii[THUMB][0]) / h

    starts = [np.clip(np.array(s), lo, hi)
              for s in ((0.0, 0.17, 0.0, 0.0), (0.3, 0.3, 0.2, 0.2), (-0.2, 0.0, 0.0, 0.0))]
    best = min((least_squares(fun, s, bounds=(lo, hi), loss="soft_l1", max_nfev=60) for s in starts),
               key=lambda r: r.cost)
    out = q.copy()
    out[ji] = best.x
    return out


def calibrate_clouds(clouds: Sequence[VoxelCloud], name: str, config: CalibConfig | None = None, source: str = "",
                     stamps_ns: Sequence[int] | None = None, progress: Progress | None = None,
                     scale_lengths: float | F64 = 1.0) -> CalibrationResult:
    """Calibrate a user's hand from the carver's voxel clouds of a calibration motion (one leaf size throughout).

    The same as :func:`calibrate_frames` on the clouds' centres; clouds of different leaf sizes are refused
    (``bad_leaf_size``).
    """
    sizes = [c.leaf_size for c in clouds if len(c)]
    if sizes and max(sizes) - min(sizes) > SIZE_RTOL * max(sizes):
        raise CalibInputError("bad_leaf_size", f"the clouds mix leaf sizes {min(sizes):.6g} to {max(sizes):.6g} m; "
                                               "record the session with one carver leaf_size")
    return calibrate_frames([c.centres for c in clouds], max(sizes) if sizes else 0.0, name, config, source,
                            stamps_ns, progress, scale_lengths)


def calibrate_frames(frames: Sequence[ArrayLike], leaf_size: float, name: str, config: CalibConfig | None = None,
                     source: str = "", stamps_ns: Sequence[int] | None = None, progress: Progress | None = None,
                     scale_lengths: float | F64 = 1.0) -> CalibrationResult:
    """Calibrate a user's hand from the voxel frames (``(N, 3)`` centres on the lattice of ``leaf_size``) of a
    calibration motion (see the module docstring).  Every frame is checked first (:func:`check_frame`)."""
    config = config or CalibConfig()
    check_name(name)
    t0 = time.perf_counter()
    tracker = track_phases(frames, leaf_size, config, progress)
    t1 = time.perf_counter()
    hand = initialize(tracker, scale_lengths)
    fits: dict[str, FingerFit] = {}
    for i, f in enumerate(FINGERS):
        fits[f] = fit_finger(hand.fingers[f], hand, tracker, config)
        if progress:
            progress("fit", (i + 1) / len(FINGERS))
    t2 = time.perf_counter()
    wrist, l1, palm_rms = solve_palm(hand, fits)
    links: dict[str, tuple[float, float, float, float]] = {}
    for f in FINGERS:
        proximal, middle, distal = (float(v) for v in fits[f].lengths)
        links[f] = (l1[f], proximal, middle, distal)
    for f, ls in links.items():
        if min(ls) <= 0.003:
            raise CalibInputError("fit_failed", f"{f}: fitted link lengths {np.round(np.array(ls) * 1000, 1)} mm "
                                                "are not plausible; repeat the motion bending the finger fully")
    base = make_profile(name, links)
    ref_r = np.array([base.radii[f][1:] for f in FINGERS])
    meas_r = np.array([fits[f].radii for f in FINGERS])
    girth = float(np.clip(np.median(meas_r / ref_r), 0.6, 1.6))
    profile = make_profile(name, links, girth, description="calibrated by hand_calib from a calibration motion")
    for f in FINGERS:
        r = list(profile.radii[f])
        r[1:] = [float(v) for v in meas_r[FINGERS.index(f)]]
        profile.radii[f] = tuple(r)
    q_open = fit_thumb_pose(hand, profile, wrist, open_pose(hand, wrist))
    surface_pts = hand.open_points
    phantom = np.concatenate([fits[f].phantom for f in FINGERS])
    if config.carve_surface and len(phantom):
        gone = np.isin(index_keys(lattice_indices(surface_pts, leaf_size)),
                       index_keys(lattice_indices(phantom, leaf_size)))
        surface_pts = surface_pts[~gone]
    labels = assign_links(surface_pts, hand, fits, profile, q_open, wrist)
    profile.surface = build_surface(surface_pts, labels, profile, q_open, wrist, leaf_size)
    t3 = time.perf_counter()
    mv = tracker.moving_frames()
    overlaps = np.concatenate([fits[f].overlap for f in FINGERS])
    profile.fit = {
        "method": "per-finger least squares on signed distance fields (Eq. 3.1 overlap reported)",
        "model": model_for(hand, config), "hull_bulge": hand.bulge,
        "frames": len(frames), "open_hold_frames": tracker.hold_frames, "leaf_size": float(leaf_size),
        "overlap_mean": float(overlaps.mean()), "overlap_min": float(overlaps.min()),
        "palm_rms_mm": palm_rms * 1000.0, "girth_factor": girth,
        "surface_voxels": int(len(surface_pts)),
        "phantom_voxels_removed": int(len(hand.open_points) - len(surface_pts)),
        "fingers": {f: {"overlap_mean": float(fits[f].overlap.mean()), "overlap_min": float(fits[f].overlap.min()),
                        "overlap_start": float(fits[f].overlap_init.mean()), "rms_mm": fits[f].rms_mm,
                        "frames_used": len(fits[f].frames), "moving_frames": len(mv[f]), "nfev": fits[f].nfev,
                        "dip_ratio": fits[f].dip_ratio} for f in FINGERS},
        "thumb": "lengths from anthropometric fractions of the index metacarpal; open pose fitted to the hull",
        "seconds": t3 - t0,
    }
    stamp = {} if not stamps_ns else {"first_stamp_ns": int(stamps_ns[0]), "last_stamp_ns": int(stamps_ns[-1])}
    profile.provenance = {"software": "hand_calib", "software_version": software_version(), "source": source,
                          "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"), **stamp}
    return CalibrationResult(profile, fits, tracker, hand, wrist, q_open,
                             {"phases_s": t1 - t0, "fit_s": t2 - t1, "surface_s": t3 - t2, "total_s": t3 - t0})
