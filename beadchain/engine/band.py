"""The pair's Hessian as a band matrix: factorisations and solves in O(n b^2), not O(n^3).

A node couples to the nodes within two places along its chain (bending) and to the beads of the
other beam it touches, which sit at about its own height.  With the free coordinates of the two
chains interleaved node by node (thin node j, thick node j, thin node j + 1, ...) every coupling
lies within a few places of the diagonal: measured at N = 62 and 128 on whole runs, in contact
and out, every entry lies within 9 places of it, against n = 4 (N - 1) coordinates.  A banded
Cholesky factorisation and its solves then cost O(n b^2) and O(n b) instead of O(n^3 / 3) and
O(n^2): at N = 128 (n = 508) a factorisation takes 0.06 ms instead of 1.9 ms.

The band is found on each matrix, never assumed: its half-width is the smallest that holds
every non-zero entry (counted), so a contact that couples nodes further apart widens it, and a
matrix whose band is not narrow is left to the dense routines (:func:`of`).
"""
from __future__ import annotations

from typing import Optional

import numpy as np
import scipy.linalg

# below this many coordinates the dense routines are as fast (N < 25)
MIN_SIZE = 96
# a band wider than this fraction of the matrix is left to the dense routines
MAX_FRACTION = 0.125
# the few softest eigenpairs come from the band above this many coordinates (N > 100): below, the
# dense routine is faster (measured on LAMMPS Hessians, 8 pairs: 3.6 ms dense against 6 ms banded
# at N = 62, 18 against 13 at N = 128, 100 against 35 at N = 256)
EIGEN_MIN_SIZE = 400
START = 9  # the half-width tried first: that of the chains' own couplings, interleaved


def interleaved(n: int) -> np.ndarray:
    """The order of the pair's n free coordinates (thin beam's nodes first, x and y each) with
    the two chains' nodes interleaved: thin j, thick j, thin j + 1, ..."""
    if n % 4:
        raise ValueError(f"{n} coordinates are not two chains of (x, y) nodes")
    m = n // 4  # nodes per chain
    j = 2 * np.arange(m)
    out = np.empty(n, dtype=int)
    out[0::4], out[1::4], out[2::4], out[3::4] = j, j + 1, n // 2 + j, n // 2 + j + 1
    return out


