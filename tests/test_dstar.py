"""D* search logic on cheap stand-in outcome functions, and one real N = 2 search."""
import numpy as np
import pytest

import beadchain as bc
from conftest import regime_reference
from beadchain.model.scene import Protocol
from beadchain.search.dstar import Pair, Searcher, find_dstar
from beadchain.search.start import first_settings
from beadchain.errors import SearchError


def standin(dstar, contact_limit=None, unresolved_above=None, apart_at=None):
    def outcome(D):
        if contact_limit is not None and D > contact_limit:
            return "no-contact"
        if unresolved_above is not None and D > unresolved_above:
            return "unresolved"
        if apart_at is not None and abs(D - apart_at) < 0.01:
            return "apart"
        return "thick" if D < dstar else "thin"

    def evaluate(Ds):
        return [dict(outcome=outcome(D), eps_contact=0.01, eps_snap=0.02, wall_s=0.0) for D in Ds]

    return evaluate


@pytest.mark.parametrize("K", [1, 2, 4])
@pytest.mark.parametrize("guess", [0.05, 0.144, 0.4])
def test_brackets_and_converges(K, guess):
    s = Searcher(standin(0.1442), dmin=0.049, tol=1e-4, workers=K)
    lo, hi = s.search(guess)
    assert lo < 0.1442 <= hi and hi - lo <= 1e-4
    assert s.runs[lo]["outcome"] == "thick" and s.runs[hi]["outcome"] == "thin"


def test_multisection_K_reaches_same_bracket_in_fewer_rounds():
    rounds = {}
    for K in (1, 2, 4):
        s = Searcher(standin(0.1442), dmin=0.049, tol=1e-4, workers=K)
        lo, hi = s.search(0.14)
        assert lo < 0.1442 <= hi and hi - lo <= 1e-4
        rounds[K] = s.rounds
    assert rounds[4] < rounds[2] < rounds[1]


@pytest.mark.parametrize("dstar", [0.14941, 0.14950, 0.1510, 0.1450, 0.06, 0.3])
def test_narrow_start_steps_out_by_its_spread(dstar):
    # a start at a D* known from another protocol: first steps of the spread, not of 5%; the
    # steps double, so a D* far away is still bracketed, with at most twice the runs of a wide start
    s = Searcher(standin(dstar), dmin=0.049, tol=2e-5, workers=1)
    lo, hi = s.search(0.149457, spread=5e-4, min_step=5e-4)
    assert lo < dstar <= hi and hi - lo <= 2e-5
    wide = Searcher(standin(dstar), dmin=0.049, tol=2e-5, workers=1)
    wide.search(0.149457, spread=0.03)
    if abs(dstar - 0.149457) < 1e-4:
        assert len(s.runs) <= 4 < len(wide.runs)
    else:
        assert len(s.runs) <= 2 * len(wide.runs)


def test_first_guess_by_ratio_holds_the_measured_dstar_within_its_spread():
    """The first guess comes from this model's lambda by T/t (beadchain/data/lambda_measured.json): at
    every pair of the regime table whose T/t is a row of that N's table it is within its spread
    of the converged reference (also for the pairs at t + T = 0.15, which are not behind the
    table: lambda hardly moves with t + T at fixed T/t); between rows the spread widens with the
    change of lambda across the interval (N = 62, T/t 1.5 to 2, a step of 3.4%) and the guess lies
    between the rows'; outside the table it falls back to lambda_N with a 3% spread (T/t = 40; the
    search brackets outward from it)."""
    import csv
    import json
    from pathlib import Path

    from beadchain.search.bisect import SPREAD_MIN, first_guess

    root = Path(__file__).parents[1]
    table = json.loads((root / "beadchain" / "data" / "lambda_measured.json").read_text())["by_ratio"]
    rows = list(csv.DictReader((root / "data" / "results" / "regimes.csv").open()))
    inside = 0
    outside = []
    for r in rows:
        if not r["ref_dstar"]:
            continue
        t, T, N = float(r["t"]), float(r["T"]), int(r["N"])
        g, spread = first_guess(t, T, N)
        ratios = [ratio for ratio, _ in table[str(N)]]
        if not ratios[0] - 1e-3 <= T / t <= ratios[-1] + 1e-3:
            assert spread == 0.03, (N, t, T)  # beyond the table: lambda_N
            outside.append((N, t, T))
            continue
        row = any(abs(ratio - T / t) < 1e-3 for ratio in ratios)
        assert spread == SPREAD_MIN if row else SPREAD_MIN < spread <= 0.03, (N, t, T, spread)
        assert abs(g / float(r["ref_dstar"]) - 1.0) < spread, (N, t, T)
        inside += 1
    # every reference's T/t is a row of its N's table now (made from regimes.csv, whose N = 62
    # rows at T/t = 1.2, 1.4 and 10 it lacked before): between rows, a pair at T/t = 1.75
    assert inside == len([r for r in rows if r["ref_dstar"]]) >= 41 and outside == []
    g, spread = first_guess(0.02, 0.035, 62)  # T/t = 1.75, between the rows 1.5 and 2
    lam = dict((round(ratio, 4), value) for ratio, value in table["62"])
    assert 0.01 < spread <= 0.03 and lam[1.5] * 0.055 < g < lam[2.0] * 0.055
    assert first_guess(0.005, 0.2, 4)[1] == 0.03  # T/t = 40: beyond the table


