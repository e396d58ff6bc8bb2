"""Output paths checked before the work starts: a CLI that would write a bag, a profile or a report calls
:func:`check_output` first, so a bad target fails in a second with one line naming it, and nothing is left behind.

The check refuses a target that is a symbolic link, that exists without the overwrite flag, or that exists and is
not recognisably this project's output (``problem(path)`` says why not); and a target whose nearest existing
ancestor is not a writable directory (a read-only file system, a file where a directory should be).  Writability
is probed by creating and removing a temporary file there, which is what counts for root as well.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import HandMsgsError


class OutputPathError(HandMsgsError, OSError):
    """An output path cannot be written: it exists, is foreign, is a link, or its directory is not writable."""


def existing_ancestor(path: str | os.PathLike[str]) -> Path:
    """The nearest ancestor of ``path`` (itself excluded) that exists."""
    p = Path(os.path.abspath(path)).parent
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_writable_dir(directory: str | os.PathLike[str], target: str | os.PathLike[str] | None = None) -> None:
    """OutputPathError unless a file can be created in ``directory`` (``target`` names what is to be written)."""
    d = Path(directory)
    what = Path(target) if target is not None else d
    if not d.is_dir():
        raise OutputPathError(f"cannot write {what}: {d} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", dir=d)
    except OSError as exc:
        raise OutputPathError(f"cannot write {what}: {d} is not writable ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def check_output(path: str | os.PathLike[str], overwrite: bool = False, flag: str = "--force",
                 problem: Callable[[Path], str | None] | None = None) -> Path:
    """Check that ``path`` may be written (see the module docstring); returns it as a Path.

    ``overwrite`` is the CLI's ``flag``; with it an existing target is replaced only when ``problem(path)`` returns
    None (no ``problem``: anything may be replaced).
    """
    p = Path(path)
    if p.is_symlink():
        raise OutputPathError(f"refusing to write {p}: it is a symbolic link")
    if p.exists():
        if not overwrite:
            raise OutputPathError(f"{p} already exists; pass {flag} to replace it")
        why = problem(p) if problem is not None else None
        if why is not None:
            raise OutputPathError(f"refusing to replace {p}: {why}")
        check_writable_dir(p.parent, p)
        return p
    check_writable_dir(existing_ancestor(p), p)
    return p
