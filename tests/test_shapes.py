"""Snap shapes at the bracket ends, the sweep row's final settings, and the extrapolation in N."""
import json
import sqlite3
from dataclasses import asdict

import numpy as np
import pytest

import beadchain as bc
from beadchain.errors import ParameterError
from beadchain.study.nconv import extrapolate, fit_power
from beadchain.study.shapes import EndShape, SHAPE_MAX_RATE_FACTOR, SnapShapes, final_protocol, shape_protocol, snap_shapes
from beadchain.study.sweep import COLUMNS, connect, read_rows, write_row


def _row(t, T, N, lo, hi, rate_factor):
    p = json.dumps(dict(asdict(bc.Protocol()), rate_factor=rate_factor, decide_early=True))
    return dict(t=t, T=T, N=N, Ec=1e4, status="ok", lo=lo, hi=hi, dstar=0.5 * (lo + hi), final_protocol=p)


@pytest.mark.parametrize("t,T,lo,hi,rate,thick_shape", [
    # near-equal beams: the thick beam snaps asymmetrically (it tilts by about its buckled amplitude)
    (0.02, 0.025, 0.052941827286361966, 0.0530386367409324, 0.02, "asymmetric"),
    # T/t = 3: it snaps through its symmetric mode
    (0.02, 0.06, 0.100779715, 0.10087366750000001, 0.08, "symmetric"),
])
def test_snap_shapes_on_both_sides_of_dstar(tmp_path, t, T, lo, hi, rate, thick_shape):
    s = snap_shapes(_row(t, T, 4, lo, hi, rate), tmp_path)
    row = s.row()
    assert (row["outcome_lo"], row["outcome_hi"]) == ("thick", "thin")
    assert row["thick_shape_lo"] == thick_shape
    assert row["thin_shape_lo"] == "symmetric"  # the beam that does not snap keeps its shape
    assert row["thick_eps_snap_over_pandey"] == pytest.approx(row["eps_snap_lo"] / (6.73 * T * T))
    assert row["thin_eps_snap_over_pandey"] == pytest.approx(row["eps_snap_hi"] / (6.73 * t * t))
    assert s.protocol["rate_factor"] == rate and s.protocol["decide_early"] is False


def test_final_protocol_is_required_and_used():
    with pytest.raises(ParameterError, match="final_protocol"):
        final_protocol(dict(t=0.02, T=0.03, N=4))
    p = final_protocol(dict(final_protocol=json.dumps(dict(rate_factor=0.005, push=3e-5, decide_early=True))))
    assert (p.rate_factor, p.push, p.decide_early) == (0.005, 3e-5, False)


def test_shape_runs_slow_a_fast_first_rate_after_contact_only():
    fast = shape_protocol(_row(0.015, 0.09, 62, 0.16124, 0.16128, 0.32))
    assert (fast.rate_factor, fast.approach_rate_factor, fast.decide_early) == (SHAPE_MAX_RATE_FACTOR, 0.32, False)
    slow = shape_protocol(_row(0.02, 0.03, 62, 0.0736, 0.0737, 0.005))
    assert (slow.rate_factor, slow.approach_rate_factor) == (0.005, None)  # a refined rate is kept as it is
    given = json.dumps(dict(asdict(bc.Protocol()), rate=1e-3, rate_factor=0.32))
    assert shape_protocol(dict(final_protocol=given)).rate == 1e-3  # a rate the user fixed is kept


def test_an_end_that_did_not_snap_as_expected_has_no_snapping_shape():
    beams = {"thin": dict(shape="symmetric", eps_over_pandey=6.5), "thick": dict(shape="symmetric", eps_over_pandey=0.3)}
    s = SnapShapes(t=0.02, T=0.09, N=4, dstar=0.1426, protocol=asdict(bc.Protocol()), wall_s=1.0, ends=[
        EndShape("lo", 0.1426, "thick", 0.0175, beams), EndShape("hi", 0.1427, "thick", 0.0175, beams)])
    row = s.row()
    assert row["thick_eps_snap_over_pandey"] == 0.3
    assert row["thin_eps_snap_over_pandey"] is None  # the thick beam snapped at hi: no thin snap to report
    assert s.snapping("hi") == {}


