"""Where numba writes its on-disk cache of the compiled kernels (``@njit(cache=True)``).

numba's default is a ``__pycache__`` folder next to the source, which a read-only install (a
system package, a container layer, a wheel in a locked site-packages) cannot write: every process
would then compile every kernel again (seconds per plan).  :func:`configure` points numba's cache
at the user's cache folder instead, by hand, the way ``platformdirs.user_cache_dir`` does on Linux:

1. ``NUMBA_CACHE_DIR`` if set (numba's own variable; left untouched);
2. else ``$XDG_CACHE_HOME/gcs-planner/numba`` if ``XDG_CACHE_HOME`` is set and absolute;
3. else ``~/Library/Caches/gcs-planner/numba`` on macOS, ``%LOCALAPPDATA%\\gcs-planner\\numba``
   on Windows, ``~/.cache/gcs-planner/numba`` elsewhere.

:func:`configure` runs before the first real ``numba.njit``: ``optimize.aot.materialise`` calls
it for the lazy kernels of ``model/kernels.py``, ``optimize/hunt.py`` and ``optimize/fastclip.py``,
and ``dwa/kernel.py`` calls it before its decorators (numba binds a function's cache locator when
the decorator runs).  The ahead-of-time kernel module (``optimize/aot.py``) is built under the
same folder, in ``aot/``.  It sets ``numba.config.CACHE_DIR``
(the variable numba's ``_UserProvidedCacheLocator`` reads) and nothing else: no environment
variable of the process is changed.  The folder is created lazily by numba on the first write.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

APP = "gcs-planner"


def cache_dir() -> Path:
    """The folder numba caches in (see the module docstring for the order of the rules)."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / APP / "numba"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / APP / "numba"
    if sys.platform.startswith("win") and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"]) / APP / "numba"
    return Path.home() / ".cache" / APP / "numba"


def configure() -> Path:
    """Point numba's cache at :func:`cache_dir` unless ``NUMBA_CACHE_DIR`` already did; returns it."""
    from numba.core import config

    path = cache_dir()
    if not os.environ.get("NUMBA_CACHE_DIR"):
        config.CACHE_DIR = str(path)
    return path
