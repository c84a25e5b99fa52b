"""The quasi-static protocol (beadchain.engine.continuation): LAMMPS as a force engine, checked
against MODEL.md's energy in beadchain.model.energy, and its outcomes and D* against the theory
and the dynamic protocol's converged references (data/results/regimes.csv)."""
import contextlib
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import beadchain as bc
from beadchain.cli import main
from beadchain.engine.continuation import ContinuationRun
from beadchain.engine.forcefield import LammpsForceField
from beadchain.engine.numerics import resolve
from beadchain.model import theory
from beadchain.model.energy import BeamConstants, chain_energy_forces, contact_energy_forces
from conftest import regime_reference

QS = bc.Protocol(protocol="quasistatic")


def _touching_state(ff, eps, depth):
    """Both chains bowed toward each other (thin to +x, thick to -x) so that their middle beads
    overlap by about ``depth``, at strain eps: free coordinates."""
    s = ff.scene
    q = ff.q_straight(eps).reshape(-1, 2).copy()
    n = s.N - 1
    j = np.arange(1, s.N)
    shape = np.sin(np.pi * j / s.N) ** 2
    gap = s.D - 0.5 * (s.t + s.T)
    q[:n, 0] += (0.5 * gap + 0.5 * depth) * shape
    q[n:, 0] -= (0.5 * gap + 0.5 * depth) * shape
    return q.ravel()


def _model_forces(scene, full):
    """Forces of MODEL.md's energy (beadchain.model.energy, no LAMMPS) on every bead."""
    per = scene.N + 3
    _, f1 = chain_energy_forces(full[:per], BeamConstants(scene.t, scene.N))
    _, f2 = chain_energy_forces(full[per:], BeamConstants(scene.T, scene.N))
    _, c1, c2 = contact_energy_forces(full[:per], full[per:], scene.t, scene.T, scene.Ec)
    return np.vstack([f1 + c1, f2 + c2])


