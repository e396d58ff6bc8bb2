"""Write simulated captures as rosbag2 bags (MCAP + zstd) holding every input and ground-truth topic of the contract.

Per bag: ``/tf_static`` (world -> cam{i}_optical) and ``/hand/cam{i}/pose`` (latched), ``/hand/ground_truth/profile``
(latched YAML), and per frame, all with the same header stamp: ``/hand/cam{i}/image_raw`` (mono8 silhouette or
gray, or rgb8), ``/hand/cam{i}/camera_info``, ``/hand/ground_truth/joint_states`` (all 29 joints, positions and
velocities) and ``/hand/ground_truth/wrist_pose`` (PoseStamped of ``hand_wrist`` in ``world``).

Stamps come from the motion's times added to a fixed ``start_ns`` (never the wall clock), per-frame random streams
are seeded from ``(seed, frame)``, and rosbags writes no creation time, so a bag regenerated with the same
arguments and the same pinned library versions is bit-identical (``tests/hand_sim`` checks it by hashing);
:meth:`hand_msgs_py.bagio.BagWriter.write` serializes with rosbags, whose CDR padding bytes are zero (rclpy's are
uninitialized memory).
"""

from __future__ import annotations

import heapq
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from std_msgs.msg import String

from hand_msgs_py import contract
from hand_msgs_py.bagio import BagWriter
from hand_msgs_py.camera import Rig
from hand_msgs_py.convert import (
    intrinsics_to_camera_info,
    matrix_to_pose_stamped,
    matrix_to_transform_stamped,
    numpy_to_image,
    vector_to_joint_state,
)
from hand_msgs_py.profile import HandProfile, profile_to_yaml
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_msgs_py.transforms import pose6_to_matrix

from .errors import SimBagError
from .motions import Motion
from .primitives import hand_primitives
from .render import SilhouetteNoise, SilhouetteRenderer
from .rig import perturb_rig

START_NS = 1_767_225_600_000_000_000
"""Stamp of the first frame of every simulated bag (2026-01-01T00:00:00Z), fixed for reproducibility."""
IMAGE_MODES = ("silhouette", "gray", "color")


@dataclass(frozen=True)
class SimOptions:
    """Everything besides profile, rig and motion that shapes a simulated bag (validated once)."""

    images: str = "silhouette"
    noise: SilhouetteNoise = field(default_factory=SilhouetteNoise)
    drop_camera: int | None = None
    drop_prob: float = 1.0
    late_camera: int | None = None
    late_s: float = 0.05
    perturb: tuple[float, float, float] | None = None
    background_frames: int = 0
    seed: int = 0
    start_ns: int = START_NS
    storage: str = "mcap"

    def validate(self, n_cameras: int) -> None:
        """Raise :class:`SimBagError` naming the first bad option."""
        if self.images not in IMAGE_MODES:
            raise SimBagError(f"images must be one of {IMAGE_MODES}, got {self.images!r}")
        for nm, cam in (("drop_camera", self.drop_camera), ("late_camera", self.late_camera)):
            if cam is not None and not (0 <= int(cam) < n_cameras):
                raise SimBagError(f"{nm}={cam} is not a camera of this {n_cameras}-camera rig")
        if not 0.0 <= self.drop_prob <= 1.0:
            raise SimBagError(f"drop_prob must be in [0, 1], got {self.drop_prob}")
        if not (math.isfinite(self.late_s) and 0.0 < self.late_s <= 10.0):
            raise SimBagError(f"late_s must be in (0, 10] s, got {self.late_s}")
        if self.perturb is not None and (len(self.perturb) != 3 or any(not (v >= 0) for v in self.perturb)):
            raise SimBagError(f"perturb must be (trans_sigma m, rot_sigma rad, focal_sigma) >= 0, got {self.perturb}")
        if self.background_frames < 0 or (self.background_frames and self.images == "silhouette"):
            raise SimBagError("background_frames (hand-free leading frames) need images='gray' or 'color' "
                              f"and must be >= 0, got {self.background_frames} with images={self.images!r}")
        if int(self.start_ns) < 0:
            raise SimBagError(f"start_ns must be >= 0, got {self.start_ns}")


