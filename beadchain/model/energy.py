"""MODEL.md in numbers: spring constants, masses, and the energy and forces.

This module is the single Python statement of the bead-chain energy.  The LAMMPS
input is built from the constants here, and the tests hold LAMMPS's forces
against the formulas here (which are written straight from MODEL.md, without
LAMMPS).

Units: L = E = rho = w = 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BeamConstants:
    """Constants of one chain of thickness ``tau`` with ``N`` segments."""

    tau: float
    N: int

    @property
    def l(self) -> float:  # segment length
        return 1.0 / self.N

    @property
    def ks(self) -> float:  # stretching spring, E*w*tau/l
        return self.tau / self.l

    @property
    def kb(self) -> float:  # bending spring, E*w*tau^3/(12 l)
        return self.tau**3 / (12.0 * self.l)

    @property
    def mass(self) -> float:  # mass of a free node, rho*w*tau*l
        return self.tau * self.l

    @property
    def radius(self) -> float:  # contact disc radius
        return 0.5 * self.tau


def contact_stiffness(t: float, T: float, Ec: float) -> float:
    """Hertz constant k_c = (4/3) E_c sqrt(R*), R* = t T / (2 (t + T))."""
    rstar = t * T / (2.0 * (t + T))
    return 4.0 / 3.0 * Ec * math.sqrt(rstar)


def chain_positions(N: int, x0: float, eps: float = 0.0) -> np.ndarray:
    """Bead positions j = -1..N+1 of a straight chain at x = x0 under strain eps.

    The end pairs sit at their driven places (bottom shifted by +eps/2, top by
    -eps/2); free nodes are spaced uniformly in between.  Shape (N+3, 2).
    """
    j = np.arange(-1, N + 2)
    y = -0.5 + j / N
    # uniform compression of the segment between the end nodes, rigid end pairs
    y = np.where(j <= 0, y + eps / 2, np.where(j >= N, y - eps / 2, -0.5 + eps / 2 + j * (1.0 - eps) / N))
    return np.column_stack([np.full(N + 3, x0, dtype=float), y])


# ----------------------------------------------------------------------------
# energy and forces of MODEL.md, for checks against LAMMPS
# ----------------------------------------------------------------------------

def _perp_over_sq(w: np.ndarray) -> np.ndarray:
    return np.column_stack([-w[:, 1], w[:, 0]]) / np.sum(w * w, axis=1)[:, None]


def turning_angles(r: np.ndarray) -> np.ndarray:
    """Signed turning angle at every interior bead of the polyline r (shape (n, 2))."""
    u = r[1:-1] - r[:-2]
    v = r[2:] - r[1:-1]
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    dot = np.sum(u * v, axis=1)
    return np.arctan2(cross, dot)


def chain_energy_forces(r: np.ndarray, beam: BeamConstants):
    """Stretching + bending energy of one chain (all N+3 beads) and the force on each bead."""
    f = np.zeros_like(r)
    seg = r[1:] - r[:-1]
    length = np.linalg.norm(seg, axis=1)
    ext = length - beam.l
    e_s = 0.5 * beam.ks * np.sum(ext**2)
    fs = (beam.ks * ext / length)[:, None] * seg  # pulls bead i+1 back toward i when stretched
    f[:-1] += fs
    f[1:] -= fs
    phi = turning_angles(r)
    e_b = 0.5 * beam.kb * np.sum(phi**2)
    u = r[1:-1] - r[:-2]
    v = r[2:] - r[1:-1]
    gu = _perp_over_sq(u)
    gv = _perp_over_sq(v)
    c = (beam.kb * phi)[:, None]
    # dphi/da = gu, dphi/dc = gv, dphi/db = -(gu + gv); F = -kb phi dphi/dr
    f[:-2] -= c * gu
    f[2:] -= c * gv
    f[1:-1] += c * (gu + gv)
    return e_s + e_b, f


def bending_force_single(phi: float, beam: BeamConstants):
    """Analytic forces on the three beads of a single bent joint, bond lengths l.

    Beads a = (-l, 0), b = (0, 0), c = l (cos phi, sin phi).  Returns (positions, forces).
    """
    l = beam.l
    r = np.array([[-l, 0.0], [0.0, 0.0], [l * math.cos(phi), l * math.sin(phi)]])
    # |dphi/da| = |dphi/dc| = 1/l, perpendicular to the bonds
    fa = beam.kb * phi / l * np.array([0.0, -1.0])
    fc = beam.kb * phi / l * np.array([math.sin(phi), -math.cos(phi)])
    fb = -(fa + fc)
    return r, np.array([fa, fb, fc])


def hertz_force(delta: float, kc: float) -> float:
    """Magnitude of the Hertz contact force k_c delta^(3/2) (0 for delta <= 0)."""
    return kc * delta**1.5 if delta > 0 else 0.0


def contact_energy_forces(r_thin: np.ndarray, r_thick: np.ndarray, t: float, T: float, Ec: float):
    """Hertz energy and forces between every thin bead and every thick bead."""
    kc = contact_stiffness(t, T, Ec)
    rc = 0.5 * (t + T)
    d = r_thin[:, None, :] - r_thick[None, :, :]
    dist = np.linalg.norm(d, axis=2)
    delta = np.clip(rc - dist, 0.0, None)
    e = 0.4 * kc * np.sum(delta**2.5)
    mag = kc * delta**1.5
    with np.errstate(invalid="ignore", divide="ignore"):
        fvec = np.where(dist[..., None] > 0, mag[..., None] * d / dist[..., None], 0.0)
    return e, fvec.sum(axis=1), -fvec.sum(axis=0)