@pytest.mark.parametrize("N", [4, 62])
def test_lammps_hessian_equals_the_model_energys_with_contacts(N):
    """The Hessian of the free coordinates from coloured central differences of LAMMPS forces
    equals the one from MODEL.md's forces in beadchain.model.energy (central differences of
    each coordinate in turn, no colouring), with beads of the two beams in contact: to 1e-6 of
    its largest entry (the bending remainder is a spline table in LAMMPS), and the forces to 1e-9."""
    scene = bc.Scene(0.02, 0.03, N, 0.07, protocol=QS)
    num = resolve(scene)
    with tempfile.TemporaryDirectory() as tmp:
        ff = LammpsForceField(scene, Path(tmp), num)
        try:
            eps = 0.004
            ff.set_strain(eps)
            q = _touching_state(ff, eps, depth=2e-4)
            assert len(ff.contact_pairs(q)) > 0, "the state must have beads in contact"
            f_lmp = ff.forces(q)
            H_lmp = ff.hessian(q, 1e-6 * scene.t)
            full = ff.positions(q)
        finally:
            ff.close()
    free = ff.free_ids
    f_model = _model_forces(scene, full)[free].ravel()
    assert np.max(np.abs(f_lmp - f_model)) < 1e-9 * np.max(np.abs(f_model))
    h = 1e-6 * scene.t
    H_model = np.zeros_like(H_lmp)
    for k in range(len(q)):
        for sign in (1.0, -1.0):
            x = full.copy()
            x[free[k // 2], k % 2] += sign * h
            H_model[:, k] -= sign * _model_forces(scene, x)[free].ravel() / (2 * h)
    H_model = 0.5 * (H_model + H_model.T)
    scale = np.max(np.abs(H_model))
    assert np.max(np.abs(H_lmp - H_model)) < 1e-6 * scale
    # the contact block is there: thin-thick entries are not all zero
    n = len(q) // 2
    assert np.max(np.abs(H_lmp[:n, n:])) > 1e-3 * scale


def test_hessian_is_symmetric_before_symmetrising():
    """Each entry is measured twice (rows i, j of two colour groups): the two agree to 1e-8 of the
    largest entry, so the central differences resolve the Hessian, not the round-off."""
    scene = bc.Scene(0.02, 0.03, 62, 0.07, protocol=QS)
    with tempfile.TemporaryDirectory() as tmp:
        ff = LammpsForceField(scene, Path(tmp), resolve(scene))
        try:
            ff.set_strain(0.004)
            q = _touching_state(ff, 0.004, depth=2e-4)
            H = ff.hessian(q, 1e-6 * scene.t)
            # the same differences, not symmetrised
            A = np.zeros_like(H)
            h = 1e-6 * scene.t
            for nodes, rows, owner in ff.colours(q, h):
                for comp in (0, 1):
                    dq = np.zeros(ff.n)
                    dq[2 * nodes + comp] = h
                    dg = -(ff.forces(q + dq) - ff.forces(q - dq)) / (2 * h)
                    A[rows, 2 * owner + comp] = dg[rows]
        finally:
            ff.close()
    assert np.max(np.abs(A - A.T)) < 1e-8 * np.max(np.abs(A))
    assert np.allclose(0.5 * (A + A.T), H, rtol=0, atol=1e-12 * np.max(np.abs(A)))


@pytest.mark.parametrize("N,depth", [(2, 2e-4), (4, 2e-4), (62, 0.0), (62, 2e-4), (62, 5e-3)])
def test_the_batched_hessian_is_the_one_by_one_hessian_bit_for_bit(N, depth):
    """The Hessian whose displaced states one LAMMPS call evaluates in copies of the pair equals,
    bit for bit, the one from a force call per state: the copies touch only themselves and their
    forces are the scene's.  Apart (depth 0: one call at N = 62), in contact (more colours than a
    call holds), and at a second D and strain through the same copies (their end beads moved)."""
    scene = bc.Scene(0.02, 0.03, N, 0.07, protocol=QS)
    with tempfile.TemporaryDirectory() as tmp:
        ff = LammpsForceField(scene, Path(tmp), resolve(scene))
        other = LammpsForceField(scene.replace(D=0.09), Path(tmp) / "other", resolve(scene))
        try:
            for field, eps in ((ff, 0.004), (other, 0.005), (ff, 0.004), (ff, 0.006)):
                field.set_strain(eps)
                q = _touching_state(field, eps, depth) if depth > 0 else field.q_straight(eps)
                assert (len(field.contact_pairs(q)) > 0) == (depth > 0)
                calls = field.batch_calls
                H = field.hessian(q, 1e-6 * scene.t)
                assert field.batch_calls - calls == -(-4 * len(field.colours(q, 1e-6 * scene.t)) // field.batch.copies)
                assert np.array_equal(H, field.hessian_one_by_one(q, 1e-6 * scene.t))
            assert ff.batch is other.batch  # one set of copies per pair and process
        finally:
            ff.close()
            other.close()


def test_the_saddle_free_step_is_the_absolute_eigenvalue_solve():
    """|H|^-1 f from the softest eigenpairs and a Cholesky factor equals the one from every
    eigenpair, with one, three and (more than it computes, so every eigenpair) six negative
    eigenvalues: to 1e-8, where the condition number 1e7 of |H| allows either about 2e-9."""
    from beadchain.engine.continuation import absolute_solve

    rng = np.random.default_rng(3)
    n = 60
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    f = rng.standard_normal(n)
    for negative in (1, 3, 6):
        w = np.concatenate([-np.geomspace(1e-6, 1e-1, negative), np.geomspace(1e-4, 10.0, n - negative)])
        H = (Q * w) @ Q.T
        expected = Q @ ((Q.T @ f) / np.abs(w))
        ws, V, dq = absolute_solve(H, f)
        assert np.allclose(ws[:negative], np.sort(w)[:negative], rtol=1e-8, atol=1e-12)
        assert abs(abs(V[:, 0] @ Q[:, np.argmin(w)]) - 1.0) < 1e-8  # the most negative mode
        assert np.max(np.abs(dq - expected)) < 1e-8 * np.max(np.abs(expected))


@pytest.mark.parametrize("N,D,side", [(2, 0.1180, "thick"), (2, 0.1186, "thin"), (4, 0.1225, "thick"),
                                      (4, 0.1233, "thin")])
def test_outcomes_on_both_sides_of_dstar(N, D, side):
    """(0.026, 0.072): the dynamic converged references put D* at 0.118261 (N = 2) and 0.122923
    (N = 4); the continuation gives thick below and thin above, with one snap (a loss of
    stability left by dynamics) at the end."""
    res = bc.run(bc.Scene(0.026, 0.072, N, D, protocol=QS))
    assert res.outcome == side
    assert res.eps_contact is not None and res.eps_snap is not None and res.eps_snap >= res.eps_contact
    assert res.diagnostics["events"][-1]["kind"] == "snap"


def _run_with_kick(scene, kick):
    num = resolve(scene.with_protocol(kick=kick))
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene.with_protocol(kick=kick), Path(tmp), num)
        try:
            outcome, eps_c = run.run()
            return outcome, run.events, run.series()
        finally:
            run.close()


@pytest.mark.parametrize("D", [0.0739, pytest.param(0.0733, marks=pytest.mark.slow)])
def test_both_signs_of_the_step_off_give_the_same_outcome(D):
    """N = 62 (0.02, 0.03): the collective state first loses stability to an antisymmetric mode;
    stepping off along +v and -v (mirror images under y -> -y) gives the same outcome, the same
    events and the same snapping strain."""
    scene = bc.Scene(0.02, 0.03, 62, D, protocol=QS)
    plus, ev_p, s_p = _run_with_kick(scene, 1e-4)
    minus, ev_m, s_m = _run_with_kick(scene, -1e-4)
    assert plus == minus == ("thin" if D > 0.0736 else "thick")
    assert any(not e.symmetric for e in ev_p), "an antisymmetric loss of stability on the way"
    assert [e.kind for e in ev_p] == [e.kind for e in ev_m]
    assert [e.eps for e in ev_p] == pytest.approx([e.eps for e in ev_m], abs=1e-9)
    assert s_p[-1, 0] == pytest.approx(s_m[-1, 0], abs=1e-9)


def test_bellini_truss_dstar_as_t_plus_T_vanishes():
    """N = 2: D* / (t + T) tends to the Bellini truss's leading order 1/2 + sqrt(xi_2 / 2)
    (xi_2 = 1: 1.20711) as t + T -> 0; at t + T = 0.015 within 2e-4 of it, and closer than at
    t + T = 0.06 (where the dynamic reference's lambda is 1.2069)."""
    lam0 = 0.5 + math.sqrt(theory.xi(2) / 2.0)
    small = bc.find_dstar(bc.Pair(0.005, 0.01, 2), tol=1e-6, verify=False)
    assert small.lam == pytest.approx(lam0, abs=2e-4)
    ref, _ = regime_reference(2, 0.02, 0.04)
    assert abs(small.lam - lam0) < abs(ref / 0.06 - lam0)


def test_default_dstar_is_quasistatic_and_verified():
    """find_dstar without a protocol runs the continuation and checks its own numerics at both
    ends; N = 2 (0.026, 0.072) lies within the two errs of the dynamic converged reference."""
    res = bc.find_dstar(bc.Pair(0.026, 0.072, 2), tol=1e-4, workers=2)
    assert res.protocol["protocol"] == "quasistatic"
    assert res.converged and res.err < 1e-4
    assert {c["setting"] for c in res.checks} >= {"step", "newton", "fd", "kick", "damping x2", "damping /2"}
    ref, ref_err = regime_reference(2, 0.026, 0.072)
    assert abs(res.dstar - ref) <= res.err + ref_err


@pytest.mark.slow
@pytest.mark.parametrize("N,t,T", [(62, 0.02, 0.03), (4, 0.02, 0.025), (4, 0.015, 0.09), (62, 0.05, 0.1)])
def test_dstar_within_err_of_the_dynamic_converged_reference(N, t, T):
    """Two protocols, one model: the quasi-static D* lies within the two errs combined of the
    dynamic protocol's converged reference (N = 62 (0.02, 0.03): the first loss of stability
    after contact is antisymmetric)."""
    res = bc.find_dstar(bc.Pair(t, T, N), tol=1e-4, workers=2)
    ref, ref_err = regime_reference(N, t, T)
    assert res.converged and res.err < 1e-4
    assert abs(res.dstar - ref) <= res.err + ref_err


@pytest.mark.slow
def test_contact_as_the_thick_beam_buckles_is_reported_not_clean():
    """N = 4 (0.01, 0.1), T/t = 10: the beams touch as the thick beam buckles (it buckles into the
    thin one), so contact, not a snap, decides its direction; the result says so (clean False), as
    the dynamic protocol's does, and lies within the two errs of the dynamic converged reference."""
    res = bc.find_dstar(bc.Pair(0.01, 0.1, 4), tol=1e-4, workers=2)
    assert res.converged and not res.clean and res.regime.startswith("not clean")
    ref, ref_err = regime_reference(4, 0.01, 0.1)
    assert abs(res.dstar - ref) <= res.err + ref_err


def test_write_input_of_the_quasistatic_protocol_says_it_writes_the_dynamic_one(tmp_path):
    res = CliRunner().invoke(main, ["run", "--t", "0.026", "--T", "0.072", "--N", "2", "--D", "0.1",
                                    "--protocol", "quasistatic", "--write-input", str(tmp_path / "in")])
    assert res.exit_code == 0, res.output
    assert "cannot express the continuation" in res.output
    assert "fix             integrate free nve" in (tmp_path / "in" / "in.beadchain").read_text()


@pytest.mark.parametrize("N,t,T", [(2, 0.026, 0.072), (4, 0.026, 0.072), (4, 0.01, 0.04)])
def test_one_switch_across_dstar(N, t, T):
    """MODEL.md: for D < D* the thick beam snaps, for D > D* the thin one.  Runs every 1e-4 of D
    from 4e-4 below to 4e-4 above the dynamic converged reference switch once, from thick to
    thin, within the reference's err (no islands of either outcome: a snap handled by long-range
    descent instead of dynamics made some)."""
    ref, ref_err = regime_reference(N, t, T)
    Ds = ref + 1e-4 * np.arange(-4, 5)
    out = [bc.run(bc.Scene(t, T, N, float(D), protocol=QS)).outcome for D in Ds]
    switches = [i for i in range(len(out) - 1) if out[i] != out[i + 1]]
    assert out[0] == "thick" and out[-1] == "thin" and len(switches) == 1, list(zip(Ds.round(6), out))
    i = switches[0]
    assert Ds[i] - ref_err - 1e-4 <= ref <= Ds[i + 1] + ref_err + 1e-4


# ---------------------------------------------------------------- the continuation's own numerics
def test_zero_ahead_is_exact_at_a_fold_and_at_a_bifurcation():
    from beadchain.engine.continuation import zero_ahead

    eps = [0.010, 0.011, 0.0115]
    fold = [math.sqrt(3.0 * (0.0123 - e)) for e in eps]  # lam^2 linear in eps: a fold at 0.0123
    bif = [2.0 * (0.0123 - e) for e in eps]  # lam linear in eps: a bifurcation at 0.0123
    assert zero_ahead(eps, fold) == pytest.approx(0.0123, abs=1e-12)
    assert zero_ahead(eps, bif) == pytest.approx(0.0123, abs=1e-12)
    # from two samples lam^2 is taken linear: exact at the fold, early (never late) at a bifurcation
    assert zero_ahead(eps[1:], fold[1:]) == pytest.approx(0.0123, abs=1e-12)
    assert eps[-1] < zero_ahead(eps[1:], bif[1:]) < 0.0123
    assert zero_ahead(eps, [1.0, 2.0, 3.0]) is None  # rising: nothing ahead


def test_ritz_estimate_bounds_and_tracks_the_smallest_eigenvalue():
    import scipy.linalg

    from beadchain.engine.continuation import Stiffness, ritz

    rng = np.random.default_rng(3)
    n = 60
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V = None
    # from a cold start, then warm along a path whose smallest eigenvalue goes to zero: the estimate
    # is an upper bound and gains accuracy as that eigenvalue separates from the rest
    for lam0, rel in ((1e-2, 1e-3), (1e-3, 1e-6), (1e-5, 1e-9), (1e-8, 1e-9)):
        w = np.concatenate([[lam0], np.linspace(0.5, 3.0, n - 1)])
        H = (Q * w) @ Q.T
        est, V = ritz(Stiffness(0.5 * (H + H.T)), V)
        exact = scipy.linalg.eigvalsh(H)[0]
        assert est >= exact - 1e-12  # a Ritz value never lies below the smallest eigenvalue
        assert est == pytest.approx(exact, rel=rel)


def test_newton_accepts_equilibria_at_the_force_round_off_at_N128(tmp_path):
    """At N = 128 a Newton tolerance of 1e-8 lies below the round-off of LAMMPS's forces (measured:
    about 1.2 x it): the approach path is still built, its equilibria counted as floored."""
    from beadchain.engine.continuation import ApproachPath, Settings

    scene = bc.Scene(0.02, 0.06, 128, 2.0, protocol=bc.Protocol(protocol="quasistatic", force_tol=1e-8))
    num = resolve(scene)
    path = ApproachPath(scene, num, Settings.of(scene, num))
    path.extend(0.2)
    assert path.solver.floored > 0
    assert path.thick_buckled and path.eps[-1] > path.eb["thick"]  # both beams followed past buckling
    path.ff.close()


def _qs_run(scene, resume=None):
    num = resolve(scene)
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), num, resume=resume)
        try:
            outcome = run.run()
            return outcome, run.series(), run.checkpoint, run.diagnostics()
        finally:
            run.close()


