"""Starting a run from the shared approach phase changes nothing but the cost."""
import pytest

import beadchain as bc
from beadchain.engine.runner import LammpsRunner

DYNAMIC = dict(rate_factor=0.16)


@pytest.mark.parametrize("protocol,N,D", [
    (DYNAMIC, 2, 0.10), (DYNAMIC, 2, 0.14), (DYNAMIC, 4, 0.14), (DYNAMIC, 2, 0.6),
], ids=lambda v: v.get("protocol", "dynamic") if isinstance(v, dict) else str(v))
def test_reused_approach_gives_the_same_run(protocol, N, D, tmp_path, monkeypatch):
    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    s = bc.Scene(0.026, 0.072, N, D, protocol=bc.Protocol(**protocol))
    full = LammpsRunner().run(s)
    short = LammpsRunner(reuse_approach=True).run(s)
    assert short.outcome == full.outcome
    if full.eps_contact is None:
        assert short.eps_contact is None
    else:
        # contact is found on the same check grid (dynamic) or strain steps (quasi-static)
        assert short.eps_contact == pytest.approx(full.eps_contact, rel=1e-12)
        # the restart shifts each beam by +-D/2: rounding-level differences (1e-16) grow through
        # the snap to about 1e-9 relative; 1e-6 is still far below the check resolution (0.5%)
        assert short.eps_snap == pytest.approx(full.eps_snap, rel=1e-6)
        assert short.steps < full.steps


def test_an_approach_path_runs_just_past_the_distance_asked_and_is_extended_when_short(tmp_path, monkeypatch):
    """A path asked for D stops once beams EXTEND x D apart would touch (not 1.8 (t + T): the
    strain beyond is never used); a later run at a D beyond it runs the path again, that far."""
    from beadchain.engine import approach

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    approach._memo.clear()
    s = bc.Scene(0.026, 0.072, 2, 0.118)
    near = approach.get_approach(s, need=0.118)
    assert 0.118 <= near.dc.max() and not near.complete
    assert near.dc[-2] <= approach.EXTEND * 0.118 < near.dc[-1]  # stopped at the first state past the reach
    assert approach.get_approach(s, need=0.120) is near  # within the reach: the same path
    far = approach.get_approach(s, need=0.15)
    assert far.dc.max() >= 0.15 and far.eps[-1] > near.eps[-1]
    n = len(near.eps)
    assert (far.eps[:n] == near.eps).all() and (far.rel[:n] == near.rel).all()  # the same path, further
    approach._memo.clear()


# N = 4 (0.015, 0.09): the final bracket of the regime benchmark at the default settings
# (data/results/bench_regimes/bench_dstar.jsonl)
RESCALE_PAIR = (0.015, 0.09, 4)
RESCALE_BRACKET = (0.1385852895, 0.1386777105)


def _anti(x, N):
    from beadchain.engine.approach import parts
    return parts(x, N)[1]


def _same_runs_from(scene, run_path, rescaled_path, ends):
    """Runs of ``scene`` at each (D, expected outcome) of ``ends``, once from each path: the
    same outcome (the expected one) and eps_c, and eps_s within 1e-9."""
    from beadchain.engine import approach

    for D, expected in ends:
        at = scene.replace(D=D)
        out = []
        for path in (run_path, rescaled_path):
            approach._memo.clear()
            approach._memo[approach.key(at)] = path
            out.append(LammpsRunner(reuse_approach=True).run(at))
        assert out[0].outcome == out[1].outcome == expected
        assert out[0].eps_contact == out[1].eps_contact
        assert out[1].eps_snap == pytest.approx(out[0].eps_snap, rel=1e-9)
    approach._memo.clear()


