"""Atomic file writes: write a temp file in the target directory, fsync, then rename over the target.

A crash or an exception part-way leaves either the old file or no file, never a half-written one.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import ProfileExistsError


def atomic_write(path: str | os.PathLike[str], writer: Callable[[Path], object], overwrite: bool = False) -> Path:
    """Call ``writer(tmp_path)`` to produce the file, then rename it to ``path``.

    Raises :class:`ProfileExistsError` if ``path`` exists and ``overwrite`` is false.  The temp file is removed
    if ``writer`` raises.
    """
    target = Path(path)
    if target.exists() and not overwrite:
        raise ProfileExistsError(f"{target} already exists; pass overwrite=True (or --force) to replace it")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        writer(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str, overwrite: bool = False) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"), overwrite=overwrite)
