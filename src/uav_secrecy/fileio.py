"""Atomic file output: a file is either absent or complete, and gets the permissions ``open()`` would give.

Every writer of result files (``mobile --out``, ``export --out``, the reproduction cache) goes through
:func:`atomic_write`: the data is written to a temporary file in the target directory and renamed over
the target, so an interrupted run never leaves a half-written file. The temporary file is created ``0600``
under a name chosen before it exists (so that a Ctrl-C at any point can remove it); :func:`atomic_write` sets the
mode ``0666 & ~umask`` before the rename, like every other tool.

Example
-------
>>> import os, tempfile
>>> d = tempfile.mkdtemp()
>>> p = atomic_write_text(os.path.join(d, "a.txt"), "hello\\n")
>>> open(p).read()
'hello\\n'
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Callable

__all__ = ["atomic_write", "atomic_write_text", "current_umask"]


def current_umask() -> int:
    """The process umask (read without changing it for longer than one call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Create ``path`` atomically: ``write(tmp)`` fills a temporary file beside it, which is then renamed.

    Parameters
    ----------
    path : target file; its directory must exist.
    write : called with the temporary file's path; it writes the whole content (any mode).

    Output
    ------
    Path of the written file. On any exception (or KeyboardInterrupt) the temporary file is removed and
    ``path`` is untouched.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    tmp = directory / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        write(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write` of a UTF-8 text."""

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    return atomic_write(path, write)
