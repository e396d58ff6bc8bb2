"""The committed sample bags (bags/): what each one holds and how it is regenerated bit-identically."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hand_msgs_py.profile import builtin_profile

from .bag import BagSummary, write_sim_bag
from .motions import Motion, calibration_motion, motion_a, motion_b, motion_c, random_motion
from .render import SilhouetteNoise
from .rig import default_rig

LONG_FACTOR = 5.0
"""``make-bags --long`` stretches every sample motion by this factor (same motions, slower and longer)."""


@dataclass(frozen=True)
class SampleBag:
    """One sample bag: name (directory under bags/), profile, motion builder, rig size, fps and seed."""

    name: str
    profile: str
    motion: str
    build: Callable[[float, float], Motion]
    n_cameras: int = 8
    fps: float = 30.0
    seed: int = 0
    noise: str = "none"
    description: str = ""

    def make_motion(self, long: bool = False) -> Motion:
        """The bag's motion; ``long`` gives the stretched variant."""
        return self.build(self.fps, LONG_FACTOR if long else 1.0)


def _calib(fps: float, k: float) -> Motion:
    return calibration_motion(fps, hold=1.0 * k, per_finger=2.0 * k)


SAMPLE_BAGS: tuple[SampleBag, ...] = (
    SampleBag("user1_calib", "user1", "calibration", _calib, seed=1,
              description="open spread hand 1 s, then index, middle, ring, pinky, thumb bend and return, 2 s each"),
    SampleBag("user1_motion_a", "user1", "motion_a", lambda f, k: motion_a(f, 5.0 * k), seed=2,
              description="wrist roll/pitch/yaw +-25 deg while the four fingers close together and reopen"),
    SampleBag("user1_motion_b", "user1", "motion_b", lambda f, k: motion_b(f, 5.0 * k), seed=3,
              description="index+middle close and reopen, then ring+pinky, wrist rotating +-15 deg"),
    SampleBag("user1_motion_c", "user1", "motion_c", lambda f, k: motion_c(f, 8.0 * k), seed=4,
              description="pinky, ring, middle, index close one at a time, reopen index first, wrist rotating"),
    SampleBag("user1_random_noisy", "user1", "random", lambda f, k: random_motion(7, f, 5.0 * k), seed=7,
              noise="mild", description="random joint keyframes + wrist translation/rotation, mild silhouette noise"),
    SampleBag("user1_motion_a_4cam", "user1", "motion_a", lambda f, k: motion_a(f, 5.0 * k), n_cameras=4, seed=8,
              description="motion A seen by the 4-camera rig"),
    SampleBag("child_calib", "child", "calibration", _calib, seed=5,
              description="the calibration motion for the 9-year-old hand"),
    SampleBag("child_motion_a", "child", "motion_a", lambda f, k: motion_a(f, 5.0 * k), seed=6,
              description="motion A for the 9-year-old hand"),
)


def sample_bag(name: str) -> SampleBag:
    """The sample bag called ``name``."""
    for s in SAMPLE_BAGS:
        if s.name == name:
            return s
    raise KeyError(f"no sample bag {name!r}; samples: {[s.name for s in SAMPLE_BAGS]}")


def make_sample(sample: SampleBag, out_dir: str | Path, long: bool = False, overwrite: bool = True,
                progress: Callable[[int], None] | None = None) -> BagSummary:
    """Write one sample bag into ``out_dir`` (``<name>_long`` for the long variant)."""
    name = f"{sample.name}_long" if long else sample.name
    return write_sim_bag(Path(out_dir) / name, builtin_profile(sample.profile), default_rig(sample.n_cameras),
                         sample.make_motion(long), noise=SilhouetteNoise.preset(sample.noise), seed=sample.seed,
                         overwrite=overwrite, progress=progress)
