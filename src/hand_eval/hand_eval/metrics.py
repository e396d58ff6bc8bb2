"""ROS-free scoring of a replay against ground truth: numpy arrays in, plain numbers and arrays out.

* joint errors: per-joint mean absolute error over frames matched by capture stamp (thesis Fig. 4.11);
* wrist: translation error and roll/pitch/yaw error (R = Rz(yaw) Ry(pitch) Rx(roll), angles wrapped);
* silhouettes: thesis Eq. 3.4 AND = |S_est & S_in| / |S_in| and Eq. 3.5 XOR = |S_est ^ S_in| / |S_in|, which the
  thesis then halves ("normalized by dividing it by 2") so both lie in [0, 1] -- Table 3.4 reports AND and XOR/2;
* calibration: per-link absolute length error (thesis Table 3.2);
* latency: per-stage and end-to-end from per-stamp times, outputs linked to their inputs by stamp
  (:func:`stamp_chain`); drops: sets sent without an output; holds: the retargeter's reasons.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.transforms import matrix_to_rpy, wrap_angle

from .errors import MetricsError

F64 = NDArray[np.float64]


def match_stamps(est_stamps: ArrayLike, gt_stamps: ArrayLike, tol_ns: int = 1_000_000) -> tuple[NDArray[np.intp],
                                                                                               NDArray[np.intp]]:
    """Indices (i_est, i_gt) of estimates whose stamp is within ``tol_ns`` of a ground-truth stamp (nearest)."""
    e = np.asarray(est_stamps, dtype=np.int64)
    g = np.asarray(gt_stamps, dtype=np.int64)
    if len(e) == 0 or len(g) == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    order = np.argsort(g, kind="stable")
    gs = g[order]
    pos = np.clip(np.searchsorted(gs, e), 1, len(gs) - 1) if len(gs) > 1 else np.zeros(len(e), np.intp)
    left = np.maximum(pos - 1, 0)
    pick = np.where(np.abs(gs[left] - e) <= np.abs(gs[pos] - e), left, pos)
    ok = np.abs(gs[pick] - e) <= tol_ns
    return np.flatnonzero(ok), order[pick[ok]]


@dataclass
class JointErrors:
    """Per-joint MAE (rad) over matched frames, with the matched series for plotting."""

    names: list[str]
    mae: F64
    stamps: NDArray[np.int64]
    est: F64
    gt: F64

    @property
    def mean_mae(self) -> float:
        """Mean of the per-joint MAEs (rad)."""
        return float(np.mean(self.mae)) if len(self.mae) else float("nan")

    @property
    def max_mae(self) -> float:
        """Worst joint's MAE (rad)."""
        return float(np.max(self.mae)) if len(self.mae) else float("nan")


def joint_errors(est_stamps: ArrayLike, est_q: ArrayLike, gt_stamps: ArrayLike, gt_q: ArrayLike,
                 names: Sequence[str], tol_ns: int = 1_000_000) -> JointErrors:
    """MAE per joint of (N, J) estimates against (M, J) ground truth, both in the column order of ``names``."""
    eq = np.asarray(est_q, dtype=float)
    gq = np.asarray(gt_q, dtype=float)
    if eq.ndim != 2 or gq.ndim != 2 or eq.shape[1] != len(names) or gq.shape[1] != len(names):
        raise MetricsError(f"joint arrays must be (N, {len(names)}), got {eq.shape} and {gq.shape}")
    ie, ig = match_stamps(est_stamps, gt_stamps, tol_ns)
    if len(ie) == 0:
        raise MetricsError("no estimate shares a capture stamp with the ground truth: did the tracker publish "
                           "/hand/joint_states with the input images' stamps?")
    e, g = eq[ie], gq[ig]
    mae = np.mean(np.abs(wrap_angle(e - g)), axis=0)
    return JointErrors(list(names), mae, np.asarray(est_stamps, dtype=np.int64)[ie], e, g)


@dataclass
class WristErrors:
    """Wrist translation (m) and roll/pitch/yaw (rad) errors over matched frames."""

    stamps: NDArray[np.int64]
    trans_err: F64
    rpy_est: F64
    rpy_gt: F64

    @property
    def rpy_mae(self) -> F64:
        """Mean absolute roll, pitch, yaw error (rad)."""
        return np.mean(np.abs(wrap_angle(self.rpy_est - self.rpy_gt)), axis=0)


def wrist_errors(est_stamps: ArrayLike, est_T: ArrayLike, gt_stamps: ArrayLike, gt_T: ArrayLike,
                 tol_ns: int = 1_000_000) -> WristErrors:
    """Errors of (N, 4, 4) estimated wrist poses against (M, 4, 4) ground truth, matched by stamp."""
    et = np.asarray(est_T, dtype=float)
    gt = np.asarray(gt_T, dtype=float)
    if et.ndim != 3 or et.shape[1:] != (4, 4) or gt.ndim != 3 or gt.shape[1:] != (4, 4):
        raise MetricsError(f"wrist poses must be (N, 4, 4), got {et.shape} and {gt.shape}")
    ie, ig = match_stamps(est_stamps, gt_stamps, tol_ns)
    if len(ie) == 0:
        raise MetricsError("no wrist pose estimate shares a capture stamp with the ground truth")
    e, g = et[ie], gt[ig]
    return WristErrors(np.asarray(est_stamps, dtype=np.int64)[ie], np.linalg.norm(e[:, :3, 3] - g[:, :3, 3], axis=1),
                       matrix_to_rpy(e[:, :3, :3]), matrix_to_rpy(g[:, :3, :3]))


