"""The verification of a D* on stand-ins: outcome functions whose switch moves with the push,
the rate and the imperfection, as the real runs' do."""
import math

import pytest

from beadchain.search.convergence import JOINT, MAX_LEVELS, converge, refine, variants
from beadchain.model.scene import DEFAULT_IMPERFECTION, Protocol
from beadchain.search.bisect import Searcher

DMIN = 0.0251


def switch_of(p: Protocol, push_slope=2.0, rate_slope=0.01, delay=3e-3, seed_slope=4e-4, push_log=0.0):
    """A model switch: D*(settings) -> limit 0.074 as push, rate -> 0 with an imperfection present.

    A symmetric run (imperfection 0) leaves late (delay); with an imperfection the delay shrinks
    like the log of the seed and vanishes with the rate, as a slow passage through a bifurcation."""
    d = 0.074 + push_slope * p.push + rate_slope * p.rate_factor
    if p.imperfection == 0:
        d += delay
    else:
        d += seed_slope * p.rate_factor / 0.08 * math.log10(DEFAULT_IMPERFECTION / p.imperfection + 1.0)
    if push_log:
        d += push_log * math.log10(p.push / 3e-4)
    return d


def harness(switch=None, **kw):
    """search and run on a stand-in switch: ``switch(protocol)``, or switch_of with ``kw``."""
    calls = []
    switch = switch or (lambda p: switch_of(p, **kw))

    def run(jobs):
        calls.append(len(jobs))
        return [dict(outcome="thick" if D < switch(p) else "thin", eps_contact=0.01) for p, D in jobs]

    def search(p, guess, spread, seed):
        s = Searcher(lambda Ds: run([(p, D) for D in Ds]), dmin=DMIN, tol=1e-4, workers=2)
        s.seed(seed)
        return s.search(guess, spread, min_step=spread)

    return search, run, calls


def test_checks_catch_push_and_rate_and_the_result_brackets_the_limit():
    search, run, _ = harness()
    v = converge(search, run, Protocol(push=3e-3, rate_factor=0.08), 0.075, 0.03, check_strain=1e-5)
    assert v.status == "converged"
    final = v.final
    limit_shift = abs(switch_of(final.protocol) - 0.074)
    # the final settings' switch is inside the bracket, and the limit within err of the mid-point
    assert final.lo < switch_of(final.protocol) <= final.hi
    assert abs(final.dstar - 0.074) <= v.err + limit_shift
    assert abs(final.dstar - 0.074) < 2e-4
    # the push was refined (2 x 3e-3 = 6e-3 is far outside a 1e-4 bracket), so was the rate
    assert final.protocol.push < 3e-3 and final.protocol.rate_factor < 0.08
    assert len(v.levels) >= 2 and v.levels[0].flipped
    # every check is recorded: six per level (3 settings x 2 ends) plus one probe per flipped
    # setting, plus both ends at the rate check's rate with the imperfection / 10 where the rate
    # moved D* beyond the probe; here the rate's effect is the rate's own, so that joint check
    # flips as well and never stops a refinement; where an end flipped at the last level, the
    # probe bracketed that check's D* within the tolerance of the mid-point
    for lv in v.levels:
        joint = [c for c in lv.checks if c.setting == JOINT]
        assert len(joint) == (2 if "rate" in lv.shifted and lv.big("rate") else 0)
        assert len(lv.checks) == 6 + len(lv.shifted) + len(joint)
        assert not lv.explained
    assert any(c.setting == JOINT and not c.held for c in v.checks)
    assert set(final.shifted) == set(final.flipped)
    assert all(not final.big(k) and abs(final.shift(k)) <= 0.5e-4 for k in final.shifted)
    for k, (lo, hi) in final.shifted.items():  # the probe's bracket holds the check's own switch
        q = {n: qq for n, _, qq in variants(final.protocol, 1e-5)}[k]
        assert lo < switch_of(q) <= hi
    assert {c.setting for c in v.checks} == {"push", "rate", "imperfection", JOINT}
    # err: half-width + the largest distance to a checked setting's D* (at least the half-width)
    assert v.err == pytest.approx(0.5 * (final.hi - final.lo) + final.hidden())
    assert v.err >= final.hi - final.lo
    assert v.err < 1e-4  # a converged D*'s err is below tol: flipped checks are accepted within tol / 2


