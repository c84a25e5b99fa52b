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
    from beadchain.engine import approach, continuation

    with tempfile.TemporaryDirectory() as cache:
        os.environ["BEADCHAIN_CACHE"] = cache
        approach._memo.clear()
        continuation.forget_paths()
        yield Path(cache)


def fresh_search(t, T, N, protocol, tol, workers, runs_file: bool = False, **kw):
    """One D* search (``find_dstar``, verified) in fresh caches; its finished runs are kept in
    memory, or with ``runs_file`` in a runs.jsonl inside the fresh cache directory.  ``kw`` goes
    to ``find_dstar`` (guess, spread, decide_early)."""
    from beadchain.search.dstar import Pair, find_dstar

    with fresh_caches() as cache:
        return find_dstar(Pair(t, T, N), tol=tol, protocol=protocol, workers=workers,
                          cache=cache / "runs.jsonl" if runs_file else None, **kw)
