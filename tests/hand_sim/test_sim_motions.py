"""Motions: calibration phases, joint limits, smoothness, determinism, CSV round trip and CSV errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hand_msgs_py.skeleton import DIGITS, FINGERS, JOINT_INDEX, JOINT_NAMES, default_joint_limits, limits_arrays
from hand_sim.errors import MotionCsvError, MotionError
from hand_sim.motions import (
    MOTIONS,
    OPEN_SPREAD,
    Motion,
    calibration_motion,
    finger_flex_joints,
    motion_a,
    motion_by_name,
    motion_c,
    motion_from_csv,
    motion_to_csv,
    random_motion,
)
from hand_sim.rig import DEFAULT_WRIST_XYZ

LO, HI = limits_arrays(default_joint_limits())


def _digit_joints(d: str) -> list[int]:
    return [i for i, n in enumerate(JOINT_NAMES) if n.startswith(d + "_")]


def test_calibration_phases() -> None:
    m = calibration_motion(30.0)
    assert [p[0] for p in m.phases] == ["open", *DIGITS]
    open_q = np.zeros(len(JOINT_NAMES))
    for k, v in OPEN_SPREAD.items():
        open_q[JOINT_INDEX[k]] = v
    t0, t1 = m.segment("open")
    held = (m.t >= t0) & (m.t <= t1)
    assert held.sum() >= 30 and np.allclose(m.q[held], open_q)
    for d in DIGITS:
        a, b = m.segment(d)
        sel = (m.t > a) & (m.t < b)
        others = [i for i in range(len(JOINT_NAMES)) if i not in _digit_joints(d)]
        assert np.allclose(m.q[sel][:, others], open_q[others]), f"only {d} moves during its phase"
        for j in finger_flex_joints(d):
            peak = m.q[sel, JOINT_INDEX[j]].max()
            assert peak >= 0.85 * HI[JOINT_INDEX[j]], f"{j} reaches only {peak:.2f} rad"
        mid = int(np.argmin(np.abs(m.t - 0.5 * (a + b))))
        assert np.isclose(m.q[mid, JOINT_INDEX[finger_flex_joints(d)[0]]],
                          m.q[sel, JOINT_INDEX[finger_flex_joints(d)[0]]].max())
        assert np.allclose(m.q[int(np.argmin(np.abs(m.t - b)))], open_q, atol=1e-9)
    for f in FINGERS:
        assert np.allclose(m.q[:, JOINT_INDEX[f"{f}_dip"]], 2.0 / 3.0 * m.q[:, JOINT_INDEX[f"{f}_pip"]])
    assert np.allclose(m.wrist, np.concatenate([DEFAULT_WRIST_XYZ, np.zeros(3)]))


@pytest.mark.parametrize("name", MOTIONS)
def test_builtin_motions_within_limits_and_smooth(name: str) -> None:
    m = motion_by_name(name, fps=30.0)
    assert np.all(m.q >= LO - 1e-9) and np.all(m.q <= HI + 1e-9)
    assert np.max(np.abs(np.diff(m.q, axis=0))) < 0.12          # < 7 deg per frame at 30 Hz
    assert np.max(np.abs(np.diff(m.wrist[:, 3:], axis=0))) < 0.05
    assert np.allclose(np.diff(m.t), 1 / 30.0)
    m.check_limits()


def test_motion_a_moves_wrist_and_closes_fingers() -> None:
    m = motion_a(30.0, 4.0)
    for k in range(3, 6):
        assert np.ptp(m.wrist[:, k]) > np.radians(30)
    mid = len(m) // 2
    for f in FINGERS:
        assert m.q[mid, JOINT_INDEX[f"{f}_mcp_flex"]] > np.radians(70)
    assert np.allclose(m.q[0], 0.0) and np.allclose(m.q[-1], 0.0)


def test_motion_c_order() -> None:
    m = motion_c(30.0, 4.0)
    first = {f: m.t[np.argmax(m.q[:, JOINT_INDEX[f"{f}_pip"]] > 0.5)] for f in FINGERS}
    assert first["pinky"] < first["ring"] < first["middle"] < first["index"]
    last = {f: m.t[len(m.t) - 1 - np.argmax(m.q[::-1, JOINT_INDEX[f"{f}_pip"]] > 0.5)] for f in FINGERS}
    assert last["index"] < last["middle"] < last["ring"] < last["pinky"]


def test_random_motion_is_seeded() -> None:
    a, b, c = random_motion(5), random_motion(5), random_motion(6)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.wrist, b.wrist)
    assert not np.allclose(a.q, c.q)
    assert np.ptp(a.wrist[:, :3], axis=0).max() > 0.01            # the wrist translates


def test_csv_round_trip(tmp_path: Path) -> None:
    m = random_motion(2, fps=20.0, duration=1.0)
    p = tmp_path / "m.csv"
    motion_to_csv(m, p)
    back = motion_from_csv(p)
    assert np.array_equal(back.t, m.t) and np.array_equal(back.q, m.q) and np.array_equal(back.wrist, m.wrist)
    with pytest.raises(FileExistsError):
        motion_to_csv(m, p)


def test_csv_partial_columns(tmp_path: Path) -> None:
    p = tmp_path / "partial.csv"
    p.write_text("time,index_pip,wrist_yaw\n0.0,0.0,0.0\n0.5,0.9,0.2\n1.0,0.3,0.1\n", encoding="utf-8")
    m = motion_from_csv(p)
    assert np.allclose(m.q[:, JOINT_INDEX["index_dip"]], 2 / 3 * m.q[:, JOINT_INDEX["index_pip"]])
    assert np.allclose(np.delete(m.q, [JOINT_INDEX["index_pip"], JOINT_INDEX["index_dip"]], axis=1), 0.0)
    assert np.allclose(m.wrist[:, :3], DEFAULT_WRIST_XYZ) and np.allclose(m.wrist[:, 5], [0.0, 0.2, 0.1])
    r = m.resample(10.0)
    assert len(r) == 11 and np.isclose(r.q[5, JOINT_INDEX["index_pip"]], 0.9)


@pytest.mark.parametrize("text,match", [
    ("time,index_pipp\n0,0\n", "unknown column"),
    ("t,index_pip\n0,0\n", "no 'time' column"),
    ("time,index_pip\n0,0\n0.2,0.1\n0.1,0.2\n", "line 4 .* does not come after line 3"),
    ("time,index_pip\n0,0\n0.1,abc\n", "line 3, column 'index_pip'"),
    ("time,index_pip\n0,0\n0.1\n", "line 3 has 1 values"),
    ("time,index_pip\n0,0\n0.1,3.0\n", "index_pip = 3.0000 rad is outside its limits"),
    ("time,index_pip,index_pip\n0,0,0\n", "duplicate"),
    ("", "empty"),
    ("time,index_pip\n", "no data rows"),
])
def test_csv_errors(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(MotionCsvError, match=match):
        motion_from_csv(p)


def test_motion_validation() -> None:
    with pytest.raises(MotionError, match="time must increase"):
        Motion(np.array([0.0, 0.0]), np.zeros((2, 29)), np.zeros((2, 6)))
    with pytest.raises(MotionError, match=r"q must be \(2, 29\)"):
        Motion(np.array([0.0, 1.0]), np.zeros((2, 28)), np.zeros((2, 6)))
    with pytest.raises(MotionError, match="unknown motion"):
        motion_by_name("dance")
    q = np.zeros((2, 29))
    q[1, JOINT_INDEX["ring_pip"]] = 3.0
    with pytest.raises(MotionError, match="ring_pip"):
        Motion(np.array([0.0, 1.0]), q, np.zeros((2, 6))).check_limits()
    with pytest.raises(MotionCsvError, match="does not exist"):
        motion_from_csv("/nonexistent/m.csv")
