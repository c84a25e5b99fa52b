"""Linear theory of the discrete chain: buckling strain, frequencies, Bellini truss.

Everything here is computed from MODEL.md's constants, not quoted.

Buckling of a lone clamped chain.  Lateral displacements u_1..u_{N-1} of the
free nodes (the end nodes and clamp beads do not move sideways).  Turning
angles are phi_j = (u_{j+1} - 2 u_j + u_{j-1}) / l for j = 0..N, so the bending
energy is (k_b / 2 l^2) ||A u||^2 with A the (N+1) x (N-1) second-difference
matrix.  A compressive force P in the segments adds -(P / 2 l) ||B u||^2, with B
the N x (N-1) first-difference matrix.  The straight chain is stable while
k_b/l^2 A^T A - P/l B^T B is positive definite; the first P at which it fails
is P_b = (k_b / l) mu_min, mu_min the smallest generalised eigenvalue of
(A^T A, B^T B).  With P = k_s l eps = tau eps, eps_b = mu_min tau^2 / (12 l^2),
so xi_N = mu_min N^2 / 12 (to leading order in tau^2; at finite strain the
segments are shorter, l -> l (1 - eps), and eps_b (1 - eps_b) = xi_N tau^2).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.optimize

from .energy import BeamConstants, contact_stiffness


def _difference_matrices(N: int):
    n = N - 1
    A = np.zeros((N + 1, n))
    for j in range(N + 1):  # phi_j uses u_{j-1}, u_j, u_{j+1}; u_0 = u_N = 0
        for k, c in ((j - 1, 1.0), (j, -2.0), (j + 1, 1.0)):
            if 1 <= k <= N - 1:
                A[j, k - 1] += c
    B = np.zeros((N, n))
    for s in range(N):  # segment s joins nodes s and s+1
        if 1 <= s + 1 <= N - 1:
            B[s, s] += 1.0
        if 1 <= s <= N - 1:
            B[s, s - 1] -= 1.0
    return A, B


@lru_cache(maxsize=None)
def xi(N: int) -> float:
    """xi_N: the lone clamped chain buckles at eps_b = xi_N tau^2 (leading order)."""
    if N < 2:
        raise ValueError("N must be >= 2")
    A, B = _difference_matrices(N)
    mu = scipy.linalg.eigh(A.T @ A, B.T @ B, eigvals_only=True)
    return float(mu[0] * N * N / 12.0)


def clamped_modes(N: int):
    """Lowest symmetric and antisymmetric buckling modes of the clamped chain (unit vectors
    over the free nodes 1..N-1), from the generalised eigenproblem (A^T A, B^T B)."""
    A, B = _difference_matrices(N)
    _, vecs = scipy.linalg.eigh(A.T @ A, B.T @ B)
    sym = anti = None
    for v in vecs.T:
        v = v / np.linalg.norm(v)
        mirror = v[::-1]
        if sym is None and np.allclose(mirror, v, atol=1e-8):
            sym = v if v.sum() > 0 else -v
        elif anti is None and np.allclose(mirror, -v, atol=1e-8):
            anti = v if v[0] > 0 else -v
        if sym is not None and anti is not None:
            break
    return sym, anti


def buckling_strain(tau: float, N: int, exact: bool = True) -> float:
    """eps_b of a lone chain: xi_N tau^2, or with exact=True the root of eps (1 - eps) = xi_N tau^2."""
    x = xi(N) * tau * tau
    if not exact:
        return x
    if x >= 0.25:
        return 0.5
    return 0.5 * (1.0 - math.sqrt(1.0 - 4.0 * x))


@lru_cache(maxsize=256)
def bending_omegas(tau: float, N: int) -> np.ndarray:
    """Angular frequencies of the straight, unstrained chain's lateral (bending) modes (read-only)."""
    om = np.sqrt(np.linalg.eigvalsh(lateral_stiffness(tau, N)) / BeamConstants(tau, N).mass)
    om.flags.writeable = False
    return om


def lateral_stiffness(tau: float, N: int, eps: float = 0.0) -> np.ndarray:
    """Lateral stiffness matrix of the free nodes of a lone chain at strain eps (linear theory).

    Bending k_b/l_c^2 A^T A minus the geometric stiffness (P/l_c) B^T B of the axial
    force P = tau eps, with the compressed segment length l_c = l (1 - eps).
    """
    beam = BeamConstants(tau, N)
    A, B = _difference_matrices(N)
    lc = beam.l * (1.0 - eps)
    return beam.kb / lc**2 * (A.T @ A) - tau * eps / lc * (B.T @ B)