@dataclass
class BagSummary:
    """What was written: frame count, duration, per-topic message counts and silhouette pixel statistics."""

    path: Path
    frames: int
    duration_s: float
    counts: dict[str, int]
    mean_silhouette_px: list[float]
    bytes: int

    def as_dict(self) -> dict[str, Any]:
        """Plain dict for printing or JSON."""
        return {"path": str(self.path), "frames": self.frames, "duration_s": round(self.duration_s, 6),
                "counts": self.counts, "mean_silhouette_px": [round(v, 1) for v in self.mean_silhouette_px],
                "bytes": self.bytes}


def _velocities(motion: Motion) -> np.ndarray:
    if len(motion) < 2:
        return np.zeros_like(motion.q)
    return np.gradient(motion.q, motion.t, axis=0)


def iter_frames(profile: HandProfile, rig: Rig, motion: Motion, opts: SimOptions,
                renderer: SilhouetteRenderer | None = None) -> Iterator[tuple[int, list[np.ndarray], list[np.ndarray]]]:
    """Yield (frame index, images, silhouettes) for every motion sample, rendered with the options' rig/noise."""
    if renderer is None:
        render_rig = rig if opts.perturb is None else perturb_rig(
            rig, np.random.default_rng([opts.seed, 0x5EED]), *opts.perturb)
        renderer = SilhouetteRenderer(render_rig, background_seed=opts.seed)
    wrist_T = pose6_to_matrix(motion.wrist)
    for k in range(len(motion)):
        rng = np.random.default_rng([opts.seed, k])
        prims = hand_primitives(profile, motion.q[k], wrist_T[k])
        masks = renderer.render(prims, opts.noise if opts.noise.active else None, rng)
        if opts.images == "silhouette":
            yield k, masks, masks
        else:
            yield k, renderer.render_images(prims, opts.images, rng, masks), masks


