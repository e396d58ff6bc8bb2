"""Stamp synchronizer edge cases, without DDS (injected clock)."""

from __future__ import annotations

import pytest

from hand_carver.errors import SyncError
from hand_carver.sync import StampSynchronizer

MS = 1_000_000


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def make(n=3, **kw):
    out = []
    clock = Clock()
    sync = StampSynchronizer(n, lambda stamp, items: out.append((stamp, items)), clock=clock, **kw)
    return sync, out, clock


def test_exact_complete_sets_in_camera_order():
    sync, out, _ = make()
    for cam in (2, 0, 1):
        sync.add(cam, 100 * MS, f"c{cam}")
    assert out == [(100 * MS, ["c0", "c1", "c2"])]
    assert sync.counts["sets_out"] == 1 and sync.pending == 0


def test_out_of_order_arrivals_still_assemble():
    sync, out, _ = make()
    sync.add(0, 200 * MS, "a2")
    sync.add(0, 100 * MS, "a1")          # older frame arrives after a newer one
    sync.add(1, 100 * MS, "b1")
    sync.add(2, 100 * MS, "c1")
    sync.add(1, 200 * MS, "b2")
    sync.add(2, 200 * MS, "c2")
    assert [s for s, _ in out] == [100 * MS, 200 * MS]
    assert out[0][1] == ["a1", "b1", "c1"]


def test_missing_camera_times_out_and_is_counted():
    sync, out, clock = make(timeout=0.5)
    sync.add(0, 100 * MS, "a")
    sync.add(1, 100 * MS, "b")
    clock.t = 0.4
    sync.poll()
    assert sync.counts["timeout"] == 0
    clock.t = 0.6
    sync.poll()
    assert sync.counts["timeout"] == 1 and sync.pending == 0 and out == []
    for cam in range(3):                     # the stream continues
        sync.add(cam, 200 * MS, cam)
    assert len(out) == 1


def test_newer_complete_set_supersedes_older_incomplete_and_late_frames_drop():
    sync, out, _ = make()
    sync.add(0, 100 * MS, "a1")
    for cam in range(3):
        sync.add(cam, 200 * MS, cam)
    assert sync.counts["superseded"] == 1
    sync.add(1, 100 * MS, "b1")          # arrives after a newer set went out
    assert sync.counts["late"] == 1 and len(out) == 1


def test_duplicate_stamp_from_one_camera_is_not_merged():
    sync, out, _ = make()
    sync.add(0, 100 * MS, "first")
    sync.add(0, 100 * MS, "second")
    assert sync.counts["duplicate"] == 1
    sync.add(1, 100 * MS, "b")
    sync.add(2, 100 * MS, "c")
    assert out == [(100 * MS, ["first", "b", "c"])]


def test_approximate_slop_boundary():
    sync, out, _ = make(mode="approximate", slop=0.005)
    sync.add(0, 100 * MS, "a")
    sync.add(1, 105 * MS, "b")           # spread exactly slop: joins
    sync.add(2, 105 * MS + 1, "c")       # spread slop + 1 ns: does not join
    assert out == [] and sync.pending == 2
    sync.add(2, 103 * MS, "c2")
    assert out == [(100 * MS, ["a", "b", "c2"])]


def test_approximate_two_frames_of_one_camera_make_two_sets():
    sync, out, _ = make(n=2, mode="approximate", slop=0.010)
    sync.add(0, 100 * MS, "a1")
    sync.add(0, 104 * MS, "a2")          # same camera within slop: a new set, never merged
    sync.add(1, 104 * MS, "b2")
    assert out == [(104 * MS, ["a2", "b2"])]
    assert sync.counts["superseded"] == 1


def test_exact_mode_ignores_slop():
    sync, out, _ = make(n=2, mode="exact", slop=0.5)
    sync.add(0, 100 * MS, "a")
    sync.add(1, 100 * MS + 1, "b")
    assert out == [] and sync.pending == 2


def test_callback_exception_does_not_stop_later_sets():
    calls = []

    def cb(stamp, items):
        calls.append(stamp)
        if stamp == 100 * MS:
            raise RuntimeError("boom")

    sync = StampSynchronizer(2, cb, clock=Clock())
    for stamp in (100 * MS, 200 * MS):
        sync.add(0, stamp, 0)
        sync.add(1, stamp, 1)
    assert calls == [100 * MS, 200 * MS]
    assert sync.counts["callback_error"] == 1 and "boom" in sync.last_error


def test_bounded_queue_drops_oldest():
    sync, _out, _ = make(queue_size=2)
    for stamp in (1, 2, 3):
        sync.add(0, stamp * MS, stamp)
    assert sync.pending == 2 and sync.counts["overflow"] == 1
    sync.add(1, 1 * MS, "x")                 # its set was dropped: a new one starts (and is counted later)
    assert sync.counts["overflow"] == 2


def test_flush_and_bad_arguments():
    sync, _out, _ = make()
    sync.add(0, 1, "a")
    sync.flush()
    assert sync.counts["timeout"] == 1 and sync.pending == 0
    with pytest.raises(SyncError, match="camera index"):
        sync.add(5, 1, "x")
    with pytest.raises(SyncError, match="sync mode"):
        StampSynchronizer(2, lambda s, i: None, mode="fuzzy")
    with pytest.raises(SyncError, match="slop"):
        StampSynchronizer(2, lambda s, i: None, slop=-1.0)


def test_time_jumping_back_restarts_synchronization():
    sync, out, _ = make(n=2, reset_after=1.0)
    for stamp in (5_000 * MS, 5_033 * MS):
        sync.add(0, stamp, "a")
        sync.add(1, stamp, "b")
    sync.add(0, 4_900 * MS, "late")              # 0.13 s back: a late frame, dropped
    assert sync.counts["late"] == 1
    sync.add(0, 1_000 * MS, "a")                 # 4 s back: the bag restarted
    sync.add(1, 1_000 * MS, "b")
    assert sync.counts["time_reset"] == 1 and [s for s, _ in out][-1] == 1_000 * MS
