"""Benchmark of hand_msgs_py's batched forward kinematics: ``python -m hand_lab.bench.msgs``.

Prints poses/s for the tracker's batch size (sigma points of the default 66-state filter) and larger batches, on one
core, and a JSON object with ``fk_poses_per_s`` (at the tracker's batch) as the last line.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import N_JOINTS, default_joint_limits, limits_arrays


def measure(kin: HandKinematics, batch: int, seconds: float, rng: np.random.Generator) -> float:
    """Full-hand FK poses per second for ``batch`` poses per call (random poses within the joint limits)."""
    lo, hi = limits_arrays(default_joint_limits())
    q = rng.uniform(lo, hi, (batch, N_JOINTS))
    wrist = np.column_stack([rng.uniform(-0.05, 0.05, (batch, 3)), rng.uniform(-np.pi, np.pi, (batch, 3))])
    kin.fk(q, wrist)
    calls, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        kin.fk(q, wrist)
        calls += 1
    return calls * batch / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the table and the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m hand_lab.bench.msgs", description=__doc__)
    ap.add_argument("--seconds", type=float, default=1.0, help="measuring time per batch size")
    args = ap.parse_args(argv)
    kin = HandKinematics(builtin_profile("user1"))
    rng = np.random.default_rng(0)
    tracker_batch = 2 * 66 + 1
    rows = [(b, measure(kin, b, args.seconds, rng)) for b in (1, tracker_batch, 1000)]
    print(f"{'batch':>8} {'poses/s':>12} {'us/call':>10}")
    for b, rate in rows:
        print(f"{b:>8d} {rate:>12.0f} {1e6 * b / rate:>10.1f}")
    target = 20000.0
    fk_rate = dict(rows)[tracker_batch]
    print(f"target >= {target:.0f} poses/s at batch {tracker_batch}: {'met' if fk_rate >= target else 'MISSED'}")
    print(json.dumps({"fk_poses_per_s": round(fk_rate, 1), "batch": tracker_batch}))


if __name__ == "__main__":
    main()
