"""The settings a D* search starts from (beadchain.search.start): a faster first rate only in
the bands where it was measured to hold, the user's settings kept, and a real N = 2 search
that starts there and reaches the bracket the default rate gives."""
import json

import pytest
from click.testing import CliRunner

import beadchain as bc
from conftest import regime_reference
from beadchain.cli import main
from beadchain.search import dstar
from beadchain.search.start import first_settings, start_rate_factor
from beadchain.study.sweep import make_tasks

DEFAULT = bc.Protocol().rate_factor
FAST2 = 0.16  # N = 2 and 4 in their bands


@pytest.mark.parametrize("t, T, N, expected", [
    (0.03, 0.06, 2, FAST2),              # T/t = 2, the band's lower end
    (0.0125, 0.1, 2, FAST2),             # T/t = 8, its upper end
    (0.03, 0.05, 2, DEFAULT),            # T/t = 1.67: the push and rate checks flipped at 0.16
    (0.01, 0.1, 2, DEFAULT),             # T/t = 10: not measured
    (0.01, 0.04, 4, FAST2),              # T/t = 4
    (0.015, 0.105, 4, FAST2),            # T/t = 7
    (0.015, 0.045, 4, DEFAULT),          # T/t = 3: flipped at 0.16
    (0.0125, 0.1, 4, DEFAULT),           # T/t = 8: flipped at 0.16
    (0.015, 0.06, 62, 0.32),             # T/t = 4
    (0.015, 0.09, 62, 0.32),             # T/t = 6
    (0.02, 0.06, 62, DEFAULT),           # T/t = 3: flipped at 0.32
    (0.01, 0.1, 62, DEFAULT),            # T/t = 10: refines from 0.08
    (0.02, 0.1, 8, DEFAULT),             # no band for other N
])
def test_the_first_rate_is_faster_only_in_the_measured_bands(t, T, N, expected):
    assert start_rate_factor(t, T, N) == expected
    assert first_settings(t, T, N).rate_factor == expected


def test_first_settings_keep_what_the_user_set():
    base = bc.Protocol(push=3e-5, imperfection=1e-5)
    p = first_settings(0.03, 0.12, 2, base)
    assert (p.push, p.imperfection, p.rate_factor) == (3e-5, 1e-5, FAST2)
    explicit = bc.Protocol(rate=1e-3)
    assert first_settings(0.03, 0.12, 2, explicit) is explicit
    qs = bc.Protocol(protocol="quasistatic")
    assert first_settings(0.03, 0.12, 2, qs) is qs


def test_the_cli_starts_from_the_first_settings_unless_a_rate_is_given(monkeypatch, tmp_path):
    seen = []

    def fake(pair, protocol=None, **kw):
        seen.append(protocol.rate_factor)
        raise bc.BeadchainError("stop here")

    monkeypatch.setattr(dstar, "find_dstar", fake)
    base = ["dstar", "--t", "0.03", "--T", "0.12", "--N", "2", "--no-cache", "--protocol", "dynamic"]
    for extra in ([], ["--rate-factor", str(DEFAULT)]):
        r = CliRunner().invoke(main, base + extra)
        assert r.exit_code != 0 and "stop here" in r.output
    assert seen == [FAST2, DEFAULT]
    help_text = CliRunner().invoke(main, ["dstar", "--help"]).output
    assert "0.16 for N = 2 at 2 <= T/t <= 8" in " ".join(help_text.split())


def test_sweep_tasks_start_from_their_regimes_settings():
    tasks = make_tasks([(0.03, 0.12), (0.03, 0.04)], [2, 62], 1e-4, bc.Protocol(), 1e4, None,
                       first_rate_by_regime=True)
    rates = {(tk["t"], tk["T"], tk["N"]): tk["protocol"]["rate_factor"] for tk in tasks}
    assert rates == {(0.03, 0.12, 2): FAST2, (0.03, 0.04, 2): DEFAULT,
                     (0.03, 0.12, 62): 0.32, (0.03, 0.04, 62): DEFAULT}
    plain = make_tasks([(0.03, 0.12)], [2], 1e-4, bc.Protocol(), 1e4, None)
    assert plain[0]["protocol"]["rate_factor"] == DEFAULT and plain[0]["key"] not in {tk["key"] for tk in tasks}


def test_a_real_n2_search_from_the_faster_rate_gives_the_default_rates_bracket(tmp_path):
    """N = 2 (0.03, 0.12), T/t = 4: started at rate_factor 0.16 (protocol None), the search's rate
    check runs both ends at 0.04 and holds, so it ends at 0.16; the search from 0.08 brackets
    the same D* (measured: the same bracket, 0.181086 +- 4e-5, at both)."""
    pair = bc.Pair(0.03, 0.12, 2)
    fast = bc.find_dstar(pair, tol=1e-4, workers=2, cache=tmp_path / "fast.jsonl",
                         protocol=first_settings(pair.t, pair.T, pair.N))
    slow = bc.find_dstar(pair, tol=1e-4, protocol=bc.Protocol(), workers=2, cache=tmp_path / "slow.jsonl")
    assert fast.status == slow.status == "converged"
    assert fast.levels[0]["protocol"]["rate_factor"] == FAST2
    assert fast.protocol["rate_factor"] == FAST2  # not refined: every check held
    rate_checks = [c for c in fast.checks if c["setting"] == "rate"]
    assert len(rate_checks) == 2 and all(c["held"] for c in rate_checks)
    assert all(c["value"] == pytest.approx(FAST2 / 4) for c in rate_checks)
    assert abs(fast.dstar - slow.dstar) <= max(fast.err, slow.err)
    assert fast.lo_run["outcome"] == "thick" and fast.hi_run["outcome"] == "thin"
    json.dumps(fast.to_dict())


@pytest.mark.slow
def test_a_real_n62_search_from_the_faster_rate_lies_at_the_converged_reference(tmp_path):
    """N = 62 (0.015, 0.09), T/t = 6: started at rate_factor 0.32, every check (push / 10, rate
    0.08, imperfection / 10, the thin end in full) holds at its bracket, and D* lies within its
    err and 1e-4 of the slow converged reference (data/results/regimes.csv)."""
    res = bc.find_dstar(bc.Pair(0.015, 0.09, 62), tol=1e-4, workers=2, cache=tmp_path / "runs.jsonl",
                        protocol=first_settings(0.015, 0.09, 62))
    assert res.status == "converged" and res.levels[0]["protocol"]["rate_factor"] == 0.32
    ref, _ = regime_reference(62, 0.015, 0.09)
    assert abs(res.dstar - ref) <= min(res.err, 1e-4)
    assert res.lo_run["outcome"] == "thick" and res.hi_run["outcome"] == "thin"