def test_bad_spread_is_refused():
    with pytest.raises(bc.ParameterError, match="spread"):
        find_dstar(Pair(0.026, 0.072, 2), spread=0.7)


def test_no_contact_above_comes_down():
    # only thick below 0.15, no-contact above 0.16: the thin window is narrow
    s = Searcher(standin(0.15, contact_limit=0.16), dmin=0.049, tol=1e-4, workers=2)
    lo, hi = s.search(0.10)
    assert lo < 0.15 <= hi < 0.16


def test_unresolved_is_reported():
    s = Searcher(standin(0.30, unresolved_above=0.2), dmin=0.049, tol=1e-4)
    with pytest.raises(SearchError, match="eps-max"):
        s.search(0.19)


def test_apart_is_reported_not_folded():
    s = Searcher(standin(0.144, apart_at=0.144), dmin=0.049, tol=1e-4)
    with pytest.raises(SearchError, match="apart"):
        s.search(0.144)


def test_unclean_switch_is_reported():
    def evaluate(Ds):
        return [dict(outcome="thin" if 0.11 < D < 0.12 or D > 0.2 else "thick", wall_s=0.0) for D in Ds]

    s = Searcher(evaluate, dmin=0.049, tol=1e-4, workers=4)
    with pytest.raises(SearchError, match="switch"):
        s.search(0.12)


