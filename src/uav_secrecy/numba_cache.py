"""Where numba caches the kernels' machine code: a user-writable directory, not the installed package.

numba's default cache is ``__pycache__`` next to each source file, i.e. the installed package, which may be
read-only (a system or shared environment). :func:`use_numba_cache` points numba at :func:`numba_cache_dir`
instead, unless the user chose a directory with ``NUMBA_CACHE_DIR``; ``import uav_secrecy`` calls it, so it
runs before any kernel module imports numba. numba keys its cache entries by the source file's full path and
time stamp, so installations of different versions never share an entry.

Example
-------
>>> import os
>>> os.environ.get("NUMBA_CACHE_DIR") == str(numba_cache_dir())
True
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["numba_cache_dir", "use_numba_cache"]


def numba_cache_dir() -> Path:
    """Where numba caches the kernels' machine code: ``NUMBA_CACHE_DIR`` when set, else ``numba`` in the
    platform's user cache directory (``platformdirs``; e.g. ``~/.cache/uav-secrecy/numba`` on Linux)."""
    chosen = os.environ.get("NUMBA_CACHE_DIR")
    if chosen:
        return Path(chosen)
    import platformdirs

    return Path(platformdirs.user_cache_dir("uav-secrecy")) / "numba"


def use_numba_cache() -> None:
    """Send numba's cache to :func:`numba_cache_dir` unless the user chose one (``NUMBA_CACHE_DIR``): numba's
    default, ``__pycache__`` next to the source, is the installed package, which may be read-only. Run when
    the package is imported, so before numba decorates (and locates the cache of) any kernel."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    path = str(numba_cache_dir())
    os.environ["NUMBA_CACHE_DIR"] = path   # numba reads it at import and again before every compilation
    if "numba" in sys.modules:             # imported before this package: its configuration is already read
        sys.modules["numba"].config.CACHE_DIR = path
