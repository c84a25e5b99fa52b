"""Starting a run from the shared approach phase changes nothing but the cost."""
import pytest

import beadchain as bc
from beadchain.engine.runner import LammpsRunner

DYNAMIC = dict(rate_factor=0.16)
QUASISTATIC = dict(protocol="quasistatic", check_strain=4e-5)


@pytest.mark.parametrize("protocol,N,D", [
    (DYNAMIC, 2, 0.10), (DYNAMIC, 2, 0.14), (DYNAMIC, 4, 0.14), (DYNAMIC, 2, 0.6),
    (QUASISTATIC, 2, 0.10), (QUASISTATIC, 2, 0.14), (QUASISTATIC, 2, 0.6),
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