CHECK_SETTINGS = (dict(damping_ratio=0.25), dict(damping_ratio=1.0), dict(kick=1e-5))


@pytest.mark.parametrize("N,t,T,D", [(4, 0.026, 0.072, 0.1233), (62, 0.02, 0.03, 0.0739)])
def test_a_run_resumed_from_the_record_of_events_follows_its_own_path(N, t, T, D, monkeypatch):
    """Nothing between two events depends on the kick or the snap's damping.  A run at the damping
    x 2 and / 2, and at the kick / 10, started from the default run's record of its events (taken
    through JSON, as a search holds it) without taking the record's path anywhere (MERGE < 0),
    gives the series of the full run at its settings, sample for sample, with fewer force calls:
    the record restores each event's start bit for bit."""
    import json

    from beadchain.engine import continuation

    base = _qs_run(bc.Scene(t, T, N, D, protocol=QS))
    cp = json.loads(json.dumps(base[2]))
    assert cp is not None and cp["marks"][0]["eps"] >= base[0][1]  # the first event: at contact or after
    monkeypatch.setattr(continuation, "MERGE", -1.0)
    for kw in CHECK_SETTINGS:
        scene = bc.Scene(t, T, N, D, protocol=bc.Protocol(protocol="quasistatic", **kw))
        full, resumed = _qs_run(scene), _qs_run(scene, resume=cp)
        assert resumed[0] == full[0]
        assert resumed[1].shape == full[1].shape and np.array_equal(resumed[1], full[1])
        assert resumed[3]["resumed_at"]["eps"] == cp["marks"][0]["eps"] and resumed[3]["merged_at"] == []
        assert resumed[3]["force_calls"] < full[3]["force_calls"]
        assert [e["kind"] for e in resumed[3]["events"]] == [e["kind"] for e in full[3]["events"]]


