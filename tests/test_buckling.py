"""Buckling of a lone chain: xi_N from the discrete linear stability analysis, and LAMMPS
statics against it.

LAMMPS side: the two beams far apart (they never touch) are held at strains
0.2..0.8 eps_b under the push and relaxed by minimisation; the mean deflection
must follow the linear-theory amplification of the push, whose pole is eps_b.
The fitted pole, as a multiple of xi_N tau^2 (finite-strain corrected), must
be 1 within 2%.
"""
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize

import beadchain as bc
from beadchain.model import theory
from beadchain.engine.numerics import resolve
from beadchain.engine.quasistatic import QuasiStaticDriver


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
def test_lammps_lone_beam_buckles_at_xi_tau2(N):
    t, T = 0.03, 0.04
    scene = bc.Scene(t, T, N, 0.9, protocol=bc.Protocol(protocol="quasistatic"))
    num = resolve(scene)
    with tempfile.TemporaryDirectory() as tmp:
        drv = QuasiStaticDriver(scene, Path(tmp))
        rows = []
        try:
            for frac in np.linspace(0.2, 0.8, 5):
                drv.set_strain(frac * theory.buckling_strain(t, N))
                drv.relax()
                rows.append(drv.observe())
        finally:
            drv.close()
    rows = np.asarray(rows)
    eps = rows[:, 0]
    assert np.all(rows[:, 3] == 0), "the beams must not touch"
    for col, tau, force in ((1, t, num.push_thin), (2, T, -num.push_thick)):
        d = rows[:, col]
        assert np.all(np.diff(np.abs(d)) > 0), "deflection must grow toward buckling"

        def misfit(scale):
            pred = [theory.linear_deflection(tau, N, e / scale, force) for e in eps]
            return float(np.sum((np.asarray(pred) / d - 1.0) ** 2))

        fit = scipy.optimize.minimize_scalar(misfit, bounds=(0.7, 1.3), method="bounded", options=dict(xatol=1e-9))
        assert abs(fit.x - 1.0) < 0.02, f"N={N}, tau={tau}: eps_b measured / xi_N tau^2 = {fit.x:.4f}"