def write_sim_bag(path: str | os.PathLike[str], profile: HandProfile, rig: Rig, motion: Motion, *,
                  images: str = "silhouette", noise: SilhouetteNoise | None = None, drop_camera: int | None = None,
                  drop_prob: float = 1.0, late_camera: int | None = None, late_s: float = 0.05,
                  perturb: tuple[float, float, float] | None = None, background_frames: int = 0, seed: int = 0,
                  start_ns: int = START_NS, storage: str = "mcap", overwrite: bool = False,
                  namespace: str = contract.NAMESPACE,
                  progress: Callable[[int], None] | None = None) -> BagSummary:
    """Render ``motion`` for ``profile`` through ``rig`` and write a bag at ``path`` (a rosbag2 directory).

    ``drop_camera``: that camera's image and camera_info are left out of a frame with probability ``drop_prob``
    (1 = the camera never delivers); ``late_camera``: its messages keep the capture stamp but are logged
    ``late_s`` later; ``perturb`` = (trans m, rot rad, focal rel.) sigmas: images come from a perturbed rig while
    the bag carries the true calibration; ``background_frames``: hand-free frames (gray/color only) before the
    motion, for background models (no ground truth for them).  ``progress(n)`` is called after each frame.
    """
    opts = SimOptions(images, noise or SilhouetteNoise(), drop_camera, drop_prob, late_camera, late_s, perturb,
                      int(background_frames), int(seed), int(start_ns), storage)
    opts.validate(len(rig))
    motion.check_limits(profile.joint_limits)
    target = Path(path)
    if target.exists() and not overwrite:
        raise SimBagError(f"{target} already exists; pass overwrite=True (--force) to replace it")
    n_cam = len(rig)
    dt_s = float(motion.t[1] - motion.t[0]) if len(motion) > 1 else 1.0 / 30.0
    first = int(opts.start_ns)
    lead = opts.background_frames * dt_s
    stamps = [first + int(round(1e9 * (lead + float(t) - float(motion.t[0])))) for t in motion.t]
    drop_rng = np.random.default_rng([opts.seed, 0xD0])
    vel = _velocities(motion)
    wrist_T = pose6_to_matrix(motion.wrist)
    enc = "rgb8" if images == "color" else "mono8"
    sil_px = np.zeros(n_cam)
    counts: dict[str, int] = {}
    queue: list[tuple[int, int, str, Any]] = []
    seq = 0

    with BagWriter(target, storage=storage, compression="zstd", overwrite=overwrite) as bag:
        def put(topic: str, msg: Any, t_log: int, latched: bool = False) -> None:
            bag.write(topic, msg, t_log, latched=latched)
            counts[topic] = counts.get(topic, 0) + 1

        def flush(until: int | None) -> None:
            while queue and (until is None or queue[0][0] <= until):
                t_log, _, topic, msg = heapq.heappop(queue)
                put(topic, msg, t_log)

        bag.write_tf_static([(contract.WORLD_FRAME, contract.optical_frame(i), cam.T_world_cam, first)
                             for i, cam in enumerate(rig.cameras)], first)
        counts[contract.TF_STATIC_TOPIC] = 1
        for i, cam in enumerate(rig.cameras):
            put(contract.camera_pose_topic(i, namespace),
                matrix_to_transform_stamped(cam.T_world_cam, contract.WORLD_FRAME, contract.optical_frame(i), first),
                first, latched=True)
        put(contract.GT_PROFILE_TOPIC.replace(contract.NAMESPACE, namespace, 1),
            String(data=profile_to_yaml(profile)), first, latched=True)

        def publish_images(frame_imgs: list[np.ndarray], stamp: int) -> None:
            nonlocal seq
            for i, cam in enumerate(rig.cameras):
                if opts.drop_camera == i and (opts.drop_prob >= 1.0 or drop_rng.random() < opts.drop_prob):
                    continue
                t_log = stamp + (int(round(opts.late_s * 1e9)) if opts.late_camera == i else 0)
                frame_id = contract.optical_frame(i)
                for topic, msg in ((contract.image_topic(i, namespace), numpy_to_image(frame_imgs[i], enc, stamp,
                                                                                      frame_id)),
                                   (contract.camera_info_topic(i, namespace),
                                    intrinsics_to_camera_info(cam.intrinsics, frame_id, stamp))):
                    heapq.heappush(queue, (t_log, seq, topic, msg))
                    seq += 1

        if opts.background_frames:
            bg_renderer = SilhouetteRenderer(rig, background_seed=opts.seed)
            for b in range(opts.background_frames):
                rng = np.random.default_rng([opts.seed, 0xB6, b])
                blank = [np.zeros((c.intrinsics.height, c.intrinsics.width), np.uint8) for c in rig.cameras]
                stamp = first + int(round(1e9 * b * dt_s))
                flush(stamp)
                publish_images(bg_renderer.render_images(hand_primitives(profile, motion.q[0], wrist_T[0]),
                                                         opts.images, rng, blank), stamp)
        for k, imgs, masks in iter_frames(profile, rig, motion, opts):
            stamp = stamps[k]
            flush(stamp)
            publish_images(imgs, stamp)
            sil_px += [float(np.count_nonzero(m)) for m in masks]
            gt_js = contract.GT_JOINT_STATES_TOPIC.replace(contract.NAMESPACE, namespace, 1)
            gt_wp = contract.GT_WRIST_POSE_TOPIC.replace(contract.NAMESPACE, namespace, 1)
            heapq.heappush(queue, (stamp, seq, gt_js, vector_to_joint_state(JOINT_NAMES, motion.q[k], vel[k], stamp)))
            heapq.heappush(queue, (stamp, seq + 1, gt_wp,
                                   matrix_to_pose_stamped(wrist_T[k], contract.WORLD_FRAME, stamp)))
            seq += 2
            flush(stamp)
            if progress is not None:
                progress(k + 1)
        flush(None)
    size = sum(p.stat().st_size for p in target.iterdir() if p.is_file())
    return BagSummary(target, len(motion), motion.duration, dict(sorted(counts.items())),
                      (sil_px / max(len(motion), 1)).tolist(), size)
