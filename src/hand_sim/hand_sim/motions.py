"""Hand motions for the simulator: built-in scripted motions, a smooth random motion and CSV import/export.

A :class:`Motion` holds sample times ``t`` (T,) in seconds from the start, full joint vectors ``q`` (T, 29) in the
order of :data:`hand_msgs_py.skeleton.JOINT_NAMES` (DIPs already coupled, 2/3 of the PIP), and wrist poses
``wrist`` (T, 6) = [x y z roll pitch yaw] of the ``hand_wrist`` frame in ``world`` (metres, radians).  Every
generator is smooth (cosine ramps between keyframes), stays inside the joint limits, and is deterministic (the
random motion for a given seed).  ``phases`` labels time intervals (for example the calibration's per-finger
bends) so consumers can segment a motion without guessing.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.atomic import atomic_write_text
from hand_msgs_py.skeleton import (
    DIGITS,
    FINGERS,
    GLOBAL_NAMES,
    JOINT_INDEX,
    JOINT_NAMES,
    N_JOINTS,
    THUMB,
    apply_dip_coupling,
    default_joint_limits,
    limits_arrays,
)

from .errors import MotionCsvError, MotionError
from .rig import DEFAULT_WRIST_XYZ

F64 = NDArray[np.float64]
_DEG = math.pi / 180.0
TIME_COLUMN = "time"
LIMIT_TOL = 1e-9

OPEN_SPREAD: dict[str, float] = {"index_mcp_abd": 8.0 * _DEG, "middle_mcp_abd": 2.0 * _DEG,
                                 "ring_mcp_abd": -4.0 * _DEG, "pinky_mcp_abd": -10.0 * _DEG,
                                 "thumb_cmc_abd": 10.0 * _DEG}
"""The open calibration hand: palm flat, fingers fully extended and slightly spread so they separate in images."""


@dataclass
class Motion:
    """A sampled hand motion: times (T,), joint vectors (T, 29) and wrist poses (T, 6) in ``world``."""

    t: F64
    q: F64
    wrist: F64
    name: str = "motion"
    phases: list[tuple[str, float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).ravel()
        self.q = np.asarray(self.q, dtype=float)
        self.wrist = np.asarray(self.wrist, dtype=float)
        n = len(self.t)
        if n == 0:
            raise MotionError(f"motion {self.name!r} has no samples")
        if self.q.shape != (n, N_JOINTS):
            raise MotionError(f"motion {self.name!r}: q must be ({n}, {N_JOINTS}), got {self.q.shape}")
        if self.wrist.shape != (n, 6):
            raise MotionError(f"motion {self.name!r}: wrist must be ({n}, 6) [x y z roll pitch yaw], "
                              f"got {self.wrist.shape}")
        for nm, arr in (("t", self.t), ("q", self.q), ("wrist", self.wrist)):
            if not np.all(np.isfinite(arr)):
                raise MotionError(f"motion {self.name!r}: {nm} has non-finite values")
        if n > 1 and np.any(np.diff(self.t) <= 0):
            i = int(np.flatnonzero(np.diff(self.t) <= 0)[0])
            raise MotionError(f"motion {self.name!r}: time must increase strictly; sample {i + 1} "
                              f"(t={self.t[i + 1]}) does not come after t={self.t[i]}")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Last minus first sample time (s)."""
        return float(self.t[-1] - self.t[0])

    def check_limits(self, limits: Mapping[str, tuple[float, float]] | None = None) -> None:
        """:class:`MotionError` naming the first joint and time outside ``limits`` (default: anatomical)."""
        lo, hi = limits_arrays(limits or default_joint_limits())
        bad = (self.q < lo - LIMIT_TOL) | (self.q > hi + LIMIT_TOL)
        if np.any(bad):
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise MotionError(f"motion {self.name!r}: {JOINT_NAMES[j]} = {self.q[i, j]:.4f} rad at t={self.t[i]:.3f}s "
                              f"is outside its limits [{lo[j]:.4f}, {hi[j]:.4f}]")

    def resample(self, fps: float) -> Motion:
        """Linearly interpolated copy at ``fps`` samples per second over the same time span."""
        if not (math.isfinite(fps) and 0.1 <= fps <= 1000.0):
            raise MotionError(f"fps must be in [0.1, 1000], got {fps}")
        n = int(math.floor(self.duration * fps + 1e-9)) + 1
        t = self.t[0] + np.arange(n) / fps
        q = np.stack([np.interp(t, self.t, self.q[:, j]) for j in range(N_JOINTS)], axis=1)
        w = np.stack([np.interp(t, self.t, self.wrist[:, j]) for j in range(6)], axis=1)
        return Motion(t, q, w, self.name, list(self.phases))

    def segment(self, label: str) -> tuple[float, float]:
        """(start, end) time of the phase called ``label``."""
        for nm, a, b in self.phases:
            if nm == label:
                return a, b
        raise MotionError(f"motion {self.name!r} has no phase {label!r}; phases: {[p[0] for p in self.phases]}")