class VirtualWorkers:
    """K workers on a virtual clock: a run at D takes its outcome's wall (thick, thin), for the
    synchronous multi-section (a round takes its slowest run) and the asynchronous one (a
    Launcher: each run ends at its own time)."""

    def __init__(self, outcome, walls=(1.0, 1.0), K=2):
        self.outcome, self.walls, self.K = outcome, dict(zip(("thick", "thin"), walls)), K
        self.now, self.going, self.abandoned = 0.0, 0, []

    def _result(self, D):
        o = self.outcome([D])[0]
        return dict(o, wall_s=self.walls.get(o["outcome"], 1.0))

    def evaluate(self, Ds):
        rs = [self._result(D) for D in Ds]
        self.now += max(r["wall_s"] for r in rs) * -(-len(Ds) // self.K)
        return rs

    def start(self, D):
        self.going += 1
        assert self.going <= self.K  # never more runs than workers
        r = self._result(D)
        return [self.now + r["wall_s"], D, r, self.now]

    def wait(self, handles):
        self.now = max(self.now, min(h[0] for h in handles))
        done = [h for h in handles if h[0] <= self.now]
        self.going -= len(done)
        return [(h, h[2]) for h in done]

    def elapsed(self, handle):
        return self.now - handle[3]

    def abandon(self, handles):
        self.going -= len(handles)
        self.abandoned += [h[1] for h in handles]


def _virtual_search(dstar, walls, asynchronous, K=2, guess=0.1440, tol=1e-4, spread=0.003):
    vw = VirtualWorkers(standin(dstar), walls, K)
    s = Searcher(vw.evaluate, dmin=0.049, tol=tol, workers=K, launcher=vw if asynchronous else None)
    lo, hi = s.search(guess, spread=spread, min_step=spread)
    assert lo < dstar <= hi and hi - lo <= tol
    assert s.runs[lo]["outcome"] == "thick" and s.runs[hi]["outcome"] == "thin"
    return vw.now


@pytest.mark.parametrize("K", [2, 4])
@pytest.mark.parametrize("guess", [0.05, 0.144, 0.4])
@pytest.mark.parametrize("walls", [(1.0, 1.0), (0.1, 1.0), (1.0, 0.1)])
def test_the_asynchronous_multisection_brackets_and_converges(K, guess, walls):
    for dstar in (0.1442, 0.14401, 0.1439):
        _virtual_search(dstar, walls, True, K=K, guess=guess, spread=0.03)


def test_the_asynchronous_multisection_keeps_both_workers_busy_where_one_side_is_slow():
    """Where a thin-side run takes 10x a thick-side one (the very unequal beams' thin beam snaps
    slowly: 4.5 s against 0.45 s at N = 62 (0.01, 0.1)), the synchronous multi-section waits a
    whole thin run each round with one worker idle; starting each run as a worker frees ends the
    search in much less time, over D* anywhere in the first bracket.  With both sides alike it
    is no slower."""
    # D* across the first bracket, guess x (1 -+ 0.003), at two guesses (the bracket is 8.6 and
    # 10.3 x tol wide: two rounds of trisection suffice for the first, the second needs three)
    cases = [(D, g) for g in (0.144, 0.172) for D in np.linspace(0.997 * g, 1.003 * g, 41)]

    def mean_wall(walls, asynchronous):
        return np.mean([_virtual_search(D, walls, asynchronous, guess=g) for D, g in cases])

    for walls in ((0.1, 1.0), (1.0, 0.1)):  # measured: 0.70 and 0.76 of the synchronous wall
        assert mean_wall(walls, True) < 0.8 * mean_wall(walls, False)
    assert mean_wall((1.0, 1.0), True) <= mean_wall((1.0, 1.0), False)


def test_the_asynchronous_search_waits_only_for_a_run_inside_the_bracket():
    """A free worker waits for a run about to end only where its result moves the bracket; a run
    outside it (the bracket closed below it meanwhile) is not waited for.  The walls it expects
    leave out the first round, which bears the workers' start."""
    vw = VirtualWorkers(standin(0.1442), (1.0, 1.0))
    s = Searcher(vw.evaluate, dmin=0.049, tol=1e-4, workers=2, launcher=vw)
    s.seed({0.1436: dict(outcome="thick", wall_s=3.0), 0.1448: dict(outcome="thin", wall_s=3.0),
            0.1440: dict(outcome="thick", wall_s=1.0), 0.1446: dict(outcome="thin", wall_s=1.0)})
    assert s._walls() == (1.0, 1.0)
    inside, outside = vw.start(0.1443), vw.start(0.1447)
    vw.now += 0.9  # both expected to end 0.1 from now
    assert s._soon([(inside, 0.1443)], 0.1440, 0.1446, 0.14415)
    assert not s._soon([(outside, 0.1447)], 0.1440, 0.1446, 0.14415)


class SpareWorkers(VirtualWorkers):
    """VirtualWorkers with spare runs (the checks of the thick end): each holds a worker for a
    thick run's wall."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.spares, self.spared = [], []  # end times of the spare runs going; D of each
        self.ended = {}  # D -> outcome of the search's runs that have ended

    def busy(self):
        self.spares = [t for t in self.spares if t > self.now]
        return len(self.spares)

    def start(self, D):
        assert self.going + self.busy() < self.K  # never more runs than workers, spares included
        return super().start(D)

    def spare(self, D, free):
        assert 0 < free <= self.K - self.going - self.busy()
        thick = [d for d, o in self.ended.items() if o == "thick"]
        assert thick and D == max(thick)  # the thick end of the bracket of its time
        self.spares.append(self.now + self.walls["thick"])
        self.spared.append(D)
        return 1

    def wait(self, handles):
        first = min(h[0] for h in handles)
        if self.spares and min(self.spares) < first:  # a spare run ends first: nothing of the search's
            self.now = max(self.now, min(self.spares))
            self.busy()
            return []
        done = super().wait(handles)
        self.ended.update({h[1]: r["outcome"] for h, r in done})
        return done


def test_idle_workers_run_spare_checks_at_the_thick_end_without_delaying_the_search():
    """Where a free worker would wait for a run about to end (the thin side 10x slower, as at
    N = 62 (0.01, 0.1)), the search starts a spare run at its thick end (a check the search needs
    if that end stays) when a thick run fits before the run going ends.  The bracket is the same,
    and the search ends no later, over D* anywhere in the first bracket; spares start at the
    thick end of the bracket of their time only."""
    cases = [(D, g) for g in (0.144, 0.172) for D in np.linspace(0.997 * g, 1.003 * g, 21)]
    spared = 0
    for D, g in cases:
        plain = VirtualWorkers(standin(D), (0.1, 1.0))
        a = Searcher(plain.evaluate, dmin=0.049, tol=1e-4, workers=2, launcher=plain)
        with_spares = SpareWorkers(standin(D), (0.1, 1.0))
        b = Searcher(with_spares.evaluate, dmin=0.049, tol=1e-4, workers=2, launcher=with_spares)
        assert a.search(g, spread=0.003, min_step=0.003) == b.search(g, spread=0.003, min_step=0.003)
        assert with_spares.now <= plain.now + 1e-12
        spared += len(with_spares.spared)
    assert spared > 0


def test_a_search_takes_its_spare_runs_in_and_runs_no_scene_twice(monkeypatch):
    """A verified quasi-static search on two workers (N = 4 (0.011, 0.099), whose thin side is
    slow) starts spare runs only at its thick ends, with settings of its checks, and never
    submits a scene twice: the check round takes a spare run in, finished or going.  Its D*
    and checks are a converged search's."""
    from concurrent.futures import ProcessPoolExecutor

    from beadchain.search import dstar as dstar_module
    from beadchain.search.runcache import RunCache

    submitted, spared = [], []

    class Counting(ProcessPoolExecutor):
        def submit(self, fn, *args, **kw):
            if fn is dstar_module._run_one:
                submitted.append(RunCache.key(bc.Scene.from_dict(args[0])))
            return super().submit(fn, *args, **kw)

    real_spare = dstar_module.Evaluator.spare

    def spare(self, p, D, free):
        n = real_spare(self, p, D, free)
        spared.extend(self.spared[len(self.spared) - n:])
        return n

    monkeypatch.setattr(dstar_module, "ProcessPoolExecutor", Counting)
    monkeypatch.setattr(dstar_module.Evaluator, "spare", spare)
    res = bc.find_dstar(bc.Pair(0.011, 0.099, 4), tol=1e-4, workers=2, cache=None)
    assert res.status == "converged" and res.err < 1e-4
    assert len(submitted) == len(set(submitted))
    checks = {(c["setting"], c["D"]) for c in res.checks}
    for scene in spared:
        assert scene.protocol != bc.Protocol(protocol="quasistatic")  # a check's settings
        assert any(scene.D == D for _, D in checks) or scene.D < res.lo  # an end of its time
    assert all(c["outcome"] == c["expected"] for c in res.checks)


def test_the_asynchronous_search_reports_an_unclean_pattern_and_abandons_its_runs():
    vw = VirtualWorkers(standin(0.144, apart_at=0.144), (0.1, 1.0))
    s = Searcher(vw.evaluate, dmin=0.049, tol=1e-4, workers=2, launcher=vw)
    with pytest.raises(SearchError, match="apart"):
        s.search(0.144)
    assert vw.going == 0  # every run started was collected or abandoned


def test_a_failed_run_of_the_asynchronous_search_raises_once_the_others_are_kept(tmp_path):
    from concurrent.futures import Future

    from beadchain.search.dstar import Evaluator, RunCache, Running

    pair, p = Pair(0.026, 0.072, 2), Protocol(protocol="quasistatic")
    ev = Evaluator(pair, RunCache(tmp_path / "runs.jsonl"), workers=1)
    good, bad = Future(), Future()
    good.set_result(dict(outcome="thick", eps_contact=0.01, eps_snap=0.02, wall_s=0.1, steps=1))
    bad.set_exception(RuntimeError("a worker died"))
    kept, lost = pair.at(0.12, p), pair.at(0.13, p)
    with pytest.raises(RuntimeError, match="a worker died"):
        ev.wait([Running(lost, bad, False, 0.0), Running(kept, good, False, 0.0)])
    assert ev.store.get(kept)["outcome"] == "thick" and ev.store.get(lost) is None


def test_real_n2_search(tmp_path):
    res = find_dstar(Pair(0.026, 0.072, 2), tol=2e-3, cache=tmp_path / "runs.jsonl", protocol=bc.Protocol())
    assert res.lo_run["outcome"] == "thick" and res.hi_run["outcome"] == "thin"
    assert res.hi - res.lo <= 2e-3
    assert 0.10 < res.dstar < 0.14  # the outcomes bound it
    # verified: both ends checked with push / 10, rate / 4 and imperfection / 10
    assert res.status == "converged"
    assert {c["setting"] for c in res.checks} == {"push", "rate", "imperfection", "early"}  # N = 2: no window
    assert all(set(c) >= {"setting", "value", "D", "outcome"} for c in res.checks)
    assert res.err >= res.hi - res.lo
    # a repeated search reruns nothing: every run comes from the cache
    again = find_dstar(Pair(0.026, 0.072, 2), tol=2e-3, cache=tmp_path / "runs.jsonl", protocol=bc.Protocol())
    assert again.dstar == res.dstar and again.checks == res.checks
    assert again.wall_s < 0.2 * res.wall_s


def test_search_result_reports_regime(tmp_path):
    res = find_dstar(Pair(0.026, 0.072, 2), tol=2e-3, cache=tmp_path / "runs.jsonl", verify=False)
    assert res.eps_b_thick > 0 and res.regime and res.status == "unchecked" and not res.checks
    assert res.clean == all(r["eps_contact"] > res.eps_b_thick for r in (res.lo_run, res.hi_run))


def test_a_symmetric_run_riding_past_the_antisymmetric_instability_is_caught(tmp_path):
    """N = 8, near-equal beams: an exactly mirror-symmetric run (imperfection 0) leaves the
    symmetric branch late and brackets D* near 0.0706; the imperfection check at the final
    bracket flips, the search turns the imperfection on and ends near 0.0691 (measured: the
    symmetric and imperfect searches differ by 1.5e-3)."""
    res = find_dstar(Pair(0.02, 0.03, 8), tol=2e-4, protocol=bc.Protocol(imperfection=0.0), cache=tmp_path / "r.jsonl")
    first, last = res.levels[0], res.levels[-1]
    assert first["protocol"]["imperfection"] == 0.0 and "imperfection" in first["flipped"]
    assert last["protocol"]["imperfection"] > 0
    assert first["dstar"] - res.dstar > 1e-3
    assert res.status == "converged"
    assert any(c["setting"] == "imperfection" and c["outcome"] != c["expected"] for c in res.checks)


def test_near_equal_n4_push_refinement_with_a_slow_approach_converges(tmp_path):
    """N = 4 (0.0125, 0.0175), T/t = 1.4: the search refines the rate, then the push.  With the
    approach kept at the first rate (0.08), pushes of 3e-7 and 3e-8 delayed the thick beam's
    buckling past contact, D* drifted upward and at 3e-8 the outcomes stopped switching once with
    D (the search ended in an error).  A smaller push now slows the approach to the rate after
    contact; the search must end within its err and the reference's of the pair's converged
    reference (data/results/regimes.csv)."""
    res = find_dstar(Pair(0.0125, 0.0175, 4), tol=1e-4, workers=2, cache=tmp_path / "r.jsonl", protocol=bc.Protocol())
    assert res.status == "converged" and res.err < 1e-4
    ref, ref_err = regime_reference(4, 0.0125, 0.0175)
    assert abs(res.dstar - ref) <= res.err + ref_err
    assert len(res.levels) > 1 and any(lv["protocol"]["push"] < 3e-4 for lv in res.levels)


def test_a_push_too_large_is_caught_and_refined_n2(tmp_path):
    """N = 2 at (0.026, 0.072): a push of 0.1 (the largest allowed) bends the beams so far
    before contact that D* comes out 0.1237 instead of 0.1183 (measured: pushes 0.06 down to
    3e-4 all give [0.11825, 0.11836]).  The push check flips an end, the push is refined, and
    the search ends at the push-independent D*."""
    res = find_dstar(Pair(0.026, 0.072, 2), tol=1e-3, protocol=bc.Protocol(push=0.1), cache=tmp_path / "r.jsonl")
    first = res.levels[0]
    assert "push" in first["flipped"] and first["dstar"] > 0.1225
    assert res.protocol["push"] <= 0.01 and res.status == "converged"
    assert abs(res.dstar - 0.1183) < 1e-3 + res.err


def test_two_workers_share_each_approach_path_and_find_the_same_bracket(tmp_path, monkeypatch):
    # each approach path that runs of a batch share is computed once, as a task of its own, and
    # the idle worker meanwhile computes the path of the push check to come; the bracket is the
    # one the search finds when every worker computes the paths itself
    from beadchain.engine import approach
    from beadchain.search import dstar

    real = dstar.Evaluator._run_batch
    evaluators = []

    def spy(self, scenes, done):
        evaluators.append(self)
        return real(self, scenes, done)

    def each(self, scenes, done):
        for i, r in enumerate(self.pool.map(dstar._run_one, [sc.to_dict() for sc in scenes])):
            done(i, r)

    results = {}
    for name in ("shared", "each"):
        monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path / name))
        monkeypatch.setattr(dstar.Evaluator, "_run_batch", spy if name == "shared" else each)
        approach._memo.clear()
        results[name] = find_dstar(Pair(0.026, 0.072, 2), tol=1e-3, workers=2, cache=tmp_path / name / "runs.jsonl",
                                   protocol=first_settings(0.026, 0.072, 2))
    a, b = results["shared"], results["each"]
    assert (a.lo, a.hi, a.status) == (b.lo, b.hi, b.status) and a.status == "converged"
    ev = evaluators[0]
    # the default settings and the push / 10 check: one path each (at N = 2 the imperfection / 10
    # check is the same run as the default one: Scene.equivalent); the push check's computed ahead,
    # in the first round, while the default's path ran
    push_scene = Pair(0.026, 0.072, 2).at(a.dstar, first_settings(0.026, 0.072, 2).replace(push=Protocol().push / 10))
    assert ev.paths_ahead == [approach.key(push_scene)]
    assert len(ev._approached) >= 2 and set(ev.paths_ahead) <= set(ev._approached) and not ev._pending
    assert len(list((tmp_path / "shared").glob("approach-*.npz"))) == len(ev._approached)


