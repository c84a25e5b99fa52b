"""LAMMPS forces of the rendered input against MODEL.md's formulas (beadchain.model.energy)."""
import numpy as np
import pytest

import beadchain as bc
from beadchain.model.energy import (BeamConstants, bending_force_single, chain_energy_forces, chain_positions,
                             contact_energy_forces, contact_stiffness)
from beadchain.engine.runner import lammps_forces

from conftest import kink


@pytest.mark.parametrize("delta", [1e-6, 1e-5, 1e-4, 1e-3])
def test_two_bead_hertz_force(delta):
    # N = 4 keeps diagonal neighbours out of contact: each thin bead touches exactly one thick bead
    s = bc.Scene(0.026, 0.072, 4, 0.5)
    rc = 0.5 * (s.t + s.T)
    kc = contact_stiffness(s.t, s.T, s.Ec)
    r_thick = chain_positions(4, 0.25)
    r_thin = chain_positions(4, 0.25 - rc + delta)
    f_thin, f_thick, ncontact = lammps_forces(s, r_thin, r_thick)
    expected = kc * delta**1.5
    assert ncontact == s.N + 3
    np.testing.assert_allclose(-f_thin[:, 0], expected, rtol=1e-6)
    np.testing.assert_allclose(f_thick[:, 0], expected, rtol=1e-6)
    assert np.all(np.abs(f_thin[:, 1]) <= 1e-12 * expected)


def test_hertz_constant_is_model_md():
    t, T, Ec = 0.026, 0.072, 1e4
    rstar = t * T / (2 * (t + T))
    assert contact_stiffness(t, T, Ec) == pytest.approx(4 / 3 * Ec * np.sqrt(rstar), rel=1e-15)


def test_beads_of_one_beam_never_interact():
    # thick beads (T = 0.08) overlap their neighbours heavily (l = 1/62); fold the chain so that
    # far-apart beads of the same beam overlap too: the force must be the chain's alone
    s = bc.Scene(0.03, 0.08, 62, 0.6)
    r_thick = chain_positions(62, 0.3)
    y = r_thick[:, 1]
    r_thick[:, 0] = 0.3 + 0.02 * np.sin(12 * np.pi * y)  # tight wiggle: beads of one beam overlap
    r_thin = chain_positions(62, -0.3)
    f_thin, f_thick, ncontact = lammps_forces(s, r_thin, r_thick)
    _, f_model = chain_energy_forces(r_thick, BeamConstants(s.T, s.N))
    assert ncontact == 0
    free = slice(2, s.N + 1)
    scale = np.abs(f_model[free]).max()
    np.testing.assert_allclose(f_thick[free], f_model[free], atol=1e-9 * scale)


@pytest.mark.parametrize("phi", [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 0.3, 0.5])
def test_bending_force_matches_model(phi):
    s = bc.Scene(0.026, 0.072, 4, 0.5)
    beam = BeamConstants(s.t, s.N)
    r = kink(s.N, -0.25, 2, phi)
    f_thin, _, _ = lammps_forces(s, r, chain_positions(s.N, 0.25))
    # analytic single-joint force kb*phi/l on the outer beads of the kink, perpendicular to the bonds
    _, f_joint = bending_force_single(phi, beam)
    scale = beam.kb * phi / beam.l
    k = 2 + 1
    # the kink's outer beads: rotate the joint frame (bonds along y here) to compare magnitudes
    assert np.linalg.norm(f_thin[k - 1]) == pytest.approx(np.linalg.norm(f_joint[0]), rel=1e-6)
    assert np.linalg.norm(f_thin[k + 1]) == pytest.approx(np.linalg.norm(f_joint[2]), rel=1e-6)
    _, f_model = chain_energy_forces(r, beam)
    np.testing.assert_allclose(f_thin, f_model, atol=1e-6 * scale)