def _first_decided(series: np.ndarray) -> float:
    """The strain of a run's first state whose outcome is decided."""
    return float(series[np.nonzero(series[:, 4])[0][0], 0])


@pytest.mark.parametrize("N,t,T,D", [(4, 0.01, 0.1, 0.1494547), (62, 0.02, 0.03, 0.0739)])
def test_a_run_that_takes_the_records_path_gives_the_full_runs_events(N, t, T, D):
    """Where a resumed run reaches the record's state after an event (within MERGE x its kick), it
    takes the record's path to the next event.  At the kick and damping checks of a thin-side run
    with nine events (N = 4, T/t = 10) and of one at N = 62, it gives the full run's outcome, its
    events (kinds, and strains within the event tolerance) and its snap strain, with fewer force
    calls.  At N = 4 it takes the record's path after most events."""
    import json

    base = _qs_run(bc.Scene(t, T, N, D, protocol=QS))
    cp = json.loads(json.dumps(base[2]))
    merged = 0
    for kw in CHECK_SETTINGS:
        scene = bc.Scene(t, T, N, D, protocol=bc.Protocol(protocol="quasistatic", **kw))
        full, resumed = _qs_run(scene), _qs_run(scene, resume=cp)
        tol = resolve(scene).check_strain
        assert resumed[0][0] == full[0][0] == "thin"
        fe, re_ = full[3]["events"], resumed[3]["events"]
        assert [e["kind"] for e in re_] == [e["kind"] for e in fe]
        assert max(abs(a["eps"] - b["eps"]) for a, b in zip(fe, re_)) <= tol
        assert abs(_first_decided(resumed[1]) - _first_decided(full[1])) <= tol
        assert resumed[3]["force_calls"] < full[3]["force_calls"]
        merged += len(resumed[3]["merged_at"])
    if N == 4:
        assert merged >= len(CHECK_SETTINGS) * len(cp["marks"]) // 2


