"""Bellini-truss theory: closed form against the discriminant route, computed here."""
import math

import pytest
from click.testing import CliRunner

from beadchain.model import theory
from beadchain.cli import main


@pytest.mark.parametrize("xi", [1.0, 0.75, 1.8426])
@pytest.mark.parametrize("t,T", [(0.026, 0.072), (0.01, 0.03)])
def test_discriminant_route_gives_closed_form(t, T, xi):
    D, eps = theory.bellini_pitchfork(t, T, xi)
    assert D == pytest.approx((t + T) * (0.5 + math.sqrt(xi / 2)), rel=1e-10)
    assert eps == pytest.approx(xi * (t + T) ** 2, rel=1e-9)


def test_xi_three_quarters_is_1112_not_10625():
    lam = theory.bellini_pitchfork(0.026, 0.072, 0.75)[0] / 0.098
    assert lam == pytest.approx(1.1124, abs=1e-4)
    assert abs(lam - 1.0625) > 0.04


def test_discriminant_sign_counts_equilibria():
    t, T = 0.026, 0.072
    D, eps = theory.bellini_pitchfork(t, T)
    # below eps* at D*: one equilibrium of the pair; past it: three (the pitchfork)
    assert theory.bellini_discriminant(t, T, D, 0.9 * eps) > 0
    assert theory.bellini_discriminant(t, T, D, 1.1 * eps) < 0


def test_quartic_matches_model_energy_for_n2():
    """The reduced energy 2 tau [u^4 + (tau^2 - eps) u^2] is MODEL.md's N = 2 energy to leading order."""
    from beadchain.model.energy import BeamConstants, chain_energy_forces, chain_positions

    tau, eps = 0.03, 0.002
    beam = BeamConstants(tau, 2)
    r0 = chain_positions(2, 0.0, eps)
    e0, _ = chain_energy_forces(r0, beam)
    for u in (0.005, 0.01, 0.02):
        r = r0.copy()
        r[2, 0] = u
        e, _ = chain_energy_forces(r, beam)
        reduced = 2 * tau * (u**4 + (tau**2 - eps) * u**2)
        assert e - e0 == pytest.approx(reduced, rel=0.05)


def test_theory_cli():
    res = CliRunner().invoke(main, ["theory", "--N", "2", "--t", "0.026", "--T", "0.072"])
    assert res.exit_code == 0, res.output
    assert "discriminant_lambda" in res.output and "1.20711" in res.output