def test_a_run_without_imperfection_is_its_own_mirror_image_and_the_imperfection_is_odd(tmp_path, monkeypatch):
    """MODEL.md: the model is mirror-symmetric (y -> -y).  The approach path without an
    imperfection is its own mirror image to round-off; with one, its antisymmetric part grows in
    proportion to it (linear response) while its symmetric part moves at second order."""
    from beadchain.engine import approach

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    t, T, N = RESCALE_PAIR
    D = RESCALE_BRACKET[1]
    paths = {a: approach.compute_approach(bc.Scene(t, T, N, D, protocol=bc.Protocol(imperfection=a)), 1.05 * D)
             for a in (0.0, 1e-5, 1e-4)}
    K = min(len(p.eps) for p in paths.values())
    p0, p5, p4 = (paths[a].rel[:K] for a in (0.0, 1e-5, 1e-4))
    assert abs(approach.mirror(p0, N) - p0).max() <= 1e-14  # 8.9e-16 measured
    assert (approach.mirror(approach.mirror(p4, N), N) == p4).all()
    a5, a4 = _anti(p5, N), _anti(p4, N)
    assert abs(a4).max() > 1e-7  # the seed is there (4.6e-6 measured)
    assert abs(a4 - 10.0 * a5).max() <= 1e-4 * abs(a4).max()  # linear: 1e-6 relative measured
    s5, s4 = p5 - a5, p4 - a4
    shift4, shift5 = abs(s4 - p0).max(), abs(s5 - p0).max()
    assert 0 < shift4 < abs(a4).max()
    assert shift5 == pytest.approx(shift4 / 100.0, rel=0.05)  # second order in the imperfection


def test_the_imperfection_checks_path_is_the_searchs_path_rescaled_and_runs_the_same(tmp_path, monkeypatch):
    """The path at imperfection / 10 is the path at the imperfection with its antisymmetric
    part / 10: against the path run from eps = 0, and in full runs from both at both ends of
    the bracket (thick below, thin above): the same outcome and eps_c, eps_s within 1e-9."""
    from beadchain.engine import approach

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    monkeypatch.setenv(approach.NO_DISK, "1")
    approach._memo.clear()
    t, T, N = RESCALE_PAIR
    lo, hi = RESCALE_BRACKET
    p = bc.Protocol(decide_early=False)
    sa = bc.Scene(t, T, N, hi, protocol=p)
    sb = sa.with_protocol(imperfection=p.imperfection / 10)
    run_b = approach.compute_approach(sb, approach.EXTEND * hi)
    resc = approach.rescaled(approach.compute_approach(sa, approach.EXTEND * hi), sb, p.imperfection, sb.protocol.imperfection)
    K = min(len(run_b.eps), len(resc.eps))
    # the default path coasts (Protocol.coast_rate_factor): 42 states, 27 of them started from
    assert K > 30 and (run_b.eps[:K] == resc.eps[:K]).all() and (run_b.plain[:K] == resc.plain[:K]).all()
    assert 0 < run_b.plain[:K].sum() < K
    seed = abs(_anti(run_b.rel[:K], N)).max()
    assert abs(_anti(resc.rel[:K], N) - _anti(run_b.rel[:K], N)).max() <= 1e-4 * seed
    assert abs(resc.rel[:K] - run_b.rel[:K]).max() <= 0.02 * seed  # 0.8% measured: the symmetric part's a^2
    assert abs(resc.vel[:K] - run_b.vel[:K]).max() <= 0.02 * abs(_anti(run_b.vel[:K], N)).max()
    _same_runs_from(sb, run_b, resc, ((lo, "thick"), (hi, "thin")))


def test_a_path_that_differs_only_in_the_imperfection_is_rescaled_not_run(tmp_path, monkeypatch):
    from beadchain.engine import approach

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    approach._memo.clear()
    s = bc.Scene(0.026, 0.072, 4, 0.13)
    base = approach.get_approach(s, need=0.13)
    runs = []
    real = approach.compute_approach
    monkeypatch.setattr(approach, "compute_approach", lambda sc, reach=None: runs.append(sc) or real(sc, reach))
    approach._memo.clear()  # from the disk cache, as in a worker process
    for b in (1e-5, 1e-6, 0.0):
        sc = s.with_protocol(imperfection=b)
        assert approach.rescales_from(sc, s)
        ap = approach.get_approach(sc, need=0.13)
        assert (ap.eps == base.eps).all()
        assert abs(_anti(ap.rel, 4) - b / 1e-4 * _anti(base.rel, 4)).max() <= 1e-15
    assert runs == []
    # a path far off (further than the saved one reaches) is run; so is one from too large an imperfection
    approach.get_approach(s.with_protocol(imperfection=1e-5), need=0.2)
    big = s.with_protocol(imperfection=1e-3)
    approach.get_approach(big, need=0.13)
    assert not approach.rescales_from(big.with_protocol(imperfection=1e-4), big)
    assert len(runs) == 2
    # N = 2: the imperfection puts no force on any node, and every value shares one path
    two = bc.Scene(0.026, 0.072, 2, 0.118)
    assert approach.key(two) == approach.key(two.with_protocol(imperfection=1e-5)) and approach._sources(two) == []
    approach._memo.clear()


