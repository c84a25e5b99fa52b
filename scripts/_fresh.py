"""Fresh caches for a timed or reference D* search: nothing reused from an earlier search."""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def fresh_caches():
    """A new, empty cache directory (BEADCHAIN_CACHE, approach paths) with the in-process
    approach memo cleared; yields its path, removed on exit."""
    from beadchain.engine import approach

    with tempfile.TemporaryDirectory() as cache:
        os.environ["BEADCHAIN_CACHE"] = cache
        approach._memo.clear()
        yield Path(cache)