def test_the_forces_are_mirror_symmetric_and_a_run_takes_the_records_mirror_image():
    """The model is symmetric under y -> -y (node j <-> N - j): LAMMPS's forces at a state's mirror
    image are the mirror image of its forces (to round-off), at a state off equilibrium and with the
    beams in contact.  So a damping check whose snap lands on the mirror image of the record's state
    (N = 4 (0.02, 0.025), damping x 2) takes the mirror image of the record's path, and gives the
    full run's outcome and events with fewer force calls."""
    import json

    D = 0.053
    base = bc.Scene(0.02, 0.025, 4, D, protocol=QS)
    num = resolve(base)
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(base, Path(tmp), num)
        try:
            run.run()
            states = [(m["eps"], np.asarray(m["post"])) for m in run.checkpoint["marks"] if m["post"] is not None]
            eps, post = next((e, q) for e, q in states if run.ff.touching(q))
            # off equilibrium, and asymmetric: the thin beam's nodes pushed toward the thick beam by
            # different amounts, the contact pressed harder
            q = post.copy()
            q[0:run.ff.n // 2:2] += 1e-3 * base.t * np.random.default_rng(1).uniform(0.5, 1.5, run.ff.n // 4)
            run.ff.set_strain(eps)
            assert run.ff.touching(q)
            f, fm = run.ff.forces(q), run.ff.forces(run.mirrored(q))
            assert np.max(np.abs(fm - run.mirrored(f))) <= 1e-9 * np.max(np.abs(f))
            assert not np.allclose(run.mirrored(q), q)  # a state that is not its own mirror image
            cp = json.loads(json.dumps(run.checkpoint))
        finally:
            run.close()
    scene = bc.Scene(0.02, 0.025, 4, D, protocol=bc.Protocol(protocol="quasistatic", damping_ratio=1.0))
    full, resumed = _qs_run(scene), _qs_run(scene, resume=cp)
    assert resumed[3]["mirrored_at"]  # it took the mirror image of the record's path
    assert resumed[0] == full[0]
    fe, re_ = full[3]["events"], resumed[3]["events"]
    assert [e["kind"] for e in re_] == [e["kind"] for e in fe]
    assert max(abs(a["eps"] - b["eps"]) for a, b in zip(fe, re_)) <= num.check_strain
    assert resumed[3]["force_calls"] < full[3]["force_calls"]


def test_a_record_of_another_scene_is_refused():
    """A record holds states of one scene's free coordinates: one of another N is refused by
    name, before anything runs, and so is one with a state that is not finite."""
    cp = _qs_run(bc.Scene(0.026, 0.072, 4, 0.1233, protocol=QS))[2]
    with pytest.raises(bc.ParameterError, match="resume"):
        _qs_run(bc.Scene(0.026, 0.072, 2, 0.1186, protocol=QS), resume=cp)
    first = dict(cp["marks"][0], pred=[float("nan")] * len(cp["marks"][0]["pred"]))
    bad = dict(cp, marks=[first] + cp["marks"][1:])
    with pytest.raises(bc.ParameterError, match="finite"):
        _qs_run(bc.Scene(0.026, 0.072, 4, 0.1233, protocol=QS), resume=bad)


def test_the_kick_and_damping_checks_start_from_the_search_runs_records():
    """A verified search runs its two kick checks and four damping checks from the records of the
    events of its own runs at the bracket's ends, and gives the D*, err and check outcomes of a
    search that runs them in full."""
    from beadchain.search import dstar as dstar_module

    pair = bc.Pair(0.026, 0.072, 2)
    fast = bc.find_dstar(pair, tol=1e-4, workers=1, cache=None)
    real = dstar_module.Evaluator._run_batch

    def full(self, scenes, done):
        self.checkpoints.clear()
        return real(self, scenes, done)

    try:
        dstar_module.Evaluator._run_batch = full
        slow = bc.find_dstar(pair, tol=1e-4, workers=1, cache=None)
    finally:
        dstar_module.Evaluator._run_batch = real
    resumed = [r for r in fast.runs if "resumed_at" in r.get("diagnostics", {})]
    assert len(resumed) == 6
    assert not any("resumed_at" in r.get("diagnostics", {}) for r in slow.runs)
    assert (fast.dstar, fast.err, fast.status) == (slow.dstar, slow.err, slow.status)
    assert [(c["setting"], c["D"], c["outcome"]) for c in fast.checks] == [(c["setting"], c["D"], c["outcome"]) for c in slow.checks]


@pytest.mark.parametrize("N", [4, 62])
def test_the_closed_form_linear_motion_is_the_snaps_dynamics_by_a_saddle(N):
    """LinearMotion, the closed form a slow snap's start is crossed with (ContinuationRun.leap),
    against LAMMPS's damped dynamics (the snap's fixes: nve, viscous gamma x mass) from the
    straight thin beam 2% past its buckling strain (a saddle), stepped off along its unstable mode
    and, ten times smaller, along a stable one: after the unstable mode has grown e^3-fold the two
    agree to 1e-3 of the displacement, and the growth rate is the unstable root of the mode's
    damped equation."""
    from beadchain.engine.linear import LinearMotion

    t, T = 0.02, 0.03
    scene = bc.Scene(t, T, N, 1.0, protocol=QS)  # far apart: no contact
    num = resolve(scene)
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), num)
        ff, lmp = run.ff, run.ff.lmp
        try:
            eps = 1.02 * theory.buckling_strain(t, N)
            ff.set_strain(eps)
            xs = ff.q_straight(eps)
            motion = LinearMotion(ff.hessian(xs, run.s.h), run.mass, run.s.gamma)
            assert int(np.sum(motion.w < 0)) == 1  # the thin beam's first mode; the thick one is below its buckling
            g, w0 = run.s.gamma, motion.w[0]
            assert motion.rate == pytest.approx(-0.5 * g + math.sqrt(0.25 * g * g - w0), rel=1e-12)
            unstable, stable = motion.s * motion.U[:, 0], motion.s * motion.U[:, 3]
            d0 = 1e-6 * t * (unstable / np.max(np.abs(unstable)) + 0.1 * stable / np.max(np.abs(stable)))
            steps = int(3.0 / motion.rate / run.s.dt)
            ff._place(xs + d0)
            lmp.numpy.extract_atom("v")[:, :] = 0.0
            m = dict(thin=t / N, thick=T / N)
            lmp.commands_list([f"timestep {run.s.dt:.17g}", "fix nve_test free nve",
                               f"fix damp_thin thinfree viscous {g * m['thin']:.17g}",
                               f"fix damp_thick thickfree viscous {g * m['thick']:.17g}",
                               f"run {steps} pre yes post no"])
            x = lmp.numpy.extract_atom("x")
            v = lmp.numpy.extract_atom("v")
            d_md = np.array(x[ff.free_local, :2]).ravel() - xs
            v_md = np.array(v[ff.free_local, :2]).ravel()
            d, vel = motion.at(d0, np.zeros_like(d0), steps * run.s.dt)
            assert np.max(np.abs(d_md)) > 15 * np.max(np.abs(d0))  # it grew
            assert np.max(np.abs(d - d_md)) < 1e-3 * np.max(np.abs(d_md))
            assert np.max(np.abs(vel - v_md)) < 1e-3 * np.max(np.abs(v_md))
        finally:
            run.close()


