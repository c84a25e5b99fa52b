"""Rendered inputs hold only what the scene needs, and run unchanged in a plain lmp binary."""
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import beadchain as bc
from beadchain.cli import main
from beadchain.engine.inputs import render


def _texts(**kw):
    return render(bc.Scene(0.026, 0.072, 4, 0.12), {"input": "in", "data": "d", "table": "tb", "series": "s"}, **kw)


def test_no_dump_unless_asked():
    assert "dump" not in _texts()["input"]
    assert "dump" in _texts(dump={"path": "traj.dump", "every": 10})["input"]


def test_contact_only_between_beams():
    inp = _texts()["input"]
    assert "exclude molecule/intra all" in inp
    assert inp.count("pair_style") == 1 and "granular" in inp


def test_data_file_topology():
    data = _texts()["data"]
    assert "14 atoms" in data  # 2 x (N + 3)
    assert "12 bonds" in data  # 2 x (N + 2)
    assert "20 angles" in data  # 2 x (N + 1) x (cosine + table part)


def test_dynamic_input_drives_and_the_quasistatic_one_only_holds_the_force_field():
    """The dynamic input integrates, drives the clamps and pushes; the quasi-static one (LAMMPS as
    the continuation's force engine) has the same force field and nothing that moves an atom,
    no push and no imperfection, and never sorts atoms (the driver writes positions by index)."""
    dyn = _texts()["input"]
    assert "fix             integrate free nve" in dyn and "addforce" in dyn and "atom_modify     sort" not in dyn
    qs = render(bc.Scene(0.026, 0.072, 4, 0.12, protocol=bc.Protocol(protocol="quasistatic")),
                {"input": "in", "data": "d", "table": "tb", "series": "s"})["input"]
    for absent in ("fix             integrate", "move linear", "addforce", "efield", "min_style", "viscous"):
        assert absent not in qs, absent
    assert "atom_modify     sort 0 0.0" in qs
    for shared in ("bond_style      harmonic", "angle_style     hybrid cosine table", "pair_style      granular",
                   "exclude molecule/intra all"):
        assert shared in qs and shared in dyn


def _lmp_binary():
    exe = Path(sys.executable).with_name("lmp")
    return str(exe) if exe.exists() else shutil.which("lmp")


