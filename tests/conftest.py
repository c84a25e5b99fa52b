import csv
from pathlib import Path

import numpy as np
import pytest

#: the regime table: each pair's default D* beside its slow converged reference, written by
#: scripts/regimes.py (dynamic protocol; README of data/results/)
REGIMES = Path(__file__).resolve().parent.parent / "data" / "results" / "regimes.csv"


def regime_reference(N: int, t: float, T: float):
    """The dynamic protocol's converged reference (D*, err) of a regime pair, from REGIMES."""
    for r in csv.DictReader(open(REGIMES)):
        if int(r["N"]) == N and float(r["t"]) == t and float(r["T"]) == T:
            return float(r["ref_dstar"]), float(r["ref_err"])
    raise KeyError((N, t, T))


@pytest.fixture(autouse=True, scope="session")
def _no_home_cache(tmp_path_factory):
    """No test reads or writes the user's cache: runs and approach paths go to a session folder
    (a test that wants its own sets BEADCHAIN_CACHE itself)."""

    mp = pytest.MonkeyPatch()
    mp.setenv("BEADCHAIN_CACHE", str(tmp_path_factory.mktemp("beadchain-cache")))
    mp.setenv("HOME", str(tmp_path_factory.mktemp("home")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def example_pair():
    """The paper's example pair thicknesses."""
    return 0.026, 0.072


def kink(N: int, x0: float, node: int, phi: float) -> np.ndarray:
    """A straight chain with one turning angle phi at node j = node (beads -1..N+1)."""
    from beadchain.model.energy import chain_positions

    r = chain_positions(N, x0)
    k = node + 1
    pivot = r[k].copy()
    c, s = np.cos(phi), np.sin(phi)
    rot = np.array([[c, -s], [s, c]])
    r[k + 1:] = (r[k + 1:] - pivot) @ rot.T + pivot
    return r
