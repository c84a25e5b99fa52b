"""Buckling of a lone chain: xi_N from the discrete linear stability analysis, and LAMMPS
against it (the smallest eigenvalue of the Hessian of LAMMPS's forces crosses zero there)."""
import math

import pytest

import beadchain as bc
from beadchain.model import theory
from beadchain.engine.numerics import resolve
from beadchain.engine.continuation import ApproachPath, Settings


def test_xi2_is_exactly_one():
    assert theory.xi(2) == pytest.approx(1.0, abs=1e-14)


def test_xi_converges_to_continuum():
    values = [theory.xi(n) for n in (2, 4, 8, 62, 200, 500, 1000)]
    assert all(a < b for a, b in zip(values, values[1:]))
    # the error falls as 1/N: Richardson extrapolation of N = 500, 1000 reaches pi^2/3
    assert 2 * values[-1] - values[-2] == pytest.approx(math.pi**2 / 3, rel=1e-4)


def test_xi_bellini_closed_form():
    # N = 2: one free node; A^T A = 6, B^T B = 2 -> mu = 3 -> xi = 3 * 4 / 12 = 1
    # N = 3 by hand: A^T A = [[6,-4],[-4,6]], B^T B = [[2,-1],[-1,2]]; the symmetric mode
    # u1 = u2 gives mu = 2/1 (the antisymmetric 10/3) -> xi = 2 * 9 / 12 = 3/2
    assert theory.xi(3) == pytest.approx(1.5, rel=1e-12)


@pytest.mark.parametrize("N", [2, 4, 62])
def test_lammps_lone_beam_loses_stability_at_xi_tau2(N):
    """The continuation's own stability test on LAMMPS's Hessian: the straight chain's smallest
    eigenvalue crosses zero where eps_b (1 - eps_b) = xi_N tau^2, to 1e-6 relative, for both beams
    (the finite-strain form of MODEL.md's eps_b = xi_N tau^2; xi_N from the generalised eigenproblem
    of theory.xi, computed without LAMMPS)."""
    t, T = 0.03, 0.04
    scene = bc.Scene(t, T, N, 0.9, protocol=bc.Protocol(protocol="quasistatic"))
    num = resolve(scene)
    path = ApproachPath(scene, num, Settings.of(scene, num))
    try:
        for beam, tau in (("thin", t), ("thick", T)):
            eb = path.eb[beam]
            assert eb * (1.0 - eb) == pytest.approx(theory.xi(N) * tau**2, rel=1e-6), (N, beam)
    finally:
        path.ff.close()
