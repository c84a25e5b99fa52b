"""Damped motion about an equilibrium, linearised, in closed form.

Near an equilibrium x_s with Hessian K of the free coordinates, the snap's dynamics (masses M,
viscous damping gamma M: LAMMPS's ``fix viscous`` with gamma times each bead's mass) is

    M d'' = -K d - gamma M d',        d = x - x_s,

whose modes are those of W = M^-1/2 K M^-1/2 = U diag(w) U^T: each coordinate a = U^T M^1/2 d obeys
a'' + gamma a' + w a = 0, solved exactly for any time.  An unstable mode (w < 0) grows as
exp(r t), r = -gamma/2 + sqrt(gamma^2/4 - w): where w is barely negative (just past a
bifurcation, or a snap passing close by a saddle), that is e-fold after e-fold of waiting, which
the closed form crosses in one evaluation.  :meth:`beadchain.engine.continuation.ContinuationRun.snap`
uses it for the start of a snap, as long as the forces keep to their linear law.
"""
from __future__ import annotations

import math
import numpy as np
import scipy.linalg


class LinearMotion:
    """The damped motion about an equilibrium with Hessian ``H``, per-coordinate masses ``mass``
    and damping rate ``gamma`` (every mode damped alike, as by ``fix viscous`` with gamma x mass)."""

    def __init__(self, H: np.ndarray, mass: np.ndarray, gamma: float):
        self.s = 1.0 / np.sqrt(np.asarray(mass, dtype=float))
        W = H * self.s[:, None] * self.s[None, :]
        self.w, self.U = scipy.linalg.eigh(0.5 * (W + W.T), check_finite=False)
        self.gamma = float(gamma)
        # each mode's roots are -gamma/2 +- q, q = sqrt(gamma^2/4 - w) (imaginary for an oscillating mode)
        self.q = np.sqrt((0.25 * self.gamma**2 - self.w).astype(complex))
        self.rate = float(np.max(-0.5 * self.gamma + self.q.real))  # the fastest growth (or slowest decay)

    @property
    def unstable(self) -> bool:
        return bool(self.w[0] < 0)

    def at(self, d0: np.ndarray, v0: np.ndarray, tau: float):
        """(d, v) a time tau after (d0, v0)."""
        a0 = self.U.T @ (d0 / self.s)
        b0 = self.U.T @ (v0 / self.s)
        q, g = self.q, self.gamma
        qt = q * tau
        small = np.abs(qt) < 1e-8
        e = math.exp(-0.5 * g * tau)
        c = b0 + 0.5 * g * a0
        with np.errstate(over="ignore", invalid="ignore"):  # (a time past any use overflows: NaN, not a warning)
            ch = np.cosh(qt)
            # sinh(q t) / q, and q sinh(q t), with their limits where q t -> 0 (a critically damped mode)
            shq = np.where(small, tau, np.sinh(qt) / np.where(small, 1.0, q))
            qsh = np.where(small, q * qt, q * np.sinh(qt))
            a = e * (a0 * ch + c * shq)
            b = e * (-0.5 * g * (a0 * ch + c * shq) + a0 * qsh + c * ch)
        return self.s * (self.U @ a.real), self.s * (self.U @ b.real)