def test_a_search_rescales_the_imperfection_checks_path_instead_of_running_it(tmp_path, monkeypatch):
    # N = 4: the imperfection / 10 check needs the search's path with its antisymmetric part / 10
    # (beadchain.engine.approach.rescaled); only the default's and the push check's paths are run
    from beadchain.engine import approach

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    approach._memo.clear()
    ran = []
    real = approach.compute_approach
    monkeypatch.setattr(approach, "compute_approach",
                        lambda sc, reach=None: ran.append(sc.protocol) or real(sc, reach))
    res = find_dstar(Pair(0.026, 0.072, 4), tol=1e-3, cache=tmp_path / "runs.jsonl", protocol=bc.Protocol())
    assert res.status == "converged"
    imperfection_checks = [c for c in res.checks if c["setting"] == "imperfection"]
    assert imperfection_checks and all(c["value"] == pytest.approx(1e-5) for c in imperfection_checks)
    assert ran and all(p.imperfection == Protocol().imperfection for p in ran)
    assert {p.push for p in ran} == {Protocol().push, Protocol().push / 10}
    approach._memo.clear()


def test_a_batch_keeps_its_finished_runs_where_one_of_them_fails(tmp_path, monkeypatch):
    """A run that raises (out of its wall-time budget, say) no longer takes the batch's other runs
    with it: each is kept in the run cache as it finishes, and the error is raised once all have
    ended, so a search run again (with a larger --wall-limit) starts from them."""
    from concurrent.futures import ThreadPoolExecutor

    from beadchain.errors import BudgetExceededError
    from beadchain.search import dstar
    from beadchain.search.runcache import RunCache

    def fake(scene_dict, resume=None):
        if scene_dict["D"] < 0.12:
            raise BudgetExceededError("run exceeded its wall-time budget")
        return dict(outcome="thin", eps_contact=0.01, eps_snap=0.02, wall_s=1.0, steps=1)

    monkeypatch.setattr(dstar, "_run_one", fake)
    pair, p = Pair(0.026, 0.072, 2), Protocol(protocol="quasistatic")
    store = RunCache(tmp_path / "runs.jsonl")
    ev = dstar.Evaluator(pair, store, workers=1)
    with pytest.raises(BudgetExceededError):
        ev([(p, 0.11), (p, 0.13)])  # the failing run first: the one after it still runs and is kept
    assert store.get(pair.at(0.13, p))["outcome"] == "thin" and store.get(pair.at(0.11, p)) is None
    assert RunCache(tmp_path / "runs.jsonl").get(pair.at(0.13, p)) is not None  # on disk
    # the pool's path: the error is raised after the slower run has finished and been kept
    seen = []
    with ThreadPoolExecutor(2) as pool:
        futures = {0: pool.submit(fake, dict(D=0.11)), 1: pool.submit(lambda: (__import__("time").sleep(0.2), fake(dict(D=0.13)))[1])}
        with pytest.raises(BudgetExceededError):
            dstar._collect(dstar._finished(futures), lambda i, r: seen.append((i, r["outcome"])))
    assert seen == [(1, "thin")]
