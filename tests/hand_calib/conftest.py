"""Fixtures of the hand_calib tests (helpers live in calib_synth.py, a uniquely named module)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from calib_synth import H, Synth, make_synth


@pytest.fixture(scope="session")
def synth_user2() -> Synth:
    """user2's calibration motion at 6 fps, true volume (clean)."""
    return make_synth("user2")


@pytest.fixture(scope="session")
def calib_user2(synth_user2):
    """The calibration of :func:`synth_user2` with default parameters (shared by several tests)."""
    from hand_calib.calibrate import calibrate_frames

    return calibrate_frames(synth_user2.frames, H, "user2_fixture")
