"""The direct D* solve (beadchain.search.direct): the bifurcation point the loading path passes
through, against the outcomes the continuation gives on both sides of it."""
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import beadchain as bc
from beadchain.cli import main
from beadchain.engine.continuation import ContinuationRun
from beadchain.engine.numerics import resolve
from beadchain.search.direct import find_dstar_direct

QS = bc.Protocol(protocol="quasistatic")


def outcome(t, T, N, D):
    scene = bc.Scene(t, T, N, D, protocol=QS)
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), resolve(scene))
        try:
            return run.run()[0]
        finally:
            run.close()


@pytest.mark.parametrize("t,T", [(0.02, 0.04), (0.06, 0.08)])
def test_the_direct_solve_finds_where_the_outcome_switches_to_a_tenth_of_its_own_confirmation(tmp_path, t, T):
    """N = 2, T/t 2 and 1.33: from an unverified bisection's bracket (tol 1e-4), the solved
    bifurcation point D_c lies inside the bracket, is a null mode of LAMMPS's Hessian (smallest
    eigenvalue below 1e-6 of the next) with phi . df/deps = 0 (every equation within its tolerance),
    and is confirmed (thick at D_c - delta,
    thin at D_c + delta, delta = 1% of the bracket). The outcomes switch there at a tenth of that
    delta as well (measured: within 1e-8 at (0.02, 0.04)), where the bisection's midpoint is 1.6e-5 away."""
    pair = bc.Pair(t, T, 2)
    res = bc.find_dstar(pair, verify=False, cache=tmp_path / "runs.jsonl")
    d = find_dstar_direct(pair, res)
    assert d.status == "confirmed", d.attempts
    assert res.lo < d.dstar < res.hi
    assert (d.below, d.above) == ("thick", "thin")
    assert abs(d.difference - (d.dstar - res.dstar)) < 1e-15
    fine = 0.1 * d.delta
    assert outcome(t, T, 2, d.dstar - fine) == "thick"
    assert outcome(t, T, 2, d.dstar + fine) == "thin"
    # the solution is a bifurcation point of LAMMPS's forces: in equilibrium, a null mode, phi . df/deps = 0
    a = d.attempts[-1]
    assert a["converged"] and a["residual"] < 1.0
    assert abs(a["lam"]) < 1e-6 * a["lam2"]
    # the bracket's runs part along the static path: their states after the last shared event agree
    assert d.parting["last"] == "continued" and d.parting["separation"] < 0.01


def test_at_a_near_equal_pair_the_bracket_runs_part_in_a_shared_snap(tmp_path):
    """N = 4 (0.025, 0.03), T/t = 1.2: the two runs of the final bracket share their events up to
    and including a snap, and that snap's dynamics leaves them in states more than 0.25 t apart
    (measured: 0.89 t, where runs parting along the static path differ by 0.002 t): the switch lies
    in the snap's dynamics, and the result says so."""
    pair = bc.Pair(0.025, 0.03, 4)
    res = bc.find_dstar(pair, verify=False, cache=tmp_path / "runs.jsonl")
    d = find_dstar_direct(pair, res)
    assert d.parting["last"] == "snap" and d.parting["separation"] > 0.25, d.parting
    if d.status != "confirmed":
        assert "part in the snap's dynamics" in d.note


def test_bad_delta_another_pairs_search_and_a_dynamic_bisection_are_refused(tmp_path):
    pair = bc.Pair(0.02, 0.04, 2)
    res = bc.find_dstar(pair, verify=False, cache=tmp_path / "runs.jsonl")
    for bad in (0.0, -1e-6, 1.0, float("nan")):
        with pytest.raises(bc.ParameterError, match="delta"):
            find_dstar_direct(pair, res, delta=bad)
    with pytest.raises(bc.ParameterError, match="another pair"):
        find_dstar_direct(bc.Pair(0.02, 0.05, 2), res)
    with pytest.raises(bc.ParameterError, match="bisection"):
        find_dstar_direct(pair, res.to_dict())
    dyn = bc.DstarResult(**{**res.__dict__, "protocol": dict(res.protocol, protocol="dynamic")})
    with pytest.raises(bc.ParameterError, match="quasi-static"):
        find_dstar_direct(pair, dyn)


