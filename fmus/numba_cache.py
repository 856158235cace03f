"""Numba's on-disk cache in a folder named by a hash of this package's sources.

Numba keys a cached kernel on its own file's modification time only: a kernel
that calls a function (or reads a constant) from another file keeps the old
machine code after that file is edited. Every kernel of this package depends
only on files of this package (relative imports), so a cache folder per
content hash of the whole package cannot go stale: any edit moves every
kernel to a fresh folder. The hash covers the ``.py`` and ``.json`` files,
so a copy of the package (the one bundled into the FMUs) with the same
content shares the key.

The folder is ``<base>/kiteguard-<hash>``, the base being ``$NUMBA_CACHE_DIR``
as the user set it, else ``$XDG_CACHE_HOME/kiteguard/numba``
(``~/.cache/kiteguard/numba``). The base is remembered in
``$KITEGUARD_NUMBA_CACHE_BASE`` so that child processes, which inherit the
keyed ``NUMBA_CACHE_DIR``, key from the same base. Folders of old sources
are not removed: any of them can be deleted at any time.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

BASE_VARIABLE = "KITEGUARD_NUMBA_CACHE_BASE"
PACKAGE_DIR = Path(__file__).resolve().parent


def source_digest(folder: Path = PACKAGE_DIR) -> str:
    """Hash of the ``.py`` and ``.json`` files under ``folder``: names and contents."""
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.suffix in (".py", ".json") and "__pycache__" not in path.parts:
            digest.update(path.relative_to(folder).as_posix().encode() + b"\0")
            digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_base() -> Path:
    """Where the keyed folders live (see the module docstring)."""
    base = os.environ.get(BASE_VARIABLE) or os.environ.get("NUMBA_CACHE_DIR")
    if base:
        return Path(base)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "kiteguard" / "numba"


def use_keyed_cache() -> Path:
    """Point numba's cache at ``<base>/kiteguard-<hash>``; call before any kernel is defined.

    Sets the environment (read when numba is imported and on every compile) and, when
    numba is already imported, its config, which decides where a kernel defined from now
    on is cached.
    """
    base = cache_base()
    folder = base / f"kiteguard-{source_digest()}"
    os.environ[BASE_VARIABLE] = str(base)
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    numba = sys.modules.get("numba")
    if numba is not None:
        numba.config.CACHE_DIR = str(folder)
    return folder