class Band:
    """A symmetric matrix H in LAPACK's upper band storage, in the interleaved order ``perm``
    (Hp = H[perm][:, perm] has every non-zero entry within ``width`` places of its diagonal),
    from its diagonal and superdiagonals (``diagonals[k]``: Hp[i, i + k])."""

    def __init__(self, diagonals: list, perm: np.ndarray):
        self.n = len(perm)
        self.perm = perm
        self.width = u = len(diagonals) - 1
        ab = np.zeros((u + 1, self.n))
        for k, d in enumerate(diagonals):  # row u - k holds the k-th superdiagonal, right-aligned
            ab[u - k, k:] = d
        self.upper = ab
        self._cho = None
        self._tried = False
        self._full = None

    def cholesky(self) -> Optional[np.ndarray]:
        """The banded Cholesky factor, or None where H is not positive definite."""
        if not self._tried:
            self._tried = True
            try:
                self._cho = scipy.linalg.cholesky_banded(self.upper, lower=False, check_finite=False)
            except np.linalg.LinAlgError:
                self._cho = None
        return self._cho

    def solve(self, f: np.ndarray) -> np.ndarray:
        """H^-1 f (f one vector or a column each): by the Cholesky factor where H is positive
        definite, else by a banded LU with partial pivoting."""
        fp = f[self.perm]
        cho = self.cholesky()
        if cho is not None:
            xp = scipy.linalg.cho_solve_banded((cho, False), fp, check_finite=False)
        else:
            xp = scipy.linalg.solve_banded((self.width, self.width), self.full(), fp, check_finite=False)
        x = np.empty_like(xp)
        x[self.perm] = xp
        return x

    def full(self) -> np.ndarray:
        """The general band storage (sub- and superdiagonals) of solve_banded, made once (read only)."""
        if self._full is None:
            u, n = self.width, self.n
            ab = np.zeros((2 * u + 1, n))
            ab[:u + 1] = self.upper
            for k in range(1, u + 1):  # row u + k holds the k-th subdiagonal, left-aligned
                ab[u + k, :n - k] = self.upper[u - k, k:]
            self._full = ab
        return self._full

    def lowest(self) -> float:
        """The smallest eigenvalue."""
        return float(self.eigenvalues(1)[0])

    def eigenvalues(self, k: int) -> np.ndarray:
        """The k smallest eigenvalues, ascending (LAPACK's banded reduction and bisection)."""
        return scipy.linalg.eigvals_banded(self.upper, lower=False, select="i", select_range=(0, k - 1),
                                           check_finite=False)

    def eigenpairs(self, k: int):
        """The k smallest eigenvalues and their eigenvectors (columns, in the caller's order): the
        eigenvalues by :meth:`eigenvalues`, a vector for each by two steps of inverse iteration
        shifted to it (banded LU), then Rayleigh-Ritz on the span of all k, which separates
        eigenvectors of close eigenvalues (a symmetric and an antisymmetric mode) that inverse
        iteration alone would mix.  LAPACK's banded eigenvectors form the whole n x n rotation of
        the reduction: slower than the dense routine."""
        w = self.eigenvalues(k)
        n, u = self.n, self.width
        ab = self.full()
        scale = float(np.max(np.abs(self.upper[u])))
        X = np.cos(np.outer(np.arange(n) + 0.5, np.arange(1, k + 1)) * (np.pi / n)) + 0.1 * np.sin(np.arange(n) * 0.618)[:, None]
        for i, lam in enumerate(w):
            shifted = ab.copy()
            shifted[u] -= lam + 1e-13 * scale  # (exactly at the eigenvalue the LU may meet a zero pivot)
            x = X[:, i]
            for _ in range(2):
                x = scipy.linalg.solve_banded((u, u), shifted, x, check_finite=False)
                x = x / np.linalg.norm(x)
            X[:, i] = x
        Q, _ = np.linalg.qr(X)
        HQ = self._times(Q)
        ws, Y = np.linalg.eigh(Q.T @ HQ)
        V = np.empty_like(Q)
        V[self.perm] = Q @ Y
        return ws, V

    def _times(self, X: np.ndarray) -> np.ndarray:
        """Hp X for X in the interleaved order (the band's product: O(n b) a column)."""
        u, n = self.width, self.n
        out = self.upper[u][:, None] * X
        for k in range(1, u + 1):
            d = self.upper[u - k, k:][:, None]  # Hp[i, i + k] for i < n - k
            out[:n - k] += d * X[k:]
            out[k:] += d * X[:n - k]
        return out


def of(H: np.ndarray, pair: bool = True) -> Optional[Band]:
    """H as a :class:`Band`, in the interleaved order (``pair``) or in its own (one chain's
    coordinates), or None where the dense routines serve better: a small matrix, or one whose
    non-zero entries do not all lie in a narrow band.  The half-width is the smallest from START
    up that holds every non-zero entry: a function of H alone, so a run's numbers never depend on
    what the process computed before."""
    n = H.shape[0]
    if n < MIN_SIZE or (pair and n % 4):
        return None
    perm = interleaved(n) if pair else np.arange(n)
    total = np.count_nonzero(H)
    diagonals = [H[perm[:n - k], perm[k:]] for k in range(START + 1)]
    inside = np.count_nonzero(diagonals[0]) + 2 * sum(np.count_nonzero(d) for d in diagonals[1:])
    top = int(MAX_FRACTION * n)
    while inside < total:
        u = len(diagonals)
        if u > top:
            return None
        diagonals.append(H[perm[:n - u], perm[u:]])
        inside += 2 * np.count_nonzero(diagonals[-1])
    return Band(diagonals, perm)