def test_dstar_method_direct_prints_both_and_refuses_the_dynamic_protocol(tmp_path):
    cache = str(tmp_path / "runs.jsonl")
    r = CliRunner().invoke(main, ["dstar", "--t", "0.02", "--T", "0.04", "--N", "2", "--method", "direct", "--no-verify",
                                  "--cache", cache])
    assert r.exit_code == 0, r.output
    line = [x for x in r.output.splitlines() if x.startswith("direct    ")][0]
    assert "D_c = 0.07241" in line and "thick at D_c -" in line and "thin at D_c +" in line
    r = CliRunner().invoke(main, ["dstar", "--t", "0.02", "--T", "0.04", "--N", "2", "--method", "direct",
                                  "--protocol", "dynamic", "--cache", cache])
    assert r.exit_code != 0
    assert "method" in r.output and "quasi-static" in r.output


@pytest.mark.slow
def test_the_direct_solve_at_n62_agrees_with_the_independent_reference():
    """N = 62 (0.02, 0.03), where the first loss of stability is antisymmetric: the direct D_c,
    confirmed on the case, lies within 1e-6 of the independent Newton-continuation reference
    0.0735890 (measured 0.0735887), and within the bisection's err of its D*."""
    pair = bc.Pair(0.02, 0.03, 62)
    with tempfile.TemporaryDirectory() as tmp:
        res = bc.find_dstar(pair, workers=2, cache=Path(tmp) / "runs.jsonl")
    d = find_dstar_direct(pair, res)
    assert d.status == "confirmed", d.attempts
    assert abs(d.dstar - 0.0735890) < 1e-6
    assert abs(d.difference) <= res.err
    assert np.isfinite(d.eps)


def test_the_block_jacobian_is_the_derivative_of_the_residual_with_the_beams_in_contact():
    """The Gauss-Newton step's Jacobian, built from LAMMPS's Hessian, its derivative along phi and
    two columns by differences, against central differences of the residual in every unknown, at
    N = 4 (0.02, 0.04) on the softest stable state of a run next to D* (the beams touching): every
    block within 1e-4 of its largest entry (measured: 2e-10 to 1e-5)."""
    from beadchain.search.direct import BranchPoint, _Recorded

    t, D = 0.02, 0.07355
    run = _Recorded(bc.Pair(t, 0.04, 4).at(D, QS))
    try:
        eps, q, lam = min((s for s in run.lowest() if s[2] > 0), key=lambda s: s[2])
        assert run.run.touching(q) and lam < 1e-4
        system = BranchPoint(run.run)
        z = system.start(eps, q, D)
        f, kphi, fe = system._parts(z)
        J = system.jacobian(z, fe)
        n = system.n
        steps = np.concatenate([np.full(n, 1e-6 * t), np.full(n, 1e-4), [1e-6], [1e-6 * t]])
        Jfd = np.empty_like(J)
        for k in range(2 * n + 2):
            dz = np.zeros_like(z)
            dz[k] = steps[k]
            Jfd[:, k] = (system.residual(z + dz) - system.residual(z - dz)) / (2.0 * steps[k])
        blocks = [slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + 2)]
        for rows in (slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + 1), slice(2 * n + 1, 2 * n + 2)):
            for cols in blocks:
                scale = np.max(np.abs(Jfd[rows, cols]))
                assert np.max(np.abs(J[rows, cols] - Jfd[rows, cols])) <= 1e-4 * scale, (rows, cols)
        # and the blocks are not trivially zero where the system couples
        assert np.max(np.abs(J[n:2 * n, :n])) > 0 and np.max(np.abs(J[2 * n + 1, :n])) > 0
    finally:
        run.close()