def test_checks_that_each_move_dstar_by_less_than_tol_but_add_up_are_refined():
    """Push / 10 and rate / 4 each move the switch by about 0.7 tol, in opposite directions, and
    the rate keeps moving it beyond its first step (as N = 4 (0.02, 0.03) did): accepting each
    shift below tol left the default 1.07 tol from the converged value there.  Accepted only
    within tol / 2, the settings are refined until err < tol, and the limit is within err."""
    def switch(p):  # the limit 0.059913, plus a push effect, minus a rate effect ~ sqrt(rate)
        return 0.059913 + 7e-5 * p.push / 3e-4 - 1.8e-4 * (p.rate_factor / 0.08) ** 0.5

    search, run, _ = harness(switch)
    first = Protocol(push=3e-4, rate_factor=0.08)
    v = converge(search, run, first, 0.0599, 0.03, check_strain=1e-5)
    limit = 0.059913
    # one step of each: push / 10 moves -6.3e-5, rate / 4 moves +9e-5, both below tol
    assert abs(switch(first.replace(push=3e-5)) - switch(first)) < 1e-4
    assert abs(switch(first.replace(rate_factor=0.02)) - switch(first)) < 1e-4
    assert abs(switch(first) - limit) > 1e-4  # ... but the first settings' switch is off by more
    assert v.status == "converged" and len(v.levels) >= 2
    assert v.err < 1e-4
    final = v.final.protocol
    assert abs(v.final.dstar - limit) <= v.err + abs(switch(final) - limit)
    assert abs(v.final.dstar - limit) <= 1e-4


def test_a_switch_that_moves_with_the_push_for_good_is_reported_as_such():
    search, run, _ = harness(push_slope=0.0, push_log=2e-3)  # moves 2e-3 per decade of push, forever
    v = converge(search, run, Protocol(), 0.075, 0.03, check_strain=1e-5)
    assert v.status == "push-dependent"
    assert "PUSH-DEPENDENT" in v.note
    assert v.err > 4e-3  # the spread of the trend, not a bracket half-width
    pushes = [lv.protocol.push for lv in v.levels]
    assert pushes == sorted(pushes, reverse=True) and pushes[-1] < pushes[0] / 100


def _order_of_limits(p, bias=1e-4):
    """A switch whose rate effect is small (0.02 x rate_factor) and whose imperfection biases it
    more the slower the run (bias x (imperfection / 1e-4) x (3.125e-4 / rate_factor)^2), as at
    N = 62 (0.025, 0.03): at a fixed imperfection, rate -> 0 runs away from the model's limit
    0.079 (imperfection -> 0 with the rate)."""
    return (0.079 + 2.0 * p.push + 0.02 * p.rate_factor
            + bias * (p.imperfection / 1e-4) * (3.125e-4 / p.rate_factor) ** 2)


def test_a_rate_flip_that_is_the_imperfections_bias_is_explained_by_moving_both():
    search, run, _ = harness(_order_of_limits)
    v = converge(search, run, Protocol(push=3e-6, rate_factor=0.08), 0.0805, 0.03, check_strain=1e-5)
    assert v.status == "converged"
    last = v.final
    # the last settings' rate check moved D* beyond the probe (the bias at rate / 4 is 16x), and
    # both ends held with the imperfection / 10 as well: not refined, the flip explained
    assert last.big("rate") and last.explained == ["rate"]
    joint = [c for c in last.checks if c.setting == JOINT]
    assert len(joint) == 2 and all(c.held for c in joint) and joint[0].value == pytest.approx(1e-5)
    # the earlier levels' rate flips were the rate's own: the joint check flipped there too
    assert all(not lv.explained for lv in v.levels[:-1])
    assert any(not c.held for lv in v.levels[:-1] for c in lv.checks if c.setting == JOINT)
    # the result lies within its err of the limit (and err below tol)
    assert v.err < 1e-4
    assert abs(last.dstar - 0.079) <= v.err
    assert "both ends held" in v.note