def push_per_node(tau: float, N: int, deflection: float) -> float:
    """Uniform lateral force per free node that bends the unstrained chain by a mean ``deflection``."""
    n = N - 1
    u = np.linalg.solve(lateral_stiffness(tau, N), np.ones(n))
    return deflection / float(np.mean(u))


def linear_deflection(tau: float, N: int, eps: float, force_per_node: float) -> float:
    """Mean lateral deflection of a lone chain under a uniform lateral force, linear theory."""
    u = np.linalg.solve(lateral_stiffness(tau, N, eps), np.full(N - 1, force_per_node))
    return float(np.mean(u))


def stretch_omega_max(tau: float, N: int) -> float:
    """Highest axial (stretching) frequency of the chain with clamped end nodes."""
    beam = BeamConstants(tau, N)
    # tridiagonal k_s (2, -1) over N-1 free nodes: top eigenvalue k_s (2 + 2 cos(pi/N))
    return math.sqrt(beam.ks / beam.mass * (2.0 + 2.0 * math.cos(math.pi / N)))


def contact_omega(t: float, T: float, N: int, Ec: float, force: float) -> float:
    """Frequency of a thin-thick bead pair vibrating in Hertz contact under ``force``.

    The contact stiffness at the overlap where k_c delta^(3/2) = force is
    (3/2) k_c delta^(1/2); the pair's reduced mass is m_t m_T / (m_t + m_T).
    """
    kc = contact_stiffness(t, T, Ec)
    delta = (force / kc) ** (2.0 / 3.0)
    k_eff = 1.5 * kc * math.sqrt(delta)
    mt, mT = BeamConstants(t, N).mass, BeamConstants(T, N).mass
    return math.sqrt(k_eff * (1.0 / mt + 1.0 / mT))


def expected_contact_force(T: float) -> float:
    """Upper estimate of a single bead-pair contact force: 100 E I_T / L^2 with I_T = T^3/12.

    The transverse force that snaps a clamped buckled beam is of order
    tens of E I / L^2 (Pandey et al. 2014); 100 E I / L^2 on one bead pair
    covers the snap of the thick beam and the impact after it.
    """
    return 100.0 * T**3 / 12.0


# ----------------------------------------------------------------------------
# Bellini truss (N = 2) leading-order predictions
# ----------------------------------------------------------------------------

def bellini_dstar(t: float, T: float, xi_value: float = 1.0) -> float:
    """Leading-order D* = (t + T)(1/2 + sqrt(xi/2)) (MODEL.md, Bellini-truss pair)."""
    return (t + T) * (0.5 + math.sqrt(xi_value / 2.0))


def bellini_eps_star(t: float, T: float, xi_value: float = 1.0) -> float:
    """Leading-order strain of the pitchfork, eps* = xi (t + T)^2."""
    return xi_value * (t + T) ** 2


# ----------------------------------------------------------------------------
# The Bellini-truss pair through the discriminant of its quartic energy
# ----------------------------------------------------------------------------
#
# A lone N = 2 chain with free-node deflection u has, to leading order in u and
# eps (stiff stretching), the energy E = 2 tau [u^4 + (xi tau^2 - eps) u^2]
# (for MODEL.md's constants xi = 1; other constants give other xi).  In contact
# the two free nodes keep u - w = g = D - (t+T)/2; with the pair's mean
# position m, u = m + g/2, w = m - g/2, the pair's energy is a quartic in m and
# its equilibria are the roots of the cubic E'(m).  Written as a depressed cubic
# y^3 + p y + q (m = y - c2/(3 c3)), the number of equilibria changes where the
# discriminant 4p^3 + 27q^2 vanishes (a saddle-node: the snap), and the
# pitchfork at which thick-snaps turns into thin-snaps is p = q = 0.

def bellini_cubic(t: float, T: float, D: float, eps: float, xi_value: float = 1.0):
    """Coefficients (c3, c2, c1, c0) of E'(m) for the Bellini-truss pair in contact."""
    A, B = 2.0 * t, 2.0 * T
    h = 0.5 * (D - 0.5 * (t + T))
    at, aT = xi_value * t * t - eps, xi_value * T * T - eps
    c3 = 4.0 * (A + B)
    c2 = 12.0 * (A - B) * h
    c1 = 12.0 * (A + B) * h * h + 2.0 * (A * at + B * aT)
    c0 = 4.0 * (A - B) * h**3 + 2.0 * h * (A * at - B * aT)
    return c3, c2, c1, c0