def silhouette_and_xor(est: ArrayLike, inp: ArrayLike) -> tuple[float, float]:
    """Thesis Eq. 3.4 / 3.5 for one view: (AND, XOR/2) as fractions of the input silhouette area.

    ``est`` and ``inp`` are same-shape masks (nonzero = hand).  An empty input silhouette has no defined ratio:
    (nan, nan).
    """
    e = np.asarray(est) > 0
    i = np.asarray(inp) > 0
    if e.shape != i.shape:
        raise MetricsError(f"silhouette shapes differ: estimate {e.shape}, input {i.shape}")
    area = int(np.count_nonzero(i))
    if area == 0:
        return float("nan"), float("nan")
    return float(np.count_nonzero(e & i)) / area, float(np.count_nonzero(e ^ i)) / (2.0 * area)


def link_errors(estimated: Mapping[str, float], truth: Mapping[str, float]) -> dict[str, float]:
    """Absolute length error (m) per link present in both (thesis Table 3.2)."""
    common = [k for k in truth if k in estimated]
    if not common:
        raise MetricsError("the calibrated and ground-truth profiles share no link")
    return {k: abs(float(estimated[k]) - float(truth[k])) for k in common}


def percentile_stats(values_s: ArrayLike) -> dict[str, float]:
    """median, p95, max and mean of a latency sample in milliseconds (nan when empty)."""
    v = np.asarray(values_s, dtype=float) * 1000.0
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"median": float("nan"), "p95": float("nan"), "max": float("nan"), "mean": float("nan"), "n": 0}
    return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v.max()),
            "mean": float(v.mean()), "n": int(len(v))}


def stage_latencies(t_sent: Mapping[int, float], stage_times: Mapping[str, Mapping[int, float]],
                    order: Sequence[str]) -> dict[str, dict[str, float]]:
    """Per-stage latency stats from wall times keyed by capture stamp.

    ``t_sent``: stamp -> when the input set went out; ``stage_times[name]``: stamp -> when that stage's output
    arrived, for stages in pipeline ``order``.  Stage k's latency is its time minus stage k-1's (the first stage
    minus ``t_sent``); ``end_to_end`` is the last stage minus ``t_sent``.  A stage whose output the observer took
    before its cause's (:func:`stamp_chain`) counts as 0 for that set, not as a negative time.
    """
    out: dict[str, dict[str, float]] = {}
    prev: Mapping[int, float] = t_sent
    for name in order:
        cur = stage_times.get(name, {})
        common = sorted(set(cur) & set(prev))
        out[name] = percentile_stats([max(0.0, cur[s] - prev[s]) for s in common])
        prev = cur
    last = stage_times.get(order[-1], {}) if order else {}
    common = sorted(set(last) & set(t_sent))
    out["end_to_end"] = percentile_stats([last[s] - t_sent[s] for s in common])
    return out


def stamp_chain(arrivals: Sequence[Mapping[int, Sequence[float]]]) -> list[dict[int, float]]:
    """Per pipeline stage, stamp -> the first arrival of the stage's output with that stamp, for stamps the previous
    stage answered too.

    ``arrivals[k][stamp]`` lists every arrival time of stage k's outputs with that stamp.  The stamp is the link:
    each stage's output carries the stamp of the input it answers (the tracker the cloud's, the retargeter the
    estimate's), and no other output carries it (a retargeter hold is stamped from its clock, never with a held
    input's stamp).  Arrival order at an observer is no evidence either way: it receives each topic on its own
    reader and may take a command a millisecond before the estimate that caused it.
    """
    out: list[dict[int, float]] = []
    prev: dict[int, float] | None = None
    for stage in arrivals:
        cur = {int(s): float(min(times)) for s, times in stage.items() if times and (prev is None or s in prev)}
        out.append(cur)
        prev = cur
    return out


def held_by_reason(values: Mapping[str, str]) -> dict[str, int]:
    """``held.<reason>`` counts of a retargeter diagnostics status (key -> value) as reason -> count."""
    out: dict[str, int] = {}
    for k, v in values.items():
        if k.startswith("held."):
            try:
                out[k[len("held."):]] = int(float(v))
            except ValueError:
                continue
    return out


def dropped_sets(sent_stamps: Sequence[int], output_stamps: Sequence[int]) -> list[int]:
    """Stamps of input sets for which no output with that stamp was recorded."""
    have = {int(s) for s in output_stamps}
    return [int(s) for s in sent_stamps if int(s) not in have]