def _times(fps: float, duration: float) -> F64:
    if not (math.isfinite(fps) and 1.0 <= fps <= 1000.0):
        raise MotionError(f"fps must be in [1, 1000], got {fps}")
    if not (math.isfinite(duration) and 0.0 < duration <= 3600.0):
        raise MotionError(f"duration must be in (0, 3600] s, got {duration}")
    return np.arange(int(math.floor(duration * fps + 1e-9)) + 1) / fps


def ramp(t: F64, t0: float, t1: float) -> F64:
    """Cosine ramp 0 -> 1 between t0 and t1 (zero slope at both ends)."""
    u = np.clip((t - t0) / max(t1 - t0, 1e-12), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * u)


def bump(t: F64, t0: float, t1: float) -> F64:
    """Smooth 0 -> 1 -> 0 over [t0, t1] (a raised cosine)."""
    u = np.clip((t - t0) / max(t1 - t0, 1e-12), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * u)


def _base(n: int, spread: bool) -> F64:
    q = np.zeros((n, N_JOINTS))
    if spread:
        for k, v in OPEN_SPREAD.items():
            q[:, JOINT_INDEX[k]] = v
    return q


def _default_wrist(n: int) -> F64:
    w = np.zeros((n, 6))
    w[:, :3] = DEFAULT_WRIST_XYZ
    return w


def finger_flex_joints(digit: str) -> tuple[str, ...]:
    """The flexion joints that close ``digit`` toward the palm (the DIP follows its PIP by coupling)."""
    if digit == THUMB:
        return ("thumb_cmc_flex", "thumb_mcp_flex", "thumb_ip")
    if digit not in FINGERS:
        raise MotionError(f"unknown digit {digit!r}; expected one of {DIGITS}")
    return (f"{digit}_mcp_flex", f"{digit}_pip")


def _close(q: F64, digit: str, amount: F64, limits: Mapping[str, tuple[float, float]], frac: float) -> None:
    """Add a closing of ``digit`` by ``amount`` (0..1) x ``frac`` of each flexion joint's upper limit (in place)."""
    for j in finger_flex_joints(digit):
        target = frac * limits[j][1]
        q[:, JOINT_INDEX[j]] = q[:, JOINT_INDEX[j]] * (1.0 - amount) + target * amount


def _finish(t: F64, q: F64, wrist: F64, name: str, limits: Mapping[str, tuple[float, float]],
            phases: list[tuple[str, float, float]] | None = None, dip_ratio: float | None = 2.0 / 3.0) -> Motion:
    q = apply_dip_coupling(q, dip_ratio)
    lo, hi = limits_arrays(limits)
    q = np.clip(q, lo, hi)
    m = Motion(t, q, wrist, name, phases or [])
    m.check_limits(limits)
    return m


