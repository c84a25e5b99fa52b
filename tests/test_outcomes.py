"""Outcomes on both sides of D* (dynamic protocol, default settings), and no-contact."""
import json

import numpy as np
import pytest
from click.testing import CliRunner

import beadchain as bc
from beadchain.model import theory
from beadchain.cli import main


@pytest.mark.parametrize("N,D,expected", [(2, 0.10, "thick"), (2, 0.14, "thin"), (62, 0.12, "thick"), (62, 0.18, "thin")])
def test_outcome_both_sides(example_pair, N, D, expected):
    t, T = example_pair
    r = bc.run(bc.Scene(t, T, N, D))
    assert r.outcome == expected
    assert 0 < r.eps_contact <= r.eps_snap <= r.eps_decided
    # stopped once certain: the last simulated step is the check that decided it
    n = r.numerics
    assert r.steps * n["rate"] * n["dt"] == pytest.approx(r.eps_decided, abs=n["rate"] * n["dt"] * 1.01)
    assert r.eps_decided < n["eps_max"]
    s = r.series
    # the snapped beam's deflection changed sign; the other kept the side the pair ended on
    if expected == "thick":
        assert s[:, 2].min() < 0 < s[-1, 2] and s[-1, 1] > 0
    else:
        assert s[-1, 1] < 0 and s[-1, 2] < 0
    # contact only after both beams deflected toward each other
    first = np.argmax(s[:, 3] > 0)
    assert s[first, 1] > 0 and s[first, 2] < 0


def test_far_apart_is_no_contact(example_pair):
    t, T = example_pair
    r = bc.run(bc.Scene(t, T, 2, 0.5, protocol=bc.Protocol(eps_max=0.02)))
    assert r.outcome == "no-contact"
    assert r.eps_contact is None and r.eps_snap is None
    # both beams buckled freely toward each other and stayed apart
    assert r.series[-1, 1] > 0 > r.series[-1, 2]
    assert r.series[-1, 0] >= 0.02 * 0.999


def test_contact_before_thick_buckles_is_thick(example_pair):
    """Small D: contact below the thick beam's eps_b; contact sets its direction (+x)."""
    t, T = example_pair
    r = bc.run(bc.Scene(t, T, 2, 0.09))
    assert r.eps_contact < theory.buckling_strain(T, 2)
    assert r.outcome == "thick"