def test_without_the_joint_check_that_bias_would_never_converge():
    """The same switch, refined by the rate alone (the joint check's runs answered as the rate
    check's): the bias grows 16x per level and the search runs out of settings."""
    search, run, _ = harness(_order_of_limits)

    def run_rate_only(jobs):  # the joint check sees the imperfection the rate check had
        return run([(q.replace(imperfection=1e-4) if q.imperfection == 1e-5 else q, D) for q, D in jobs])

    v = converge(search, run_rate_only, Protocol(push=3e-6, rate_factor=0.08), 0.0805, 0.03, check_strain=1e-5)
    assert v.status == "not-converged" and len(v.levels) == MAX_LEVELS
    assert v.final.big("rate") and v.final.shift("rate") > 0  # the bias, up, beyond the probe


def test_a_symmetric_run_is_caught_by_the_imperfection_check():
    search, run, _ = harness()
    v = converge(search, run, Protocol(push=3e-5, rate_factor=0.005, imperfection=0.0), 0.075, 0.03, check_strain=1e-5)
    first = v.levels[0]
    assert "imperfection" in first.flipped  # the symmetric run's switch was 3e-3 late
    assert v.levels[1].protocol.imperfection == DEFAULT_IMPERFECTION
    assert v.status == "converged" and abs(v.final.dstar - 0.074) < 2e-4


def test_settings_already_converged_cost_one_round_of_checks():
    search, run, calls = harness(push_slope=0.0, rate_slope=0.0, seed_slope=0.0)
    v = converge(search, run, Protocol(), 0.075, 0.03, check_strain=1e-5)
    assert v.status == "converged" and len(v.levels) == 1 and len(v.checks) == 6
    assert calls[-1] == 6  # all six checks in one batch


def test_variants_and_refinement_rules():
    p = Protocol(push=3e-4, rate_factor=0.08, imperfection=1e-4)
    names = {n: (v, q) for n, v, q in variants(p, 1e-5)}
    assert names["push"][1].push == pytest.approx(3e-5)
    assert names["rate"][1].rate_factor == pytest.approx(0.02)
    assert names["imperfection"][1].imperfection == pytest.approx(1e-5)
    assert refine(p, ["imperfection"], 1e-5).rate_factor == pytest.approx(0.02)  # dynamics: slower passage
    qs = Protocol(protocol="quasistatic")
    checks = dict((n, (v, q)) for n, v, q in variants(qs, 1e-5))
    assert list(checks) == ["step", "newton", "fd", "kick", "damping x2", "damping /2"]
    assert checks["step"][0] == pytest.approx(2.5e-6)
    assert checks["newton"][1].force_tol == pytest.approx(qs.force_tol / 10)
    assert checks["fd"][1].fd_step == pytest.approx(qs.fd_step / 10)
    assert checks["kick"][1].kick == pytest.approx(qs.kick / 10)
    assert checks["damping x2"][1].damping_ratio == pytest.approx(2 * qs.damping_ratio)
    assert checks["damping /2"][1].damping_ratio == pytest.approx(qs.damping_ratio / 2)
    assert refine(qs, ["step", "kick"], 1e-5) == qs.replace(check_strain=2.5e-6, kick=qs.kick / 10)
    assert refine(qs, ["damping x2"], 1e-5) == qs  # the damping is measured, never refined
    assert refine(Protocol(rate=1e-4), ["rate"], 1e-5).rate == pytest.approx(2.5e-5)
    # a rate refinement keeps the shared approach; a smaller push then slows it to the rate after contact
    slow = refine(p, ["rate"], 1e-5)
    assert slow.rate_factor == pytest.approx(0.02) and slow.approach_rate_factor == pytest.approx(0.08)
    push = dict((n, q) for n, _, q in variants(slow, 1e-5))["push"]
    assert push.push == pytest.approx(3e-5) and push.approach_rate_factor is None and push.rate_factor == pytest.approx(0.02)
    assert refine(slow, ["push", "rate"], 1e-5).approach_rate_factor == pytest.approx(0.02)
    # the approach slows / 4 per push step, not below the rate after contact
    slower = Protocol(push=3e-4, rate_factor=0.00125, approach_rate_factor=0.08)
    push = dict((n, q) for n, _, q in variants(slower, 1e-5))["push"]
    assert push.approach_rate_factor == pytest.approx(0.02) and push.rate_factor == pytest.approx(0.00125)
    assert dict((n, q) for n, _, q in variants(Protocol(), 1e-5))["push"].approach_rate_factor is None