@pytest.mark.slow
@pytest.mark.parametrize("D,step_off", [(0.171954, 40), (0.171996, 40), (0.17206, 40)])
def test_a_slow_snap_crossed_in_closed_form_ends_as_the_dynamics_alone_ends_it(D, step_off, monkeypatch):
    """At N = 62 (0.01, 0.1) the thick beam buckles as the beams touch, just past a bifurcation
    (smallest eigenvalue 5e-9 at the event): a snap from there grows e-fold per five periods.
    The state steps off 40 check_strain past the event here (at the default 10 the stable state
    it settles in lies just inside the nearby radius, 0.97 of it, where the saddle-free search
    finds it: no snap).  On both sides of D* (within 3e-5 of it, where the outcome is most
    delicate) a run that crosses the snap's start in closed form ends as the run without the
    leap: the same outcome, the same strains (within twice the check_strain they are located
    to) of every continued loss of stability and of the deciding snap, in fewer MD steps (under
    0.95x: measured 0.88 and 0.89 at D = 0.171996 and 0.17206; it was under 0.8x before the
    snap's start was relaxed, Solver.relaxed, which lets the glide cross more of a slow start
    in the run without the leap too).  At D = 0.17206 the state after the leap leaves a saddle along a mode even under the
    mirror, whose two signs are different snaps: a step-off along it (the rest-on-a-saddle
    step-off, which once turned this run thick) would not be the dynamics'."""
    from beadchain.engine import continuation

    monkeypatch.setattr(continuation, "STEP_OFF", step_off)
    num = resolve(bc.Scene(0.01, 0.1, 62, D, protocol=QS))
    out = {}
    for leaping in (True, False):
        with tempfile.TemporaryDirectory() as tmp:
            run = ContinuationRun(bc.Scene(0.01, 0.1, 62, D, protocol=QS), Path(tmp), num)
            run.leaping = leaping
            try:
                out[leaping] = (run.run()[0], run.diagnostics())
                tol = 2.0 * run.s.eps_tol  # events are located to eps_tol (check_strain)
            finally:
                run.close()
    (a, da), (b, db) = out[True], out[False]
    assert a == b
    assert da["snap_leapt_steps"] > 0 and db["snap_leapt_steps"] == 0
    assert da["snap_md_steps"] < 0.95 * db["snap_md_steps"]
    # every branch continued past a loss of stability, and the deciding snap, at the same strains
    # (a run may step off a saddle it rests on once more or less: a 'snap' event at the same strain)
    continued = lambda d: [e["eps"] for e in d["events"] if e["kind"] == "continued"]
    assert len(continued(da)) == len(continued(db))
    assert np.allclose(continued(da), continued(db), rtol=0, atol=tol)
    assert da["events"][-1]["kind"] == db["events"][-1]["kind"] == "snap"
    assert abs(da["events"][-1]["eps"] - db["events"][-1]["eps"]) < tol


def _straight_motion(run, t, N):
    """The straight beams of ``run`` at half the thin beam's buckling strain (a stable equilibrium,
    set as the run's strain) and LinearMotion, the closed form of the damped dynamics about them."""
    from beadchain.engine.linear import LinearMotion

    eps = 0.5 * theory.buckling_strain(t, N)
    run.ff.set_strain(eps)
    xs = run.ff.q_straight(eps)
    return xs, LinearMotion(run.ff.hessian(xs, run.s.h), run.mass, run.s.gamma)


@pytest.mark.parametrize("N", [4, 62])
def test_the_glides_implicit_steps_converge_at_their_order_to_the_damped_motion(N):
    """The glide's steps (ContinuationRun._trbdf2, and backward Euler with glide_order 1) on LAMMPS's
    forces, against LinearMotion's closed form of the same damped dynamics: from the straight
    beams at half the thin beam's buckling strain (a stable equilibrium), displaced along the
    thin beam's first and second bending modes and moving along the first, over half a period of
    its slowest mode in steps of 1/20, 1/40 and 1/80 of a period.  TR-BDF2's error falls 4x per
    halving of the step (second order: 3.85x and 3.93x measured, 3.4-4.6x accepted) and is below 1e-2 of the displacement
    at 1/40; backward Euler's falls 2x (first order: 1.83x, 1.91x; 1.7-2.3x), the check that the test tells the orders apart."""
    t, T = 0.02, 0.03
    scene = bc.Scene(t, T, N, 1.0, protocol=QS)  # far apart: no contact
    num = resolve(scene)
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), num)
        try:
            xs, motion = _straight_motion(run, t, N)
            assert motion.w[0] > 0  # stable
            first, second = motion.s * motion.U[:, 0], motion.s * motion.U[:, 1]
            d0 = 1e-5 * t * (first / np.max(np.abs(first)) + 0.3 * second / np.max(np.abs(second)))
            v0 = 1e-5 * t * math.sqrt(motion.w[0]) * first / np.max(np.abs(first))
            period = 2.0 * math.pi / math.sqrt(motion.w[0])
            exact = xs + motion.at(d0, v0, 0.5 * period)[0]
            size = np.max(np.abs(exact - xs))
            for order, rate in ((2, 4.0), (1, 2.0)):
                run.glide_order = order
                step = run._trbdf2 if order == 2 else run._euler
                errors = []
                for n in (10, 20, 40):
                    run._glide_K, run._glide_A = None, {}
                    q, v = xs + d0, v0.copy()
                    for _ in range(n):
                        q, v = step(q, v, 0.5 * period / n)
                    errors.append(np.max(np.abs(q - exact)) / size)
                ratios = [a / b for a, b in zip(errors, errors[1:])]
                assert all(0.85 * rate < r < 1.15 * rate for r in ratios), (order, errors, ratios)
                if order == 2:
                    assert errors[1] < 1e-2
        finally:
            run.close()


