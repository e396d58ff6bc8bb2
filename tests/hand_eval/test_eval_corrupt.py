"""Corrupt input bags give a clear message and a non-zero exit (4), never a traceback: truncated MCAP, db3 with a
leftover -wal, checksum mismatch, missing metadata.yaml, flipped bytes in a bag without SHA256SUMS (plain or zstd
chunks: caught by the MCAP CRCs) -- for the player and for hand-eval; ``player --skip-corrupt`` plays the rest and
names what it skipped."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from sensor_msgs.msg import Image, JointState

from hand_msgs_py.bagio import CHECKSUM_FILE, BagWriter


def _write(path: Path, storage: str, compression: str | None = None) -> Path:
    with BagWriter(path, storage=storage, compression=compression) as w:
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
    elif kind in ("flipped_plain_no_sums", "flipped_zstd_no_sums"):
        bag = _write(root / kind, "mcap", None if "plain" in kind else "zstd")
        (bag / CHECKSUM_FILE).unlink()
        f = _storage_file(bag)
        data = bytearray(f.read_bytes())
        at = data.index(bytes(range(64))) if "plain" in kind else len(data) // 2
        for k in range(64):
            data[at + k] ^= 0xFF
        f.write_bytes(bytes(data))
    elif kind == "missing_metadata":
        bag = _write(root / kind, "mcap")
        (bag / "metadata.yaml").unlink()
    else:
        raise ValueError(kind)
    return bag


EXPECT = {"truncated_mcap": "corrupt or truncated", "db3_with_wal": "leftover sqlite journal",
          "checksum_mismatch": "checksum mismatch", "missing_metadata": "no metadata.yaml",
          "flipped_plain_no_sums": "CRC mismatch", "flipped_zstd_no_sums": "corrupt or truncated"}


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(EXPECT))
def test_player_rejects_corrupt_bag(kind: str, tmp_path: Path) -> None:
    bag = make_corrupt(kind, tmp_path)
    res = subprocess.run([sys.executable, "-m", "hand_eval.player_node", str(bag), "--rate", "100"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 4, res.stderr
    assert "Traceback" not in res.stderr
    assert EXPECT[kind] in res.stderr and "player: error:" in res.stderr


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(EXPECT))
def test_hand_eval_rejects_corrupt_bag(kind: str, tmp_path: Path) -> None:
    bag = make_corrupt(kind, tmp_path)
    res = subprocess.run([sys.executable, "-m", "hand_eval.cli", str(bag), "-o", str(tmp_path / "out"),
                          "--no-progress"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 4, res.stderr
    assert "Traceback" not in res.stderr
    assert EXPECT[kind] in res.stderr and "hand-eval: error:" in res.stderr


@pytest.mark.node
def test_intact_bags_still_open(tmp_path: Path) -> None:
    """The fixtures are corrupt only where intended: the same bags unmodified open and replay."""
    for storage in ("mcap", "sqlite3"):
        bag = _write(tmp_path / storage, storage)
        res = subprocess.run([sys.executable, "-m", "hand_eval.player_node", str(bag), "--rate", "1000",
                              "--no-clock"], capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, res.stderr
        assert "published 80 messages" in res.stderr
        shutil.rmtree(bag)


@pytest.mark.node
def test_player_skip_corrupt_plays_the_rest_and_names_the_chunk(tmp_path: Path) -> None:
    from hand_msgs_py.mcapfile import scan

    bag = tmp_path / "big"
    with BagWriter(bag, compression=None) as w:
        for i in range(12):
            img = Image()
            img.header.stamp.sec = 100 + i
            img.height, img.width, img.encoding, img.step = 480, 640, "mono8", 640
            img.data = bytes([i]) * (480 * 640)
            w.write("/hand/cam0/image_raw", img, (100 + i) * 10**9)
    (bag / CHECKSUM_FILE).unlink()
    f = _storage_file(bag)
    chunk = scan(f).chunks[1]
    data = bytearray(f.read_bytes())
    data[chunk.data_offset + 1000] ^= 0x01
    f.write_bytes(bytes(data))
    cmd = [sys.executable, "-m", "hand_eval.player_node", str(bag), "--rate", "1000", "--no-clock"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 4 and "chunk 1 at byte" in res.stderr and "--skip-corrupt" in res.stderr
    assert "Traceback" not in res.stderr
    res = subprocess.run(cmd + ["--skip-corrupt"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert f"skipping corrupt data: {f}: chunk 1 at byte {chunk.offset}" in res.stderr
    assert "skipped 1 corrupt chunk(s)" in res.stderr
    lost = sum(1 for i in range(12) if chunk.start_ns <= (100 + i) * 10**9 <= chunk.end_ns)
    assert 0 < lost < 12 and f"published {12 - lost} messages" in res.stderr
