"""``python -m hand_lab.bench.sim``: hand_sim's rendering, voxelization and bag-writing speed; JSON on the last line.

The main figure, ``render_ms_per_frame_8cam``, is the median wall time to compute the primitives of one pose and
render clean 640x480 silhouettes for all 8 cameras of the default rig (target <= 20 ms), over the frames of
motion A, on one core.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.transforms import pose6_to_matrix
from hand_sim.bag import write_sim_bag
from hand_sim.motions import motion_a
from hand_sim.primitives import hand_primitives, voxelize
from hand_sim.render import SilhouetteNoise, SilhouetteRenderer
from hand_sim.rig import default_rig


def _median_ms(fn: Callable[[int], object], n: int) -> float:
    """Median wall time of ``fn(i)`` over ``i < n``, in ms."""
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print a table and the JSON summary line."""
    ap = argparse.ArgumentParser(prog="python -m hand_lab.bench.sim", description=__doc__)
    ap.add_argument("--frames", type=int, default=60, help="frames per measurement")
    args = ap.parse_args(argv)
    profile = builtin_profile("user1")
    motion = motion_a(30.0, 4.0)
    wrist = pose6_to_matrix(motion.wrist)
    n = max(5, min(args.frames, len(motion)))
    rig8, rig4 = default_rig(8), default_rig(4)
    r8, r4 = SilhouetteRenderer(rig8), SilhouetteRenderer(rig4)
    prims = [hand_primitives(profile, motion.q[k], wrist[k]) for k in range(n)]
    for warm in range(3):
        r8.render(prims[warm])
    noise = SilhouetteNoise.preset("mild")
    rng = np.random.default_rng(0)
    res = {
        "primitives_ms": _median_ms(lambda i: hand_primitives(profile, motion.q[i], wrist[i]), n),
        "render_ms_per_frame_8cam": _median_ms(lambda i: r8.render(hand_primitives(profile, motion.q[i], wrist[i])),
                                               n),
        "render_only_ms_8cam": _median_ms(lambda i: r8.render(prims[i]), n),
        "render_ms_per_frame_4cam": _median_ms(lambda i: r4.render(prims[i]), n),
        "render_noisy_ms_8cam": _median_ms(lambda i: r8.render(prims[i], noise, rng), n),
        "render_color_ms_8cam": _median_ms(lambda i: r8.render_images(prims[i], "color", rng), max(5, n // 4)),
        "voxelize_ms_2mm": _median_ms(lambda i: voxelize(profile, motion.q[i], wrist[i], 0.002), max(5, n // 4)),
    }
    with tempfile.TemporaryDirectory() as tmp:
        short = motion_a(30.0, (n - 1) / 30.0)
        t0 = time.perf_counter()
        summary = write_sim_bag(Path(tmp) / "bench", profile, rig8, short)
        res["bag_write_ms_per_frame_8cam"] = 1000.0 * (time.perf_counter() - t0) / len(short)
        res["bag_kb_per_frame_8cam"] = summary.bytes / 1024.0 / len(short)
    print(f"{'measurement':32s} {'value':>10s}")
    for k, v in res.items():
        unit = "KB" if k.endswith("_kb_per_frame_8cam") else "ms"
        print(f"{k:32s} {v:10.2f} {unit}")
    print(f"target render_ms_per_frame_8cam <= 20 ms: {'met' if res['render_ms_per_frame_8cam'] <= 20 else 'MISSED'}"
          f" ({n} frames of motion A, median, single process)")
    print(json.dumps({k: round(v, 3) for k, v in res.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
