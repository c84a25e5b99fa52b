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


def machine_probe(calls: int = 2000) -> float:
    """This machine's speed now: microseconds per LAMMPS force call of the continuation's force
    engine on the N = 62 (0.02, 0.03) scene, the median of three rounds of ``calls``.  Wall times
    measured at other times, or on other machines, compare through it (they drift by up to 2x
    within hours on a shared machine)."""
    import statistics
    import time

    from beadchain.engine.forcefield import LammpsForceField
    from beadchain.engine.numerics import resolve
    from beadchain.model.scene import Protocol, Scene

    scene = Scene(0.02, 0.03, 62, 0.08, protocol=Protocol(protocol="quasistatic"))
    with tempfile.TemporaryDirectory(prefix="beadchain-probe-") as tmp:
        ff = LammpsForceField(scene, Path(tmp), resolve(scene))
        try:
            q = ff.q_straight(0.001)
            rounds = []
            for _ in range(3):
                t0 = time.perf_counter()
                for _ in range(calls):
                    ff.forces(q)
                rounds.append((time.perf_counter() - t0) / calls)
        finally:
            ff.close()
    return 1e6 * statistics.median(rounds)
