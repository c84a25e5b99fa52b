"""Stability on stiff and extreme cases.

Every cell either gives the same outcome with half the timestep, or ends with a clear
error naming the limit that was hit (timestep, step or time budget, eps_max, overlap).
Never NaN, never a silent wrong outcome, never a hang: each run has a wall-time budget.
The default suite runs a slice; `pytest -m slow` runs the whole matrix.  With
BEADCHAIN_MATRIX_LOG=FILE each cell's result and wall time are appended to FILE as JSON.
"""
import json
import math
import os
import time

import pytest

import beadchain as bc
from beadchain.errors import BudgetExceededError, ParameterError, SimulationError

BASE = dict(t=0.026, T=0.072, N=4, Ec=1e4)


def cell(t=BASE["t"], T=BASE["T"], N=BASE["N"], Ec=BASE["Ec"], D="mid"):
    s = t + T
    Dv = {"contact": 0.5 * s * 1.001, "mid": 1.3 * s, "far": s + 0.5}[D] if isinstance(D, str) else D
    return dict(t=t, T=T, N=N, Ec=Ec, D=Dv, label=f"t={t:g} T={T:g} N={N} Ec={Ec:g} D={D}")


MATRIX = (
    [cell(Ec=e) for e in (1e3, 1e4, 1e6, 1e8)]
    + [cell(t=0.002, T=0.0055), cell(t=0.01, T=0.0277), cell(t=0.1, T=0.2)]
    + [cell(t=0.01, T=0.0105), cell(t=0.01, T=0.02), cell(t=0.01, T=0.1)]
    + [cell(N=n) for n in (2, 3, 8, 62, 128, 200)]
    + [cell(N=n, D=d) for n in (2, 62) for d in ("contact", "far")]
    + [cell(N=2, Ec=1e8, D="contact"), cell(N=62, Ec=1e8)]
)
SLICE = [cell(N=2, Ec=1e3), cell(N=2, Ec=1e6), cell(N=3), cell(N=2, D="contact"), cell(N=2, D="far"),
         cell(t=0.01, T=0.0105, N=2), cell(t=0.1, T=0.2, N=2)]

# what a clear error names: the flag or the parameter to change (a LAMMPS failure's part after
# "likely cause:", whose scene description names Ec= in every message and so proves nothing)
FLAGS = ("--dt-factor", "--wall-limit", "--max-steps", "--eps-max", "--Ec", "--rate", "must be", "a larger D")


def clear(msg: str) -> bool:
    """Does the message say what to change?  A LAMMPS failure must carry a hint of its own, not the
    generic "see the LAMMPS message"; a budget or parameter error names its flag or range."""
    cause = msg.split("likely cause:", 1)[1] if "likely cause:" in msg else msg
    return "see the LAMMPS message" not in cause and any(flag in cause for flag in FLAGS)


def test_the_clear_error_check_refuses_a_message_without_a_cause():
    """The check itself, against deliberately broken messages: a LAMMPS failure with the generic
    hint, or one that only describes the scene, is not clear; the hints the drivers give are."""
    scene = "LAMMPS failed for scene.t=0.026, scene.T=0.072, N=4, D=0.1, Ec=10000.0 (dt = 0.01, limited by contact)"
    assert not clear(f"{scene}: ERROR: Bond atoms missing -- likely cause: see the LAMMPS message")
    assert not clear(f"{scene}: ERROR: something")
    assert clear(f"{scene}: ERROR: Out of range atoms -- likely cause: the timestep is too large (lower --dt-factor)")
    assert clear("run exceeded its wall-time budget of 1 s (--wall-limit) at eps = 0.01; raise --wall-limit")


def _check(c, wall_limit):
    record = dict(cell=c["label"])
    start = time.perf_counter()
    outcomes = []
    try:
        for factor in (1.0, 0.5):
            proto = bc.Protocol(dt_factor=bc.Protocol.dt_factor * factor, wall_limit=wall_limit)
            r = bc.run(bc.Scene(c["t"], c["T"], c["N"], c["D"], Ec=c["Ec"], protocol=proto))
            assert r.series is None or all(math.isfinite(v) for v in r.series.ravel())
            outcomes.append(r.outcome)
        record.update(result="same" if outcomes[0] == outcomes[1] else "DIFFERENT", outcomes=outcomes)
    except (BudgetExceededError, SimulationError, ParameterError) as exc:
        msg = str(exc)
        record.update(result="error", error=type(exc).__name__, message=msg[:300], outcomes=outcomes)
        assert clear(msg), f"unclear error for {c['label']}: {msg}"
    record["wall_s"] = round(time.perf_counter() - start, 2)
    log = os.environ.get("BEADCHAIN_MATRIX_LOG")
    if log:
        with open(log, "a") as fh:
            fh.write(json.dumps(record) + "\n")
    if record["result"] != "error":
        assert outcomes[0] == outcomes[1], f"{c['label']}: {outcomes[0]} with dt, {outcomes[1]} with dt/2"
    return record


@pytest.mark.parametrize("c", SLICE, ids=lambda c: c["label"])
def test_stability_slice(c):
    _check(c, wall_limit=120)


@pytest.mark.slow
@pytest.mark.parametrize("c", MATRIX, ids=lambda c: c["label"])
def test_stability_matrix(c):
    _check(c, wall_limit=900)


def test_stiff_contact_timestep_and_cost_reported():
    from beadchain.engine.numerics import resolve

    soft = resolve(bc.Scene(0.026, 0.072, 62, 0.15, Ec=1e4))
    stiff = resolve(bc.Scene(0.026, 0.072, 62, 0.15, Ec=1e8))
    assert stiff.dt_limit == "contact" and stiff.dt < soft.dt / 10
    assert "limited by contact" in stiff.cost_summary() and stiff.est_seconds > 10 * soft.est_seconds


def test_budget_is_a_clear_error():
    with pytest.raises(BudgetExceededError, match="wall-time budget"):
        bc.run(bc.Scene(0.026, 0.072, 62, 0.15, protocol=bc.Protocol(wall_limit=0.5)))


def test_a_quasistatic_run_reports_its_numerics():
    """A quasi-static run says what its continuation did (strain steps, force calls, Hessians,
    Newton iterations, the snaps' MD steps, every loss of stability and how it was left), and the
    report survives the result's dict form."""
    res = bc.run(bc.Scene(0.026, 0.072, 2, 0.10, protocol=bc.Protocol(protocol="quasistatic")))
    d = res.diagnostics
    assert d["strain_steps"] == res.steps > 10 and d["force_calls"] > d["hessians"] > 0
    assert d["events"] and d["events"][-1]["kind"] == "snap" and d["snap_md_steps"] > 0
    assert bc.RunResult.from_dict(res.to_dict()).diagnostics == d