def test_cli_json_keys(example_pair):
    t, T = example_pair
    res = CliRunner().invoke(main, ["run", "--t", str(t), "--T", str(T), "--N", "2", "--D", "0.10", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    for key in ("outcome", "eps_contact", "eps_snap", "steps", "dt", "wall_s"):
        assert key in d
    assert d["outcome"] == "thick" and d["steps"] > 0


def test_cli_text_output(example_pair):
    t, T = example_pair
    res = CliRunner().invoke(main, ["run", "--t", str(t), "--T", str(T), "--N", "2", "--D", "0.14"])
    assert res.exit_code == 0, res.output
    assert "outcome      thin" in res.output and "limited by" in res.output


@pytest.mark.parametrize("N,D", [(2, 0.10), pytest.param(2, 0.14, marks=pytest.mark.slow), (4, 0.10),
                                 pytest.param(4, 0.14, marks=pytest.mark.slow)])
def test_quasistatic_agrees_with_dynamic(example_pair, N, D):
    """Two protocols, one model: same outcome, contact and snap strains within 2%.

    At a slow rate (rate_factor 0.005): with the push of 3e-4 the dynamic contact strain lags
    the quasi-static one because the buckling amplitude grows from a small seed (measured at
    N = 2, D = 0.10: 2.3% at rate_factor 0.02, 0.95% at 0.005; eps_s within 0.1% at both)."""
    t, T = example_pair
    dyn = bc.run(bc.Scene(t, T, N, D, protocol=bc.Protocol(rate_factor=0.005)))
    qs = bc.run(bc.Scene(t, T, N, D, protocol=bc.Protocol(protocol="quasistatic")))
    assert qs.outcome == dyn.outcome
    assert qs.eps_contact == pytest.approx(dyn.eps_contact, rel=0.02)
    if dyn.eps_contact > theory.buckling_strain(T, N):
        # a real snap of buckled beams: the two protocols agree on where it happens
        assert qs.eps_snap == pytest.approx(dyn.eps_snap, rel=0.02)
    else:
        # contact before the thick beam buckles: contact pushes it over (MODEL.md: rate-sensitive);
        # quasi-statically at once (within a few event tolerances of contact), dynamically close by
        assert qs.eps_contact <= qs.eps_snap <= qs.eps_contact + 20 * qs.numerics["check_strain"]
        assert dyn.eps_snap == pytest.approx(qs.eps_snap, rel=0.02)


@pytest.mark.parametrize("N,D,side", [(2, 0.0723, "thick"), (2, 0.0725, "thin"), (4, 0.0755, "thick"), (4, 0.0758, "thin")])
def test_check_floor_only_observes(monkeypatch, N, D, side):
    """The checks (samples, outcome halts) look at the run and change nothing in it: with the
    floor on the steps between them at 100 and at numerics.MIN_CHECK_STEPS (400), a run on
    either side of D* at (0.015, 0.045) ends the same way, first touches at the same strain (to
    round-off: the strain variable sums LAMMPS's `time` over differently cut runs) and snaps
    at the same strain to within one sample of the coarser checks."""
    from beadchain.engine import numerics

    assert numerics.MIN_CHECK_STEPS == 400
    scene = bc.Scene(0.015, 0.045, N, D, protocol=bc.Protocol(decide_early=False))
    coarse = bc.run(scene)
    monkeypatch.setattr(numerics, "MIN_CHECK_STEPS", 100)
    fine = bc.run(scene)
    assert coarse.numerics["check_every_after"] == 400 > fine.numerics["check_every_after"]
    assert coarse.outcome == fine.outcome == side  # D* = 0.07240 (N = 2), 0.07563 (N = 4)
    assert coarse.eps_contact == pytest.approx(fine.eps_contact, rel=1e-12)
    n = coarse.numerics
    assert abs(coarse.eps_snap - fine.eps_snap) <= n["rate"] * n["dt"] * n["check_every_after"]
    assert len(coarse.series) < len(fine.series)


def test_the_outcome_rule_on_one_sample_is_the_rule_on_arrays():
    """The state code of one sample (the continuation's, with the thresholds at its strain) and of
    the array rule are the rule of MODEL.md (a beam flipped past half a free beam's deflection; the
    thick beam's snap counts while the thin one still bows to +x, the thin one's while the thick one
    bows to -x; both flipped: apart) on every combination of each beam short of, at and past its
    threshold, on both sides; each code occurs: 0 undecided, 1 thick, 2 thin, 3 apart."""
    from beadchain.model.outcome import code, state, threshold

    num = dict(eb_thin=0.002, eb_thick=0.01, floor_thin=0.0002, floor_thick=0.001)
    eps = np.array([0.001, 0.012, 0.05])
    seen = set()
    for e in eps:
        th_thin = float(threshold(e, num["eb_thin"], num["floor_thin"]))
        th_thick = float(threshold(e, num["eb_thick"], num["floor_thick"]))
        values_thin = [-2 * th_thin, -th_thin, -0.5 * th_thin, 0.0, 0.5 * th_thin, 2 * th_thin]
        values_thick = [-2 * th_thick, -0.5 * th_thick, 0.0, th_thick, 2 * th_thick]
        grid = np.array([(a, b) for a in values_thin for b in values_thick])
        codes = state(np.full(len(grid), e), grid[:, 0], grid[:, 1], num)
        for (a, b), got in zip(grid, codes):
            thin_flipped, thick_flipped = a < -th_thin, b > th_thick  # past half a free beam's deflection
            expected = (3 if thin_flipped and thick_flipped else 1 if thick_flipped and a > 0
                        else 2 if thin_flipped and b < 0 else 0)
            assert got == expected
            assert int(code(float(a), float(b), th_thin, th_thick)) == expected
            seen.add(expected)
    assert seen == {0, 1, 2, 3}