def depressed_pq(c3, c2, c1, c0):
    """p, q of the depressed cubic y^3 + p y + q equivalent to c3 m^3 + c2 m^2 + c1 m + c0."""
    a, b, c = c2 / c3, c1 / c3, c0 / c3
    p = b - a * a / 3.0
    q = 2.0 * a**3 / 27.0 - a * b / 3.0 + c
    return p, q


def bellini_discriminant(t: float, T: float, D: float, eps: float, xi_value: float = 1.0) -> float:
    """4 p^3 + 27 q^2 of the pair's equilibrium cubic (< 0: three equilibria, > 0: one)."""
    p, q = depressed_pq(*bellini_cubic(t, T, D, eps, xi_value))
    return 4.0 * p**3 + 27.0 * q * q


def bellini_pitchfork(t: float, T: float, xi_value: float = 1.0):
    """(D*, eps*) where p = q = 0, solved numerically from the cubic (not from the closed form).

    p is linear in eps, so p = 0 gives eps(D); q(D, eps(D)) = 0 is then a 1D root in D.
    """
    s = t + T

    def eps_on_p0(D):
        p0, _ = depressed_pq(*bellini_cubic(t, T, D, 0.0, xi_value))
        p1, _ = depressed_pq(*bellini_cubic(t, T, D, 1.0, xi_value))
        return -p0 / (p1 - p0)

    def q_of(D):
        return depressed_pq(*bellini_cubic(t, T, D, eps_on_p0(D), xi_value))[1]

    # the closed form puts it at s (1/2 + sqrt(xi/2)): the scan covers twice that distance from
    # the overlap (t+T)/2, finely spaced near it (small xi) and out to 4 s at least
    reach = max(3.5, 4.0 * math.sqrt(xi_value / 2.0))
    grid = 0.5 * s + s * np.geomspace(1e-9 * max(1e-3, min(1.0, xi_value)), reach, 800)
    vals = [q_of(D) for D in grid]
    for a, b, fa, fb in zip(grid, grid[1:], vals, vals[1:]):
        if fa == 0.0:
            return float(a), float(eps_on_p0(a))
        if fa * fb < 0:
            D = scipy.optimize.brentq(q_of, a, b, xtol=1e-15 * s, rtol=1e-15)
            return float(D), float(eps_on_p0(D))
    raise RuntimeError(f"no pitchfork (p = q = 0) found for D in ((t+T)/2, (t+T)(1/2 + {reach:.3g}))")


def summary(N: int, t: float | None = None, T: float | None = None, xi_value: float | None = None) -> dict:
    """What ``beadchain theory`` prints: xi_N and, given t and T, the buckling strains and the
    Bellini-truss pair from the closed form and from the discriminant.  Bad values raise
    ParameterError naming the parameter and its range."""
    from ..errors import ParameterError
    from .scene import N_MAX, Scene

    if isinstance(N, bool) or not isinstance(N, int) or not 2 <= N <= N_MAX:
        raise ParameterError("N", N, f"must be an integer in [2, {N_MAX}]")
    if xi_value is not None and not (0 < xi_value < 100):
        raise ParameterError("xi", xi_value, "must be in (0, 100)")
    if (t is None) != (T is None):
        raise ParameterError("t" if t is None else "T", None, "give both --t and --T, or neither")
    x = xi(N) if xi_value is None else xi_value
    out = {"N": N, "xi_N": xi(N), "xi_used": x, "pi2_over_3": math.pi**2 / 3, "bellini_lambda": 0.5 + (x / 2) ** 0.5}
    if t is not None and T is not None:
        Scene(t=t, T=T, N=N, D=t + T)  # validates t and T
        d_num, e_num = bellini_pitchfork(t, T, x)
        out.update(
            eps_b_thin=buckling_strain(t, N), eps_b_thick=buckling_strain(T, N),
            bellini_dstar=bellini_dstar(t, T, x), bellini_eps_star=bellini_eps_star(t, T, x),
            discriminant_dstar=d_num, discriminant_eps_star=e_num, discriminant_lambda=d_num / (t + T),
        )
    return out