def test_settings_without_a_clean_switch_are_kept_as_an_unclean_level_and_the_push_refined():
    """At push 3e-4 the stand-in's outcome turns between thick and thin every 5e-5 of D (N = 4
    (0.01, 0.1) gave thin, thick, thin at 0.15028, 0.15073, 0.1512: the push, removed at contact
    while the thick beam buckles, decides there); from push 3e-5 on it switches once.  The search keeps the unclean settings as a
    level, goes on with push / 10 and converges to the limit; where every push allowed stays
    unclean, it ends with the error."""
    from beadchain.errors import UncleanSwitchError

    def bands(D):  # thick and thin in turn every 5e-5 of D
        return "thick" if int(D * 2e4) % 2 else "thin"

    def outcome(p, D):
        return bands(D) if p.push > 1e-4 else ("thick" if D < switch_of(p) else "thin")

    search, run = _harness_of(outcome)
    v = converge(search, run, Protocol(push=3e-4, rate_factor=0.08), 0.0748, 0.01, check_strain=1e-5)
    assert v.levels[0].unclean and "switch cleanly" in v.levels[0].unclean and math.isnan(v.levels[0].lo)
    assert v.levels[0].to_dict()["dstar"] is None
    assert v.status == "converged" and v.final.protocol.push <= 3e-5 and v.levels[1].protocol.push == pytest.approx(3e-5)
    assert v.final.lo < switch_of(v.final.protocol) <= v.final.hi and abs(v.final.dstar - 0.074) < 2e-4

    search, run = _harness_of(lambda p, D: bands(D))  # never clean
    with pytest.raises(UncleanSwitchError, match="after settings"):
        converge(search, run, Protocol(push=3e-4, rate_factor=0.08), 0.0748, 0.01, check_strain=1e-5)


def _harness_of(outcome, snap=0.02, contact=0.01):
    """search and run on ``outcome(p, D)``; runs report a contact and (unless decided early as
    thin) a snap strain, as real runs do."""
    def run(jobs):
        out = []
        for p, D in jobs:
            o = outcome(p, D)
            out.append(dict(outcome=o, eps_contact=contact, eps_snap=None if (o == "thin" and p.decide_early) else snap))
        return out

    def search(p, guess, spread, seed):
        s = Searcher(lambda Ds: run([(p, D) for D in Ds]), dmin=DMIN, tol=1e-4, workers=2)
        s.seed(seed)
        return s.search(guess, spread, min_step=spread)
    return search, run


