"""The settings a D* search starts from, where the user gives no rate: a prior, never a result.

A search refines its settings wherever a check moves D* (:mod:`beadchain.search.convergence`),
so where it starts decides its cost, not its answer.  The default strain rate (rate_factor
0.08) is slower than needed where the snap is far from the thin beam's bifurcation: in the
bands of FAST_BANDS the search starts faster, and its rate check (at a quarter of that rate)
is what shows, on the case at hand, that the faster rate moved D* by less than tol / 2 (or
refines it, as from any start).  Measured with ``bench_first_rate --start R`` (in the history, docs/methods.md)
(fresh caches, 2 workers, tol 1e-4, beside the search from 0.08), at the regime benchmark's pairs and
the paper sweep's with large T/t:

- N = 2, 2 <= T/t <= 8 (9 pairs): from 0.16 every check held and the bracket was that of the
  search from 0.08; at T/t <= 1.67 (8 pairs) the push or rate check flipped at every one, and
  from 0.32 at 3 of 4 pairs with T/t 2-4;
- N = 4, 4 <= T/t <= 7 (5 pairs): from 0.16 the same; at T/t 2-3, 8 and 10 checks flipped, and
  from 0.32 at all four regime pairs with T/t 4-6;
- N = 62, 4 <= T/t <= 6 (4 pairs): from 0.32 every check held (the rate check moved D* within
  tol / 2 at one), within 2.5e-5 of the converged references at T/t 5 and 6; at T/t 2.77 and 3
  checks flipped, and from 0.64 at T/t 5 and 6.  Which checks flip depends on where the
  bracket falls: searched with one worker in the paper sweep, (0.025, 0.1) refined to 0.08
  (still faster than from 0.08).

Outside these bands (and for other N) the search starts at Protocol's default, where the regime
benchmark was measured.
"""
from __future__ import annotations

from typing import Optional

from ..model.scene import Protocol

# (N, lowest T/t, highest T/t, rate_factor): where the search starts faster; each band is the
# range of T/t measured (see above), not extrapolated beyond it
FAST_BANDS = ((2, 2.0, 8.0, 0.16), (4, 4.0, 7.0, 0.16), (62, 4.0, 6.0, 0.32))


def start_rate_factor(t: float, T: float, N: int) -> float:
    """rate_factor of a search's first settings for the pair (t, T, N)."""
    ratio = T / t
    for n, lo, hi, rate_factor in FAST_BANDS:
        if N == n and lo * (1 - 1e-9) <= ratio <= hi * (1 + 1e-9):
            return rate_factor
    return Protocol.rate_factor


def first_settings(t: float, T: float, N: int, base: Optional[Protocol] = None) -> Protocol:
    """``base`` (default: ``Protocol()``) with the rate_factor a search of (t, T, N) starts from;
    unchanged where ``base`` sets an explicit ``rate`` or is quasi-static (whose strain step,
    not its rate, is what its checks refine)."""
    base = base or Protocol()
    if base.rate is not None or base.protocol != "dynamic":
        return base
    return base.replace(rate_factor=start_rate_factor(t, T, N))