def test_full_force_field_random_configuration():
    rng = np.random.default_rng(7)
    s = bc.Scene(0.026, 0.072, 62, 0.05)
    r_thin = chain_positions(62, -0.025) + np.column_stack([rng.normal(0, 3e-3, 65), rng.normal(0, 1e-4, 65)])
    r_thick = chain_positions(62, 0.025) + np.column_stack([rng.normal(0, 3e-3, 65), rng.normal(0, 1e-4, 65)])
    f_thin, f_thick, ncontact = lammps_forces(s, r_thin, r_thick)
    _, fm_thin = chain_energy_forces(r_thin, BeamConstants(s.t, s.N))
    _, fm_thick = chain_energy_forces(r_thick, BeamConstants(s.T, s.N))
    _, fc_thin, fc_thick = contact_energy_forces(r_thin, r_thick, s.t, s.T, s.Ec)
    assert ncontact > 0  # some beads overlap by construction
    for got, want in ((f_thin, fm_thin + fc_thin), (f_thick, fm_thick + fc_thick)):
        scale = np.abs(want).max()
        np.testing.assert_allclose(got, want, atol=1e-9 * scale)


def test_table_lookup_stays_inside_at_180_degrees():
    """A straight triplet (theta = pi exactly) must not read past LAMMPS's angle table."""
    import math

    from beadchain.engine.inputs import TABLE_POINTS

    n = TABLE_POINTS
    invdelta = 1.0 / (math.pi / (n - 1))
    assert int(math.pi * invdelta) <= n - 2
    # and a perfectly straight chain gets exactly zero bending force, finite everywhere
    s = bc.Scene(0.026, 0.072, 4, 0.5)
    f_thin, f_thick, _ = lammps_forces(s, chain_positions(4, -0.25), chain_positions(4, 0.25))
    assert np.all(np.isfinite(f_thin)) and np.all(np.abs(f_thin) < 1e-15)


@pytest.mark.parametrize("N", [4, 62])
def test_imperfection_force_is_odd_in_y_and_of_the_stated_size(N):
    """Straight unstrained beams far apart feel no force but the imperfection's:
    f_x = imperfection * F_1(tau) * 2 y0 on every free node (F_1: the uniform force per node that
    bends the beam by tau; y0 the node's place along the unstrained beam), zero on the clamp pairs,
    nothing along y.  The force is fixed per node: both beams moved rigidly along y by 0.1 (no
    bond or bending force) feel the same forces, still odd in y0."""
    from beadchain.model import theory

    imp = 3e-4
    s = bc.Scene(0.02, 0.05, N, 0.5, protocol=bc.Protocol(imperfection=imp))
    r_thin, r_thick = chain_positions(N, -0.25), chain_positions(N, 0.25)
    f_thin, f_thick, n = lammps_forces(s, r_thin, r_thick, imperfection=True)
    moved = [r + np.array([0.0, 0.1]) for r in (r_thin, r_thick)]
    g_thin, g_thick, _ = lammps_forces(s, *moved, imperfection=True)
    np.testing.assert_allclose(g_thin, f_thin, rtol=1e-9, atol=1e-4 * abs(f_thin).max())  # bond round-off: 1e-17
    np.testing.assert_allclose(g_thick, f_thick, rtol=1e-9, atol=1e-4 * abs(f_thick).max())
    assert n == 0
    for f, r, tau in ((f_thin, r_thin, s.t), (f_thick, r_thick, s.T)):
        expect = imp * theory.push_per_node(tau, N, tau) * 2.0 * r[:, 1]
        expect[[0, 1, -2, -1]] = 0.0  # clamp pairs carry no load
        np.testing.assert_allclose(f[:, 0], expect, rtol=1e-6, atol=1e-4 * abs(expect).max())
        np.testing.assert_allclose(f[:, 1], 0.0, atol=1e-4 * abs(expect).max())  # bond round-off: 1e-16
        np.testing.assert_allclose(f[2:-2, 0], -f[2:-2, 0][::-1], rtol=1e-6, atol=1e-4 * abs(expect).max())  # odd in y


def test_n2_input_has_no_imperfection_fix():
    """At N = 2 the one free node sits at y0 = 0, where the imperfection's force c (2 y0) is zero:
    the input leaves the fix out (it would cost time and add nothing); N = 4 carries it."""
    from beadchain.engine.inputs import render

    files = {"input": "in", "data": "d", "table": "tb", "series": "s"}
    assert "efield" not in render(bc.Scene(0.026, 0.072, 2, 0.12), files)["input"]
    assert "efield" in render(bc.Scene(0.026, 0.072, 4, 0.12), files)["input"]
    assert "efield" not in render(bc.Scene(0.026, 0.072, 4, 0.12, protocol=bc.Protocol(imperfection=0.0)), files)["input"]