@pytest.mark.parametrize("N", [4, 62])
def test_the_glides_embedded_error_estimate_is_the_steps_local_error(N):
    """The embedded error estimate of a TR-BDF2 step (ContinuationRun._trbdf2 with estimate) on
    LAMMPS's forces, against the step's true local error from LinearMotion's closed form (the damped
    motion of straight beams, slowest modes excited): within 5% at steps of 1/40 and 1/80 of the
    slowest period (0.2-0.6% measured), and within 20% at 1/10 (1.4-5%).  With the stiffest mode
    excited too (a hundredth of the slow amplitude), whose oscillation the step damps, it stays
    within 0.5-1.5x of step doubling's estimate (the whole step against two halves; 0.77-0.98x
    measured), where a single pass of its stiff filter gave 6x (N = 4) and 46x (N = 62)."""
    t, T = 0.02, 0.03
    scene = bc.Scene(t, T, N, 1.0, protocol=QS)
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), resolve(scene))
        try:
            xs, motion = _straight_motion(run, t, N)
            unit = lambda k: motion.s * motion.U[:, k] / np.max(np.abs(motion.s * motion.U[:, k]))
            d0 = 1e-5 * t * (unit(0) + 0.3 * unit(1))
            v0 = 1e-5 * t * math.sqrt(motion.w[0]) * unit(0)
            period = 2.0 * math.pi / math.sqrt(motion.w[0])
            for k, within in ((10, 0.2), (40, 0.05), (80, 0.05)):
                for start in (0.0, 0.2 * period):
                    qa, va = motion.at(d0, v0, start)
                    run._glide_K, run._glide_A = None, {}
                    q1, _, e = run._trbdf2(xs + qa, va, period / k, estimate=True)
                    true = q1 - xs - motion.at(d0, v0, start + period / k)[0]
                    ratio = np.max(np.abs(e)) / np.max(np.abs(true))
                    assert abs(ratio - 1.0) < within, (k, start, ratio)
            d0 = 1e-5 * t * (unit(0) + 0.01 * unit(-1))
            for k in (10, 40):
                h = period / k
                run._glide_K, run._glide_A = None, {}
                q1, _, e = run._trbdf2(xs + d0, v0, h, estimate=True)
                half = run._trbdf2(*run._trbdf2(xs + d0, v0, 0.5 * h), 0.5 * h)
                doubling = np.max(np.abs(half[0] - q1)) * 4.0 / 3.0  # the whole step's error, 2^2/(2^2 - 1)
                assert 0.5 < np.max(np.abs(e)) / doubling < 1.5, (k, np.max(np.abs(e)), doubling)
        finally:
            run.close()


def test_a_glide_stage_below_the_round_off_of_the_forces_is_solved_at_that_round_off():
    """Where the Newton tolerance lies below what LAMMPS's forces resolve (at N = 512 with the
    default force_tol every stage's residual stalls near 126x that tolerance, and no snap there
    could glide), a stage of the glide is solved once its residual is within FLOOR x the forces'
    round-off, counted in ``floored``: here at N = 4 with force_tol 1e-12 (the round-off is about
    1e-3 of the default tolerance), one TR-BDF2 step lands where the same step solved to
    force_tol 1e-9 lands, within 1e-6 of the step's displacement."""
    t, T, N = 0.02, 0.025, 4
    ends = {}
    for tol in (1e-9, 1e-12):
        scene = bc.Scene(t, T, N, 1.0, protocol=bc.Protocol(protocol="quasistatic", force_tol=tol))
        with tempfile.TemporaryDirectory() as tmp:
            run = ContinuationRun(scene, Path(tmp), resolve(scene))
            try:
                eps = 0.5 * theory.buckling_strain(t, N)
                run.ff.set_strain(eps)
                xs = run.ff.q_straight(eps)
                K = run.ff.hessian(xs, run.s.h)
                w, U = np.linalg.eigh(K)
                d0 = 1e-3 * t * U[:, 0] / np.max(np.abs(U[:, 0]))
                period = 2.0 * math.pi * math.sqrt(run.mass[0] / w[0])
                run._glide_K, run._glide_A = None, {}
                out = run._trbdf2(xs + d0, np.zeros_like(xs), period / 40.0)
                assert out is not None, tol
                ends[tol] = (out[0], run.solver.floored, np.max(np.abs(out[0] - xs - d0)))
            finally:
                run.close()
    assert ends[1e-9][1] == 0 and ends[1e-12][1] > 0  # the round-off path, and only below it
    assert np.max(np.abs(ends[1e-12][0] - ends[1e-9][0])) < 1e-6 * ends[1e-9][2]


@pytest.mark.parametrize("N,t,T,D,fewer", [
    (4, 0.02, 0.025, 0.053005, 0.2),
    pytest.param(16, 0.02, 0.06, 0.1182558, 0.2, marks=pytest.mark.slow),
    pytest.param(16, 0.02, 0.06, 0.1183253, 0.2, marks=pytest.mark.slow),
    pytest.param(8, 0.03, 0.045, 0.1022766, 0.2, marks=pytest.mark.slow),
    pytest.param(62, 0.01, 0.1, 0.171996, 0.5, marks=pytest.mark.slow),
])
def test_a_snap_glided_by_implicit_steps_ends_as_the_dynamics_alone_ends_it(N, t, T, D, fewer):
    """Snaps that creep for 0.7-1.4 million MD steps (from a barely unstable equilibrium at N = 4,
    8 and 16, past the ghost of a fold at N = 62), next to D* on both of its sides at N = 16: a run
    whose slow stretches and ring-downs are crossed by implicit (TR-BDF2) steps
    (ContinuationRun.glide) ends as the run by the dynamics alone: the same outcome, every continued
    loss of stability and the deciding snap at the same strains (within twice check_strain), in a
    small fraction of the MD steps."""
    scene = bc.Scene(t, T, N, D, protocol=QS)
    num = resolve(scene)
    out = {}
    for gliding in (True, False):
        with tempfile.TemporaryDirectory() as tmp:
            run = ContinuationRun(scene, Path(tmp), num)
            run.gliding = gliding
            try:
                out[gliding] = (run.run()[0], run.diagnostics(), run.rows[-1][0])
                tol = 2.0 * run.s.eps_tol
            finally:
                run.close()
    (a, da, ea), (b, db, eb) = out[True], out[False]
    assert a == b
    assert da["snap_glided_steps"] > 0 and db["snap_glided_steps"] == 0
    assert da["snap_md_steps"] < fewer * db["snap_md_steps"]
    continued = lambda d: [e["eps"] for e in d["events"] if e["kind"] == "continued"]
    assert len(continued(da)) == len(continued(db))
    assert np.allclose(continued(da), continued(db), rtol=0, atol=tol)
    assert da["events"][-1]["kind"] == db["events"][-1]["kind"] == "snap"
    assert abs(da["events"][-1]["eps"] - db["events"][-1]["eps"]) < tol
    assert abs(ea - eb) < tol  # decided at the same strain


