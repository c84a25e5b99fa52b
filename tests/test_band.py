"""The pair's Hessian as a band matrix (beadchain.engine.band): the band holds every entry of
LAMMPS's Hessian, in contact and out, and its factorisations, solves and smallest eigenvalue
are the dense routines' to round-off."""
import tempfile
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import beadchain as bc
from beadchain.engine import band
from beadchain.engine.continuation import Stiffness
from beadchain.engine.forcefield import LammpsForceField
from beadchain.engine.numerics import resolve
from test_continuation import _touching_state

QS = bc.Protocol(protocol="quasistatic")


def _hessians(N, D, states):
    scene = bc.Scene(0.02, 0.03, N, D, protocol=QS)
    with tempfile.TemporaryDirectory() as tmp:
        ff = LammpsForceField(scene, Path(tmp), resolve(scene))
        try:
            out = []
            for eps, depth in states:
                ff.set_strain(eps)
                q = _touching_state(ff, eps, depth) if depth > 0 else ff.q_straight(eps)
                assert (len(ff.contact_pairs(q)) > 0) == (depth > 0)
                out.append(ff.hessian(q, 1e-6 * scene.t))
        finally:
            ff.close()
    return out


def _same_solve(H, x, rhs):
    """x solves H x = rhs to round-off (a residual below 1e-13 of |H| |x|), and so agrees with the
    dense solve within what H's condition number allows (at N = 128 it is near 1e7)."""
    scale = np.max(np.abs(H)) * np.max(np.abs(x))
    assert np.max(np.abs(H @ x - rhs)) < 1e-13 * scale
    ref = np.linalg.solve(H, rhs)
    assert np.max(np.abs(x - ref)) < 100 * np.linalg.cond(H) * np.finfo(float).eps * np.max(np.abs(ref))


def _outside(H, b):
    """The largest entry of H outside b's band, in b's order."""
    Hp = H[np.ix_(b.perm, b.perm)]
    i, j = np.indices(Hp.shape)
    return float(np.max(np.abs(np.where(np.abs(i - j) > b.width, Hp, 0.0))))


@pytest.mark.parametrize("N", [62, 128])
def test_the_band_holds_lammps_hessian_and_solves_as_the_dense_routines(N):
    """Straight (stable and, past its buckling strain, not), and in contact shallow and deep:
    the band holds every non-zero entry; Cholesky succeeds exactly where the dense one does;
    solves (one vector and a block, Cholesky and LU) and the smallest eigenvalue agree with the
    dense routines to 1e-10 relative."""
    rng = np.random.default_rng(N)
    eb = 0.02 ** 2 * np.pi ** 2 / 12  # about the thin beam's buckling strain
    for H in _hessians(N, 0.07, [(0.5 * eb, 0.0), (1.5 * eb, 0.0), (0.004, 2e-4), (0.004, 5e-3)]):
        b = band.of(H)
        assert b is not None and b.width < 0.125 * len(H)
        assert _outside(H, b) == 0.0
        K = Stiffness(H)
        try:
            scipy.linalg.cho_factor(H)
            dense_stable = True
        except np.linalg.LinAlgError:
            dense_stable = False
        assert K.stable == dense_stable
        f = rng.standard_normal(len(H))
        F = rng.standard_normal((len(H), 3))
        for rhs in (f, F):
            _same_solve(H, K.solve(rhs), rhs)
        lam = scipy.linalg.eigvalsh(H, subset_by_index=[0, 0])[0]
        assert abs(K.lowest() - lam) < 1e-10 * np.max(np.abs(np.diag(H)))


def test_a_coupling_outside_the_band_widens_it_or_leaves_the_matrix_dense():
    """A contact that couples nodes far apart along the beams is never dropped: the band widens
    to hold it, and where it would be wider than MAX_FRACTION of the matrix the dense routines
    take over."""
    H = _hessians(62, 0.07, [(0.004, 2e-4)])[0]
    n = len(H)
    base = band.of(H).width
    perm = band.interleaved(n)
    pos = np.empty(n, dtype=int)
    pos[perm] = np.arange(n)
    for far, widened in ((6, True), (40, False)):
        G = H.copy()
        i, j = 2 * 10, n // 2 + 2 * (10 + far)  # thin node 11's x, thick node 11 + far's x
        G[i, j] = G[j, i] = 1e-3 * H[i, i]
        b = band.of(G)
        if widened:
            assert b is not None and b.width == max(base, abs(pos[i] - pos[j]))
            assert _outside(G, b) == 0.0
            _same_solve(G, Stiffness(G).solve(np.ones(n)), np.ones(n))
        else:
            assert b is None
            _same_solve(G, Stiffness(G).solve(np.ones(n)), np.ones(n))


def test_small_or_unpaired_matrices_stay_dense():
    assert band.of(np.eye(12)) is None  # N = 4
    assert band.of(np.eye(98)) is None  # not two chains of (x, y) nodes
    with pytest.raises(ValueError):
        band.interleaved(98)
    assert list(band.interleaved(8)) == [0, 1, 4, 5, 2, 3, 6, 7]


def test_the_softest_eigenpairs_from_the_band_are_the_dense_ones_at_N128():
    """Above band.EIGEN_MIN_SIZE the softest eigenpairs (the step-off's modes, the saddle-free
    step's negative ones) come from the band: on LAMMPS's Hessians at N = 128, stable, unstable
    and in contact, the eigenvalues equal the dense routine's to 1e-12 of the diagonal, the
    vectors are orthonormal eigenvectors to round-off and span the dense ones, and the saddle-free
    step equals the dense one within |H|'s conditioning."""
    from beadchain.engine.continuation import absolute_solve

    eb = 0.02 ** 2 * np.pi ** 2 / 12
    rng = np.random.default_rng(5)
    unstable = 0
    for H in _hessians(128, 0.07, [(0.5 * eb, 0.0), (1.5 * eb, 0.0), (0.004, 5e-3)]):
        assert len(H) >= band.EIGEN_MIN_SIZE
        K = Stiffness(H)
        scale = np.max(np.abs(np.diag(H)))
        w, V = K.eigenpairs(8)
        w_d, V_d = scipy.linalg.eigh(H, subset_by_index=[0, 7])
        assert np.max(np.abs(w - w_d)) < 1e-12 * scale
        assert np.max(np.abs(V.T @ V - np.eye(8))) < 1e-12
        assert np.max(np.abs(H @ V - V * w)) < 1e-13 * scale
        assert np.max(np.abs(np.abs(V.T @ V_d) - np.eye(8))) < 1e-6
        if not K.stable:
            f = rng.standard_normal(len(H))
            _, _, dq = absolute_solve(H, f, K=K)
            _, _, ref = absolute_solve(H, f)
            assert np.max(np.abs(dq - ref)) < 1e-7 * np.max(np.abs(ref))
            unstable += 1
    assert unstable == 1  # the straight pair past the thin beam's buckling