@pytest.mark.skipif(_lmp_binary() is None, reason="no lmp executable")
def test_written_input_runs_in_plain_lmp(tmp_path):
    args = ["--t", "0.026", "--T", "0.072", "--N", "2", "--D", "0.10"]
    res = CliRunner().invoke(main, ["run", *args, "--write-input", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "HOWTO.txt").read_text().strip().count("\n") == 0
    out = subprocess.run([_lmp_binary(), "-in", "in.beadchain"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    m = re.search(r"beadchain outcome: state (\d)", out.stdout)
    assert m and m.group(1) == "1"  # thick, as the Python runner says
    assert bc.run(bc.Scene(0.026, 0.072, 2, 0.10)).outcome == "thick"


def test_rate_after_contact_switches_once_and_keeps_the_strain_continuous():
    """A run whose rate after contact is 4x slower than before: the strain samples stay one
    check_strain apart on both sides of contact (no jump, the new rate), and the run is slower."""
    s = bc.Scene(0.026, 0.072, 2, 0.14, protocol=bc.Protocol(rate_factor=0.02, approach_rate_factor=0.08))
    res = bc.run(s)
    n = res.numerics
    before = n["approach_rate"] * n["dt"] * n["check_every"]
    after = n["rate"] * n["dt"] * n["check_every_after"]
    assert n["rate"] == pytest.approx(n["approach_rate"] / 4, rel=1e-12)
    d = np.diff(res.series[:, 0])
    is_before = np.isclose(d, before, rtol=1e-6, atol=0)
    is_after = np.isclose(d, after, rtol=1e-6, atol=0)
    # no jump: every sample step is one check at one of the rates, but for the two around
    # contact: contact is found at any step and sampled there (shorter than a check), and LAMMPS
    # samples on multiples of the new interval after it (shorter than a check at the new rate)
    k = int(np.argmin(is_before))
    assert is_before[:k].all() and 0 < d[k] <= before * (1 + 1e-6) and 0 < d[k + 1] <= after * (1 + 1e-6)
    assert is_after[k + 2:].all() and 0 < k < len(d) - 2
    assert res.series[k + 1, 0] == pytest.approx(res.eps_contact, abs=1e-12)  # the switch is at contact
    assert res.series[k + 1, 3] == 1 and res.series[k, 3] == 0
    assert "move linear 0.0" in render(s, {"input": "in", "data": "d", "table": "tb", "series": "s"}, standalone=True)["input"].split("unfix           touch")[1]
    assert res.outcome == "thin"


def test_slow_from_keeps_the_approach_rate_after_contact_up_to_that_strain(tmp_path):
    """N = 2 (0.026, 0.072), D = 0.14: contact at eps 0.0074, the thin snap at 0.0219.  With
    slow_from = 0.0125 the samples keep the approach rate's spacing past contact up to 0.0125
    and the slower rate's after it; the run ends as the run slow from contact does (the rate
    matters near the snap), in fewer steps.  With slow_from past the snap it is the run at the
    approach rate throughout.  The standalone input in plain lmp gives the same outcome."""
    p = bc.Protocol(rate_factor=0.02, approach_rate_factor=0.08)
    scene = bc.Scene(0.026, 0.072, 2, 0.14, protocol=p)
    plain = bc.run(scene)
    win = bc.run(scene.with_protocol(slow_from=0.0125))
    late = bc.run(scene.with_protocol(slow_from=0.5))
    fast = bc.run(scene.with_protocol(rate_factor=0.08, approach_rate_factor=None))
    n = win.numerics
    before = n["approach_rate"] * n["dt"] * n["check_every"]
    after = n["rate"] * n["dt"] * n["check_every_after"]
    eps, d = win.series[:-1, 0], np.diff(win.series[:, 0])
    fast_part = (eps > win.eps_contact + before) & (eps + d < 0.0125)
    slow_part = eps > 0.0125 + before
    assert fast_part.sum() > 100 and slow_part.sum() > 100
    assert np.allclose(d[fast_part], before, rtol=1e-6, atol=0) and np.allclose(d[slow_part], after, rtol=1e-6, atol=0)
    assert not np.isclose(before, after, rtol=1e-3)
    assert win.eps_contact == plain.eps_contact
    assert win.outcome == plain.outcome == "thin" and abs(win.eps_snap - plain.eps_snap) < 1e-6
    assert win.steps < 0.85 * plain.steps
    assert late.outcome == fast.outcome and abs(late.eps_snap - fast.eps_snap) < 1e-9
    if _lmp_binary() is not None:
        from beadchain.engine.inputs import write_inputs

        write_inputs(scene.with_protocol(slow_from=0.0125), tmp_path, standalone=True)
        out = subprocess.run([_lmp_binary(), "-in", "in.beadchain"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
        m = re.search(r"beadchain outcome: state (\d) .* eps_contact = ([0-9.e-]+)", out.stdout)
        assert m and m.group(1) == "2" and float(m.group(2)) == pytest.approx(win.eps_contact, rel=1e-9)


@pytest.mark.skipif(_lmp_binary() is None, reason="no lmp executable")
@pytest.mark.parametrize("D,state", [(0.10, "1"), (0.14, "2")])
def test_written_input_with_a_slower_rate_after_contact_runs_in_plain_lmp(tmp_path, D, state):
    s = bc.Scene(0.026, 0.072, 2, D, protocol=bc.Protocol(rate_factor=0.02, approach_rate_factor=0.08))
    from beadchain.engine.inputs import write_inputs

    write_inputs(s, tmp_path, standalone=True)
    out = subprocess.run([_lmp_binary(), "-in", "in.beadchain"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    m = re.search(r"beadchain outcome: state (\d)", out.stdout)
    assert m and m.group(1) == state
    assert bc.run(s).outcome == {"1": "thick", "2": "thin"}[state]


