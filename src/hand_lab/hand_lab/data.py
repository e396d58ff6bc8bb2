"""Where the lab finds the bundled sample bags: ``bags/`` in the working directory, else the source tree's."""

from __future__ import annotations

from pathlib import Path

#: the source checkout (``src/hand_lab/hand_lab/data.py`` -> the repository root) of an editable install
REPO = Path(__file__).resolve().parents[3]


def bags_dir() -> Path:
    """``./bags`` when it exists, else the repository's ``bags/`` (which may be absent: ``make bags`` writes it)."""
    here = Path.cwd() / "bags"
    return here if here.is_dir() else REPO / "bags"


def sample_bag(name: str) -> Path:
    """The bundled bag ``name`` (a directory under :func:`bags_dir`; it may not exist)."""
    return bags_dir() / name