def calibration_motion(fps: float = 30.0, hold: float = 1.0, per_finger: float = 2.0, range_frac: float = 0.9,
                       limits: Mapping[str, tuple[float, float]] | None = None) -> Motion:
    """Open spread hand held ``hold`` s, then index, middle, ring, pinky, thumb each bend toward the palm and back.

    Each finger's MCP, PIP (and coupled DIP) flex together from the open pose to ``range_frac`` of their upper
    limits and back within ``per_finger`` s (thesis Sec. 3.4.3: joints move simultaneously through their range).
    The wrist stays at the default placement.  Phases: ``open``, then one per digit.
    """
    if not 0.0 < range_frac <= 1.0:
        raise MotionError(f"range_frac must be in (0, 1], got {range_frac}")
    if hold < 0 or per_finger <= 0:
        raise MotionError(f"hold must be >= 0 and per_finger > 0, got {hold}, {per_finger}")
    limits = dict(limits or default_joint_limits())
    t = _times(fps, hold + per_finger * len(DIGITS))
    q = _base(len(t), spread=True)
    phases = [("open", 0.0, hold)]
    for k, d in enumerate(DIGITS):
        t0 = hold + k * per_finger
        _close(q, d, bump(t, t0, t0 + per_finger), limits, range_frac)
        phases.append((d, t0, t0 + per_finger))
    return _finish(t, q, _default_wrist(len(t)), "calibration", limits, phases)


def _wrist_wave(t: F64, duration: float, amp_deg: Sequence[float], cycles: Sequence[float]) -> F64:
    """Wrist at the default place with roll/pitch/yaw sine waves that start and end at zero."""
    w = _default_wrist(len(t))
    for k in range(3):
        w[:, 3 + k] = amp_deg[k] * _DEG * np.sin(2.0 * np.pi * cycles[k] * t / duration)
    return w


def motion_a(fps: float = 30.0, duration: float = 5.0, amp_deg: float = 25.0,
             limits: Mapping[str, tuple[float, float]] | None = None) -> Motion:
    """Motion A: wrist rolling, pitching and yawing (+-``amp_deg``) while the four fingers close together and reopen."""
    limits = dict(limits or default_joint_limits())
    t = _times(fps, duration)
    q = _base(len(t), spread=False)
    s = bump(t, 0.1 * duration, 0.9 * duration)
    for f in FINGERS:
        _close(q, f, s, limits, 0.85)
    w = _wrist_wave(t, duration, (amp_deg, 0.8 * amp_deg, amp_deg), (1.0, 2.0, 1.0))
    return _finish(t, q, w, "motion_a", limits, [("close", 0.1 * duration, 0.5 * duration),
                                                  ("open", 0.5 * duration, 0.9 * duration)])


def motion_b(fps: float = 30.0, duration: float = 5.0, amp_deg: float = 15.0,
             limits: Mapping[str, tuple[float, float]] | None = None) -> Motion:
    """Motion B: fingers closing two at a time (index+middle, then ring+pinky), with a slower wrist rotation."""
    limits = dict(limits or default_joint_limits())
    t = _times(fps, duration)
    q = _base(len(t), spread=False)
    half = duration / 2.0
    pairs = (("index", "middle"), ("ring", "pinky"))
    phases = []
    for k, pair in enumerate(pairs):
        t0, t1 = k * half + 0.05 * duration, (k + 1) * half - 0.05 * duration
        for f in pair:
            _close(q, f, bump(t, t0, t1), limits, 0.85)
        phases.append(("+".join(pair), t0, t1))
    w = _wrist_wave(t, duration, (amp_deg, amp_deg, 0.6 * amp_deg), (1.0, 1.0, 2.0))
    return _finish(t, q, w, "motion_b", limits, phases)


def motion_c(fps: float = 30.0, duration: float = 8.0, amp_deg: float = 15.0,
             limits: Mapping[str, tuple[float, float]] | None = None) -> Motion:
    """Motion C: fingers close one at a time, pinky to index, then reopen in reverse (index first), wrist rotating."""
    limits = dict(limits or default_joint_limits())
    t = _times(fps, duration)
    q = _base(len(t), spread=False)
    order = ("pinky", "ring", "middle", "index")
    step = duration / (2 * len(order) + 1)
    phases = []
    for k, f in enumerate(order):
        c0 = (k + 0.5) * step
        o0 = (len(order) + 0.5 + (len(order) - 1 - k)) * step
        amount = ramp(t, c0, c0 + step) * (1.0 - ramp(t, o0, o0 + step))
        _close(q, f, amount, limits, 0.85)
        phases.append((f"close_{f}", c0, c0 + step))
    for k, f in enumerate(reversed(order)):
        o0 = (len(order) + 0.5 + k) * step
        phases.append((f"open_{f}", o0, o0 + step))
    w = _wrist_wave(t, duration, (0.8 * amp_deg, amp_deg, amp_deg), (1.0, 1.0, 1.0))
    return _finish(t, q, w, "motion_c", limits, phases)