def test_an_old_database_gains_the_final_protocol_column(tmp_path):
    db = tmp_path / "old.sqlite"
    old = [c for c in COLUMNS if c != "final_protocol"]
    conn = sqlite3.connect(db)
    conn.execute(f"CREATE TABLE results ({', '.join(c + (' TEXT PRIMARY KEY' if c == 'task_key' else '') for c in old)})")
    conn.execute("INSERT INTO results (task_key, t_thin, t_thick, N, status, dstar, err) "
                 "VALUES ('k', 0.02, 0.03, 2, 'ok', 0.06, 1e-4)")
    conn.commit()
    conn.close()
    rows = read_rows(db)
    assert rows[0]["final_protocol"] is None and rows[0]["t"] == 0.02
    conn = connect(db)
    assert write_row(conn, dict(task_key="k2", t=0.02, T=0.04, N=2, Ec=1e4, tol=1e-4, protocol="{}", status="ok",
                                dstar=0.07, err=1e-4, final_protocol='{"rate_factor": 0.02}'))
    assert {r["task_key"]: r["final_protocol"] for r in read_rows(db)}["k2"] == '{"rate_factor": 0.02}'


def test_extrapolation_recovers_the_limit_of_either_power_law():
    Ns = np.array([8, 16, 32, 62, 128])
    rng = np.random.default_rng(1)
    for p, a in ((1, -0.8), (2, -3.0)):
        err = np.full(len(Ns), 2e-4)
        lam = 1.48 + a / Ns**p + rng.normal(0, 2e-4, len(Ns))
        f = fit_power(Ns, lam, err, p)
        assert abs(f["lambda_inf"] - 1.48) < 3 * f["se"]
        ex = extrapolate(Ns, lam, err, n_min=16)
        # the quoted uncertainty covers the true limit whichever power the data follow
        assert abs(ex["lambda_inf"] - 1.48) <= ex["uncertainty"]
    # the wrong power misfits: its chi2_red is large when the data follow the other one
    lam = 1.48 - 3.0 / Ns**2
    assert fit_power(Ns[:4], lam[:4], np.full(4, 1e-5), 1)["chi2_red"] > 100


def test_extrapolation_refuses_too_few_points():
    with pytest.raises(ParameterError, match="n_min"):
        extrapolate([8, 16, 32], [1.4, 1.45, 1.47], [1e-3] * 3, n_min=32)
    with pytest.raises(ParameterError, match="err"):
        fit_power([16, 32], [1.4, 1.45], [0.0, 1e-3], 1)


def test_shape_and_n_convergence_figures_are_written(tmp_path):
    from beadchain.analysis.plots import lambda_vs_N_figure, shape_figures

    rows = [dict(N=62, t=0.02, T=T, ratio=T / 0.02, **{"lambda": 1.5}, err=1e-4, thick_anti_over_sym_lo=a,
                 thick_eps_snap_over_pandey=p, thin_eps_snap_over_pandey=5 * p)
            for T, a, p in ((0.03, 0.55, 1.1), (0.06, 0.01, 0.7))]
    paths = shape_figures(rows, tmp_path, N=62)
    assert {p.name for p in paths.values()} == {"snap_shapes_n62.png", "snap_shapes_n62.pdf"}
    nrows = [dict(N=N, t=0.02, T=0.06, dstar=0.08 * (1.53 - 1.0 / N), err=1e-4) for N in (16, 32, 62)]
    ex = {(0.02, 0.06): extrapolate([16, 32, 62], [r["dstar"] / 0.08 for r in nrows], [1e-4 / 0.08] * 3)}
    paths = lambda_vs_N_figure(nrows, ex, tmp_path, {"fem": {"lambda": 1.478, "err": 0.002}})
    assert all(p.exists() and p.stat().st_size > 1000 for p in paths.values()) and len(paths) == 2