@contextlib.contextmanager
def _recorded(scene, method, keep):
    """A continuation run of ``scene`` with its solver's ``method`` recorded: (run, items), the
    run still open; items are keep(args, kwargs, result) of each call, where not None."""
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), resolve(scene))
        try:
            items = []
            original = getattr(run.solver, method)

            def recorded(*args, **kw):
                got = original(*args, **kw)
                item = keep(args, kw, got)
                if item is not None:
                    items.append(item)
                return got

            setattr(run.solver, method, recorded)
            run.run()
            setattr(run.solver, method, original)
            yield run, items
        finally:
            run.close()


@pytest.mark.parametrize("N,t,T,D,snaps", [(4, 0.01, 0.1, 0.1494298, 4), (62, 0.02, 0.03, 0.0735644, 1),
                                            (2, 0.02, 0.04, 0.0724195, 1)])
def test_a_snap_starts_with_its_fast_modes_in_equilibrium_and_its_step_off_kept(N, t, T, D, snaps):
    """A snap starts a little further on in strain than its last stable state, from that state's
    prediction plus the step-off: at every snap of these runs its forces off the two softest modes
    were 5e5 to 1e8 x the Newton tolerance (stretching and contact, rung by the dynamics for periods
    of the slowest mode).  Solver.relaxed brings them below the Newton tolerance, the rate -> 0
    start, while the state's parts along the two softest modes (the step-off) move by less than
    a tenth of the kick (measured: at most 0.07)."""
    keep = lambda args, kw, out: (args[0].copy(), args[1], out.copy())
    with _recorded(bc.Scene(t, T, N, D, protocol=QS), "relaxed", keep) as (run, starts):
        assert len(starts) == snaps
        for q, eps, out in starts:
            run.ff.set_strain(eps)
            Q = run.solver.stiffness(out).eigenpairs(2)[1]

            def fast(x, Q=Q):
                f = run.ff.forces(x)
                return np.max(np.abs(f - Q @ (Q.T @ f)) / run.s.ftol)

            assert fast(q) > 1e4 and fast(out) < 1.0
            assert np.max(np.abs(Q.T @ (out - q))) < 0.1 * abs(run.s.kick)


@pytest.mark.parametrize("N,t,T,D", [(4, 0.026, 0.072, 0.1230), (62, 0.02, 0.03, 0.0735644)])
def test_the_state_a_loss_of_stability_continues_from_is_where_the_dynamics_settles(N, t, T, D):
    """Where a run continues past a loss of stability from a stable state nearby (the
    saddle-free search from the kicked state: its steps on the stable side by the chord method,
    doubled down a negative curvature, cut at the ball's surface), LAMMPS's damped dynamics from
    the same kicked state (the snap, its settling test's force calls static) comes to rest in
    that state: within 1e-6 of the distance from the kicked state, at every such event of the
    run (8 at N = 62 (0.02, 0.03), one at N = 4 (0.026, 0.072)).  Before the settling test held
    the velocities aside, the damping's force on a creeping state could balance its forces, and
    the N = 4 run went on from a state 2e4 x the Newton tolerance away from rest."""
    def keep(args, kw, got):  # the searches from a kicked state (away given) that found one
        q0, eps = args[:2]
        away = kw.get("away", args[3] if len(args) > 3 else None)
        return None if away is None or got is None else (q0.copy(), eps, got[0].copy())

    with _recorded(bc.Scene(t, T, N, D, protocol=QS), "saddle_free", keep) as (run, found):
        assert len(found) >= (8 if N == 62 else 1)
        for kicked, eps, state in found:
            settled = run.snap(kicked, eps)
            assert settled is not None  # it came to rest, undecided
            travel = np.max(np.abs(state - kicked))
            assert travel > 1e-3 * t
            assert np.max(np.abs(settled[0] - state)) < 1e-6 * travel


def test_a_step_leaving_the_ball_ends_on_its_surface():
    """to_surface: the fraction of a step that keeps every component within the radius ends it on
    the ball's surface (the largest component at the radius), is 1 for a step inside, and 0 for
    a step from the surface outward (the saddle-free search then stops: no state within)."""
    from beadchain.engine.continuation import to_surface

    rng = np.random.default_rng(3)
    for _ in range(50):
        d = rng.uniform(-0.9, 0.9, size=8)
        dq = rng.normal(size=8)
        frac = to_surface(d, dq, 1.0)
        end = d + frac * dq
        assert np.max(np.abs(end)) <= 1.0 + 1e-12
        if frac < 1.0:
            assert np.max(np.abs(end)) == pytest.approx(1.0, abs=1e-12)
    assert to_surface(np.zeros(3), np.full(3, 0.1), 1.0) == 1.0
    assert to_surface(np.array([1.0, 0.0]), np.array([0.5, 0.1]), 1.0) == 0.0