def random_motion(seed: int = 0, fps: float = 30.0, duration: float = 5.0, key_interval: float = 1.0,
                  translation: float = 0.03, rot_deg: float = 25.0,
                  limits: Mapping[str, tuple[float, float]] | None = None) -> Motion:
    """Smooth random motion: cosine-interpolated random keyframes of every independent joint and the wrist.

    Joint keyframes are uniform in the inner 90 % of each flexion range and the inner 50 % of each abduction
    range (so neighbouring fingers rarely cross); the wrist moves within +-``translation`` m of the default place
    and +-``rot_deg`` in roll, pitch and yaw.  The first keyframe is the open hand at the default pose.
    """
    if not (math.isfinite(key_interval) and key_interval > 0):
        raise MotionError(f"key_interval must be > 0, got {key_interval}")
    limits = dict(limits or default_joint_limits())
    t = _times(fps, duration)
    rng = np.random.default_rng(seed)
    n_keys = int(math.ceil(duration / key_interval)) + 1
    tk = np.arange(n_keys) * key_interval
    lo, hi = limits_arrays(limits)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    frac = np.array([0.5 if "abd" in n else 0.9 for n in JOINT_NAMES])
    keys_q = rng.uniform(mid - frac * half, mid + frac * half, size=(n_keys, N_JOINTS))
    keys_q[0] = np.clip(0.0, lo, hi)
    keys_w = np.zeros((n_keys, 6))
    keys_w[:, :3] = rng.uniform(-translation, translation, size=(n_keys, 3))
    keys_w[:, 3:] = rng.uniform(-rot_deg, rot_deg, size=(n_keys, 3)) * _DEG
    keys_w[0] = 0.0
    keys_w[:, :3] += DEFAULT_WRIST_XYZ
    seg = np.minimum((t // key_interval).astype(int), n_keys - 2)
    u = ramp(t - tk[seg], 0.0, key_interval)[:, None]
    q = keys_q[seg] * (1 - u) + keys_q[seg + 1] * u
    w = keys_w[seg] * (1 - u) + keys_w[seg + 1] * u
    return _finish(t, q, w, f"random_{seed}", limits)


MOTIONS = ("calibration", "motion_a", "motion_b", "motion_c", "random")


def motion_by_name(name: str, fps: float = 30.0, duration: float | None = None, seed: int = 0,
                   limits: Mapping[str, tuple[float, float]] | None = None) -> Motion:
    """Build a built-in motion by name (``calibration``, ``motion_a``/``a``, ``b``, ``c``, ``random``)."""
    key = {"a": "motion_a", "b": "motion_b", "c": "motion_c", "calib": "calibration"}.get(name, name)
    if key == "calibration":
        if duration is None:
            return calibration_motion(fps, limits=limits)
        hold = min(1.0, duration / 6.0)
        per = max((duration - hold) / len(DIGITS), 0.2)
        return calibration_motion(fps, hold=hold, per_finger=per, limits=limits)
    kw = {} if duration is None else {"duration": duration}
    if key == "motion_a":
        return motion_a(fps, limits=limits, **kw)
    if key == "motion_b":
        return motion_b(fps, limits=limits, **kw)
    if key == "motion_c":
        return motion_c(fps, limits=limits, **kw)
    if key == "random":
        return random_motion(seed, fps, limits=limits, **kw)
    raise MotionError(f"unknown motion {name!r}; built-in motions: {', '.join(MOTIONS)} (or a CSV file path)")


def motion_to_csv(motion: Motion, path: str | os.PathLike[str] | None = None, overwrite: bool = False) -> str:
    """CSV text (and, with ``path``, an atomically written file): time, the 29 joints, wrist_x..wrist_yaw."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow([TIME_COLUMN, *JOINT_NAMES, *GLOBAL_NAMES])
    for i in range(len(motion)):
        wr.writerow([repr(float(motion.t[i]))] + [repr(float(v)) for v in motion.q[i]]
                    + [repr(float(v)) for v in motion.wrist[i]])
    text = buf.getvalue()
    if path is not None:
        atomic_write_text(path, text, overwrite=overwrite)
    return text


def motion_from_csv(path: str | os.PathLike[str], limits: Mapping[str, tuple[float, float]] | None = None,
                    dip_ratio: float | None = 2.0 / 3.0, name: str | None = None) -> Motion:
    """Read a motion CSV: a ``time`` column (s, strictly increasing), any joints of JOINT_NAMES, optional wrist_*.

    Missing joints are 0; missing wrist columns take the default placement (x -0.10, y -0.025, z 0, no rotation).
    DIPs without a column follow their PIP (``dip_ratio``).  Angles in radians, positions in metres.  Raises
    :class:`MotionCsvError` naming the file, line and column of an unknown column, a bad number, a time that does
    not increase, or a value outside the joint limits.
    """
    p = Path(path)
    if not p.is_file():
        raise MotionCsvError(f"motion CSV {p} does not exist")
    rows = list(csv.reader(p.read_text(encoding="utf-8").splitlines()))
    rows = [r for r in rows if r and not (len(r) == 1 and not r[0].strip()) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise MotionCsvError(f"{p}: empty file (expected a header row starting with '{TIME_COLUMN}')")
    header = [h.strip() for h in rows[0]]
    if TIME_COLUMN not in header:
        raise MotionCsvError(f"{p}: no '{TIME_COLUMN}' column in the header {header}")
    known = set(JOINT_NAMES) | set(GLOBAL_NAMES) | {TIME_COLUMN}
    unknown = [h for h in header if h not in known]
    if unknown:
        raise MotionCsvError(f"{p}: unknown column(s) {unknown}; allowed: {TIME_COLUMN}, joint names "
                             f"({', '.join(JOINT_NAMES)}) and {', '.join(GLOBAL_NAMES)}")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise MotionCsvError(f"{p}: duplicate column(s) {dup}")
    if len(rows) < 2:
        raise MotionCsvError(f"{p}: no data rows after the header")
    data = np.empty((len(rows) - 1, len(header)))
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise MotionCsvError(f"{p}: line {i} has {len(r)} values, the header has {len(header)}")
        for j, v in enumerate(r):
            try:
                data[i - 2, j] = float(v)
            except ValueError as exc:
                raise MotionCsvError(f"{p}: line {i}, column '{header[j]}': {v!r} is not a number") from exc
            if not math.isfinite(data[i - 2, j]):
                raise MotionCsvError(f"{p}: line {i}, column '{header[j]}': {v!r} is not finite")
    col = {h: data[:, j] for j, h in enumerate(header)}
    t = col[TIME_COLUMN]
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        raise MotionCsvError(f"{p}: time must increase strictly; line {k + 3} (time {t[k + 1]}) does not come after "
                             f"line {k + 2} (time {t[k]})")
    n = len(t)
    q = np.zeros((n, N_JOINTS))
    for h in JOINT_NAMES:
        if h in col:
            q[:, JOINT_INDEX[h]] = col[h]
    if dip_ratio is not None and not any(f"{f}_dip" in col for f in FINGERS):
        q = apply_dip_coupling(q, dip_ratio)
    w = _default_wrist(n)
    for k, h in enumerate(GLOBAL_NAMES):
        if h in col:
            w[:, k] = col[h]
    lo, hi = limits_arrays(limits or default_joint_limits())
    bad = (q < lo - LIMIT_TOL) | (q > hi + LIMIT_TOL)
    if np.any(bad):
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise MotionCsvError(f"{p}: line {i + 2}: {JOINT_NAMES[j]} = {q[i, j]:.4f} rad is outside its limits "
                             f"[{lo[j]:.4f}, {hi[j]:.4f}] (angles are in radians)")
    return Motion(t, q, w, name or p.stem)
