"""The early decision (Protocol.decide_early): a thin-side run ends once the thick beam has been
pushed back into its own side; it must give the full run's outcome and eps_c on both sides
of D*, for both protocols and in plain lmp, and stop earlier on the thin side."""
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import beadchain as bc
from beadchain.errors import ParameterError
from beadchain.search.convergence import _moved, refine


def _pair_runs(t, T, N, D, protocol=None):
    p = protocol or bc.Protocol()
    full = bc.run(bc.Scene(t, T, N, D, protocol=p))
    early = bc.run(bc.Scene(t, T, N, D, protocol=p.replace(decide_early=True)))
    return full, early


def _assert_same(full, early):
    assert early.outcome == full.outcome
    assert early.eps_contact == pytest.approx(full.eps_contact, rel=1e-9)
    if full.outcome == "thick":  # the thick snap is never decided early: the same run
        assert early.eps_snap == pytest.approx(full.eps_snap, rel=1e-9)
        assert early.steps == full.steps
    else:  # thin: decided before the thin beam's flip, and eps_s is not simulated
        assert early.eps_decided < full.eps_decided
        assert early.steps < full.steps
        assert early.eps_snap is None


# D just below and just above this model's D* (data/results/regimes.md: N = 2 (0.026, 0.072)
# 0.118261, (0.02, 0.1) 0.144911; N = 4 (0.026, 0.072) 0.122923; N = 62 (0.015, 0.09) 0.161272,
# (0.02, 0.03) at the default rate between 0.0730 and 0.0745), so the thick side near D*, where
# a false early call would be made if anywhere, is covered; the long ones under -m slow
_slow = pytest.mark.slow


@pytest.mark.parametrize("N,t,T,D,expected", [
    (2, 0.026, 0.072, 0.1180, "thick"), (2, 0.026, 0.072, 0.1186, "thin"),
    (4, 0.026, 0.072, 0.1226, "thick"), (4, 0.026, 0.072, 0.1232, "thin"),
    pytest.param(2, 0.02, 0.1, 0.1447, "thick", marks=_slow), pytest.param(2, 0.02, 0.1, 0.1451, "thin", marks=_slow),
    pytest.param(62, 0.015, 0.09, 0.1610, "thick", marks=_slow), pytest.param(62, 0.015, 0.09, 0.1615, "thin", marks=_slow),
    pytest.param(62, 0.02, 0.03, 0.0730, "thick", marks=_slow), pytest.param(62, 0.02, 0.03, 0.0745, "thin", marks=_slow),
])
def test_early_decision_equals_the_full_run_dynamic(N, t, T, D, expected):
    full, early = _pair_runs(t, T, N, D)
    assert full.outcome == expected
    _assert_same(full, early)


def _lmp_binary():
    exe = Path(sys.executable).with_name("lmp")
    return str(exe) if exe.exists() else shutil.which("lmp")


@pytest.mark.skipif(_lmp_binary() is None, reason="no lmp executable")
@pytest.mark.parametrize("protocol", ["dynamic"])
def test_early_decision_in_plain_lmp(tmp_path, protocol):
    from beadchain.engine.inputs import write_inputs

    s = bc.Scene(0.026, 0.072, 2, 0.14, protocol=bc.Protocol(protocol=protocol, decide_early=True))
    write_inputs(s, tmp_path, standalone=True)
    out = subprocess.run([_lmp_binary(), "-in", "in.beadchain"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    m = re.search(r"beadchain outcome: state (\d) .* at eps = ([0-9.eE+-]+)", out.stdout)
    api = bc.run(s)
    assert m and m.group(1) == "2" and api.outcome == "thin"
    assert float(m.group(2)) < bc.run(s.with_protocol(decide_early=False)).eps_decided


def test_a_dump_of_an_early_decided_run_is_refused(tmp_path):
    s = bc.Scene(0.026, 0.072, 2, 0.14, protocol=bc.Protocol(decide_early=True))
    with pytest.raises(ParameterError, match="decide_early"):
        bc.run(s, dump={"path": str(tmp_path / "x.lammpstrj")})
    assert not list(tmp_path.iterdir())


def test_the_early_check_runs_in_full_and_only_its_flip_stops_the_early_decision():
    from beadchain.search.convergence import variants

    p = bc.Protocol(decide_early=True)
    assert _moved(p, "early", 1e-4) == p.replace(decide_early=False)
    assert _moved(p, "rate", 1e-4).decide_early is True  # the early check covers the rate check's too
    assert _moved(p.replace(protocol="quasistatic"), "rate", 1e-4).decide_early is True
    assert _moved(p, "push", 1e-4).decide_early is True
    assert "early" in [name for name, _, _ in variants(p, 1e-4)]
    assert "early" not in [name for name, _, _ in variants(p.replace(decide_early=False), 1e-4)]
    q = refine(p, ["rate"], 1e-4)
    assert q.rate_factor == pytest.approx(p.rate_factor / 4) and q.decide_early is True
    assert refine(p, ["early"], 1e-4) == p.replace(decide_early=False)
