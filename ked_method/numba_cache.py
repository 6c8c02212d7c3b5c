"""Where numba keeps the compiled KED kernel: a folder named by a hash of the kernel's sources.

numba's on-disk cache (`cache=True`) is invalidated only when a function's own file changes; the
kernel (`ked_method.kernel`) calls the second-order forcing of another file
(`ked_method.quadratic`), so an edit there would leave a stale kernel in the cache. Keying the
cache folder by both sources compiles afresh after an edit to either, and a second run, or a
sweep's worker, loads what the first compiled. A NUMBA_CACHE_DIR set by the user is kept.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from numba import config

SOURCES = ("kernel.py", "quadratic.py")


def source_keyed_cache_dir() -> Path:
    """__pycache__/numba-<hash> beside the sources (or under ~/.cache/flex3rrr when the package
    folder is not writable)."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256(b"".join((here / name).read_bytes() for name in SOURCES)).hexdigest()[:16]
    base = here / "__pycache__" if os.access(here, os.W_OK) else Path.home() / ".cache" / "flex3rrr"
    return base / f"numba-{digest}"


if not os.environ.get("NUMBA_CACHE_DIR"):
    config.CACHE_DIR = str(source_keyed_cache_dir())