def test_the_coast_is_only_where_it_fits_and_faster_than_the_approach():
    """The coast runs from COAST_FROM eps_b(t) to COAST_TO eps_b(T) less the settling strain;
    where that leaves no room (near-equal beams, a slow approach that settles far) there is
    none, nor in quasi-static runs, nor where it would not be faster."""
    from beadchain.engine import numerics

    wide = numerics.resolve(bc.Scene(0.015, 0.09, 62, 0.16))
    settle = numerics.COAST_SETTLE * wide.approach_rate * 2.0 / wide.gamma
    assert wide.coast_rate == pytest.approx(8.0 * wide.approach_rate)  # 0.64 against 0.08
    assert wide.coast_from == pytest.approx(numerics.COAST_FROM * wide.eb_thin)
    assert wide.coast_settled == pytest.approx(numerics.COAST_TO * wide.eb_thick)
    assert wide.coast_to == pytest.approx(wide.coast_settled - settle) and wide.coast_from < wide.coast_to
    for scene in (bc.Scene(0.026, 0.072, 62, 0.14),  # eps_b(T) / eps_b(t) = 7.8: no room
                  bc.Scene(0.015, 0.09, 62, 0.16, protocol=bc.Protocol(protocol="quasistatic")),
                  bc.Scene(0.015, 0.09, 62, 0.16, protocol=bc.Protocol(coast_rate_factor=None)),
                  bc.Scene(0.015, 0.09, 62, 0.16, protocol=bc.Protocol(coast_rate_factor=0.08)),
                  bc.Scene(0.015, 0.09, 62, 0.16, protocol=bc.Protocol(gamma=0.0))):
        num = numerics.resolve(scene)
        assert (num.coast_rate, num.coast_from, num.coast_to, num.coast_settled) == (None,) * 4
    assert bc.Scene(0.015, 0.09, 62, 0.16, protocol=bc.Protocol(protocol="quasistatic")).equivalent() == \
        bc.Scene(0.015, 0.09, 62, 0.16, protocol=bc.Protocol(protocol="quasistatic", coast_rate_factor=None))


@pytest.mark.parametrize("D,where", [(RESCALE_BRACKET[0], "after"), (RESCALE_BRACKET[1], "after"), (0.11, "before")])
def test_runs_from_a_coasting_path_are_the_runs_at_the_approach_rate_throughout(D, where, tmp_path, monkeypatch):
    """The default path coasts at N = 4 (0.015, 0.09) (eps_b(T) = 36 eps_b(t)) from 4 eps_b(t)
    to 0.76 eps_b(T), and is started from again at 0.85 eps_b(T).  Full runs from it against
    runs from eps = 0 at the approach rate throughout, at both ends of the default bracket
    (started after the coast) and at a D whose contact falls inside it (started before it):
    the same outcome, eps_c and eps_s to rounding.  The coast ends on the approach rate's check
    grid, so the runs' samples fall on the same strains and eps_s compares state for state."""
    from beadchain.engine import approach
    from beadchain.engine.numerics import resolve

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    approach._memo.clear()
    t, T, N = RESCALE_PAIR
    s = bc.Scene(t, T, N, D, protocol=bc.Protocol(decide_early=False))
    num = resolve(s)
    path = approach.get_approach(s, need=D)
    assert 0 < path.plain.sum() < len(path.plain)  # it coasted
    start = path.state_before(D)
    if where == "after":
        assert start.eps >= num.coast_settled
    else:
        assert num.coast_from <= start.eps < num.coast_to and path.dc[path.eps > start.eps][0] < D
    full = LammpsRunner().run(s)
    short = LammpsRunner(reuse_approach=True).run(s)
    assert short.outcome == full.outcome == ("thin" if D == RESCALE_BRACKET[1] else "thick")
    assert short.eps_contact == pytest.approx(full.eps_contact, rel=1e-12)
    assert short.eps_snap == pytest.approx(full.eps_snap, rel=1e-9)  # 1e-14 measured
    assert short.steps < full.steps
    approach._memo.clear()