@pytest.mark.parametrize("harmful_after", [0.014, 0.018])
def test_a_refined_rate_starts_before_the_snap_and_the_window_check_catches_a_late_start(harmful_after):
    """Where the rate is refined (N >= 16), the refined search keeps the approach rate after
    contact up to half way to the snap (contact 0.01, snap 0.02: slow_from 0.015).  A stand-in
    whose switch moves by 3e-4 when the slow rate starts after ``harmful_after``: at 0.014 the
    window check (the slow rate from contact) flips an end, and the search goes on slow from
    contact; at 0.018 the window holds and is kept.  Either way the result brackets the limit."""
    from beadchain.search.convergence import slow_from

    assert slow_from([dict(eps_contact=0.01, eps_snap=0.02), dict(eps_contact=0.011, eps_snap=None)]) == pytest.approx(0.015)
    assert slow_from([dict(eps_contact=0.01, eps_snap=0.02)], before=0.012) == 0.012  # never later than before
    assert slow_from([dict(eps_contact=0.01, eps_snap=None)], before=None) is None

    def switch(p):
        late = p.slow_from is not None and p.slow_from > harmful_after
        return switch_of(p) + (3e-4 if late else 0.0)

    search, run = _harness_of(lambda p, D: "thick" if D < switch(p) else "thin")
    v = converge(search, run, Protocol(rate_factor=0.08), 0.0748, 0.01, check_strain=1e-5, N=62)
    assert v.status == "converged"
    windowed = [lv for lv in v.levels if lv.protocol.slow_from is not None]
    assert windowed and windowed[0].protocol.slow_from == pytest.approx(0.015)
    assert all(lv.protocol.rate_factor < 0.08 for lv in windowed)  # only where the rate was refined
    assert any(c.setting == "window" for lv in windowed for c in lv.checks)
    if harmful_after < 0.015:
        assert "window" in windowed[0].flipped and windowed[0].big("window")
        assert v.final.protocol.slow_from is None
    else:
        assert v.final.protocol.slow_from == pytest.approx(0.015)
        assert all(c.held for c in v.final.checks if c.setting == "window")
    assert v.final.lo < switch(v.final.protocol) <= v.final.hi and abs(v.final.dstar - 0.074) < 2e-4
    # N = 4: the refined rate runs slow from contact
    v4 = converge(search, run, Protocol(rate_factor=0.08), 0.0748, 0.01, check_strain=1e-5, N=4)
    assert all(lv.protocol.slow_from is None for lv in v4.levels)


def test_an_early_decision_the_full_run_would_not_make_is_caught_and_the_search_runs_in_full():
    """A stand-in whose early decision calls 'thin' 3e-4 below the full run's switch: the early
    check (the thin end in full) flips it, its probe shows the shift beyond tol / 2, and the
    search goes on in full, at the full runs' switch; the thick end is the search's own run."""
    def outcome(p, D):
        s = switch_of(p, push_slope=0.0, rate_slope=0.0, seed_slope=0.0)
        return "thick" if D < s - (3e-4 if p.decide_early else 0.0) else "thin"

    search, run = _harness_of(outcome)
    v = converge(search, run, Protocol(rate_factor=0.08, decide_early=True), 0.0748, 0.01, check_strain=1e-5, N=62)
    first = v.levels[0]
    assert first.protocol.decide_early and "early" in first.flipped and first.big("early")
    early = [c for c in first.checks if c.setting == "early"]
    assert {c.expected for c in early} == {"thick", "thin"}
    assert [c.held for c in early if c.D == first.hi] == [False]
    assert v.status == "converged" and not v.final.protocol.decide_early
    assert not any(c.setting == "early" for c in v.final.checks)  # nothing decided early to check
    assert abs(v.final.dstar - 0.074) < 1e-4


def test_a_quasistatic_search_refines_its_strain_step_and_reports_a_damping_dependence():
    """Stand-ins for the continuation's checks.  A switch that moves with the event tolerance
    (check_strain) is refined / 4 until the step check moves it by less than tol / 2, and never
    gets a slow window; a switch that moves with the snap's damping by more than that is reported
    as damping-dependent (the damping belongs to the model's dynamics: there is no limit to refine
    toward), with no error bar."""
    def by_step(p):
        return 0.074 + 20.0 * (p.check_strain or 1e-5)

    search, run, _ = harness(switch=by_step)
    v = converge(search, run, Protocol(protocol="quasistatic"), 0.075, 0.03, check_strain=1e-5, N=62)
    assert v.status == "converged" and len(v.levels) >= 2
    assert all(lv.protocol.slow_from is None for lv in v.levels)
    assert v.final.protocol.check_strain < 1e-5 and v.err < 1e-4
    assert abs(v.final.dstar - 0.074) <= v.err + 20.0 * v.final.protocol.check_strain

    def by_damping(p):
        return 0.074 + 1e-3 * (p.damping_ratio - 0.5)

    search, run, _ = harness(switch=by_damping)
    v = converge(search, run, Protocol(protocol="quasistatic"), 0.075, 0.03, check_strain=1e-5, N=62)
    assert v.status == "damping-dependent" and v.err == math.inf and "DAMPING" in v.note
