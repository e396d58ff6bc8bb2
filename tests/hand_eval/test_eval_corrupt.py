"""Corrupt input bags give a clear message and a non-zero exit (4), never a traceback: truncated MCAP, db3 with a
leftover -wal, checksum mismatch, missing metadata.yaml -- for the player and for hand-eval."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from sensor_msgs.msg import Image, JointState

from hand_msgs_py.bagio import CHECKSUM_FILE, BagWriter


def _write(path: Path, storage: str) -> Path:
    with BagWriter(path, storage=storage, compression=None) as w:
        for i in range(40):
            img = Image()
            img.header.stamp.sec = 100 + i
            img.height, img.width, img.encoding, img.step, img.data = 8, 8, "mono8", 8, bytes(range(64))
            w.write("/hand/cam0/image_raw", img, (100 + i) * 10**9)
            js = JointState()
            js.header.stamp.sec = 100 + i
            w.write("/hand/ground_truth/joint_states", js, (100 + i) * 10**9)
    return path


def _storage_file(bag: Path) -> Path:
    return next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))


def make_corrupt(kind: str, root: Path) -> Path:
    if kind == "truncated_mcap":
        bag = _write(root / kind, "mcap")
        (bag / CHECKSUM_FILE).unlink()  # a truncated file must be caught by the reader itself, not the sidecar
        f = _storage_file(bag)
        data = f.read_bytes()
        f.write_bytes(data[: len(data) * 2 // 3])
    elif kind == "db3_with_wal":
        bag = _write(root / kind, "sqlite3")
        db = _storage_file(bag)
        (db.parent / (db.name + "-wal")).write_bytes(b"\x37\x7f\x06\x82" + bytes(60))
    elif kind == "checksum_mismatch":
        bag = _write(root / kind, "mcap")
        f = _storage_file(bag)
        data = bytearray(f.read_bytes())
        data[len(data) // 2] ^= 0xFF
        f.write_bytes(bytes(data))
    elif kind == "missing_metadata":
        bag = _write(root / kind, "mcap")
        (bag / "metadata.yaml").unlink()
    else:
        raise ValueError(kind)
    return bag


EXPECT = {"truncated_mcap": "corrupt or truncated", "db3_with_wal": "leftover sqlite journal",
          "checksum_mismatch": "checksum mismatch", "missing_metadata": "no metadata.yaml"}


@pytest.mark.parametrize("kind", sorted(EXPECT))
def test_player_rejects_corrupt_bag(kind: str, tmp_path: Path) -> None:
    bag = make_corrupt(kind, tmp_path)
    res = subprocess.run([sys.executable, "-m", "hand_eval.player_node", str(bag), "--rate", "100"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 4, res.stderr
    assert "Traceback" not in res.stderr
    assert EXPECT[kind] in res.stderr and "player: error:" in res.stderr


@pytest.mark.parametrize("kind", sorted(EXPECT))
def test_hand_eval_rejects_corrupt_bag(kind: str, tmp_path: Path) -> None:
    bag = make_corrupt(kind, tmp_path)
    res = subprocess.run([sys.executable, "-m", "hand_eval.cli", str(bag), "-o", str(tmp_path / "out"),
                          "--no-progress"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 4, res.stderr
    assert "Traceback" not in res.stderr
    assert EXPECT[kind] in res.stderr and "hand-eval: error:" in res.stderr


def test_intact_bags_still_open(tmp_path: Path) -> None:
    """The fixtures are corrupt only where intended: the same bags unmodified open and replay."""
    for storage in ("mcap", "sqlite3"):
        bag = _write(tmp_path / storage, storage)
        res = subprocess.run([sys.executable, "-m", "hand_eval.player_node", str(bag), "--rate", "1000",
                              "--no-clock"], capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, res.stderr
        assert "published 80 messages" in res.stderr
        shutil.rmtree(bag)
