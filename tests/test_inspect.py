"""Trajectories: MDAnalysis returns LAMMPS's coordinates; the outcome re-derived from the
trajectory equals the run's; figures are written."""
import numpy as np
import pytest
from click.testing import CliRunner

import beadchain as bc
from beadchain.cli import main
from beadchain.analysis.trajectory import Trajectory, load_positions
from beadchain.model import theory


@pytest.fixture(scope="module")
def thin_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("traj") / "run.lammpstrj"
    res = bc.run(bc.Scene(0.026, 0.072, 4, 0.14), dump={"path": str(path)})
    return res, path


def raw_dump_frames(path):
    """Positions straight from the dump's text (LAMMPS's own numbers, full precision)."""
    frames, lines = [], open(path).read().splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("ITEM: NUMBER OF ATOMS"):
            n = int(lines[i + 1])
        if lines[i].startswith("ITEM: ATOMS"):
            rows = np.array([[float(v) for v in lines[i + 1 + k].split()] for k in range(n)])
            rows = rows[np.argsort(rows[:, 0])]
            frames.append(rows[:, 3:5])
            i += n
        i += 1
    return np.asarray(frames)


def test_mdanalysis_positions_are_lammps_positions(thin_run):
    _, path = thin_run
    ours, _, ids = load_positions(path)
    raw = raw_dump_frames(path)
    assert ours.shape == raw.shape
    # the LAMMPSDUMP reader shifts by the box's lower bounds (-0.67, -1.1 here): corrected;
    # MDAnalysis keeps float32, hence the 1e-7 tolerance
    np.testing.assert_allclose(ours, raw, atol=2e-7, rtol=0)
    assert list(ids) == list(range(1, len(ids) + 1))


@pytest.fixture(scope="module")
def thin_run_on_checks(tmp_path_factory):
    """The run of ``thin_run`` with a frame at every check (the dump's default frames are finer)."""
    from beadchain.engine.numerics import resolve

    scene = bc.Scene(0.026, 0.072, 4, 0.14)
    path = tmp_path_factory.mktemp("traj") / "run.lammpstrj"
    res = bc.run(scene, dump={"path": str(path), "every": resolve(scene).check_every})
    return res, path


def test_outcome_from_trajectory_equals_run(thin_run_on_checks, thin_run):
    # frames at the checks: the trajectory's samples are the series', so eps_s is the same number
    res, path = thin_run_on_checks
    d = Trajectory(path).derive()
    assert d["outcome"] == res.outcome == "thin"
    assert d["eps_contact"] == pytest.approx(res.eps_contact, rel=1e-9)
    assert d["eps_snap"] == pytest.approx(res.eps_snap, rel=1e-6)
    # the default frames (finer than the checks): the same outcome and contact, eps_s within a sample
    res, path = thin_run
    d = Trajectory(path).derive()
    n = res.numerics
    assert d["outcome"] == res.outcome == "thin"
    assert d["eps_contact"] == pytest.approx(res.eps_contact, rel=1e-9)
    assert abs(d["eps_snap"] - res.eps_snap) < n["rate"] * n["dt"] * n["check_every_after"]


def test_snap_shape_and_pandey(thin_run):
    _, path = thin_run
    shape = Trajectory(path).snap_shape()
    assert set(shape) == {"thin", "thick"}
    assert shape["thin"]["pandey_eps"] == pytest.approx(6.73 * 0.026**2)
    assert shape["thin"]["shape"] in ("symmetric", "asymmetric")


def test_clamped_modes_are_symmetric_and_antisymmetric():
    sym, anti = theory.clamped_modes(62)
    np.testing.assert_allclose(sym, sym[::-1], atol=1e-10)
    np.testing.assert_allclose(anti, -anti[::-1], atol=1e-10)
    assert abs(sym @ anti) < 1e-10


def test_inspect_cli_writes_figures(thin_run, tmp_path):
    _, path = thin_run
    res = CliRunner().invoke(main, ["inspect", str(path), "--out", str(tmp_path), "--no-animation"])
    assert res.exit_code == 0, res.output
    assert "outcome      thin" in res.output
    assert (tmp_path / "shapes.png").stat().st_size > 10000
    assert (tmp_path / "centre_nodes.png").stat().st_size > 10000


def test_quasistatic_dump_inspected_gives_the_runs_outcome(tmp_path):
    """One frame per accepted strain step (and per sample of a snap's dynamics), its strains in the
    sidecar: the trajectory read back gives the run's outcome and snap strain.  Its contact frame is
    the run's first state in contact or the next: the continuation locates contact to 1e-4 of the
    thin beam's eps_b, where the overlap (1e-9 of L here) is below the float32 resolution of
    MDAnalysis's coordinates, which the next state's is not."""
    path = tmp_path / "qs.lammpstrj"
    res = bc.run(bc.Scene(0.026, 0.072, 2, 0.10, protocol=bc.Protocol(protocol="quasistatic")), dump={"path": str(path)})
    traj = Trajectory(path)
    d = traj.derive()
    assert d["outcome"] == res.outcome == "thick"
    first = int(np.nonzero(res.series[:, 3] > 0)[0][0])
    assert res.eps_contact <= res.series[first, 0] <= res.eps_contact + 20 * res.numerics["check_strain"]
    assert d["frame_contact"] in (first, first + 1)
    # eps_s is interpolated between the two frames around the crossing of the thick beam's
    # deflection; MDAnalysis's float32 coordinates (a few ulps of the largest, |x| <= D) move it by
    # at most that rounding over the deflection's change between the frames, times their interval
    eps = np.asarray(traj.eps)
    i = int(np.searchsorted(eps, res.eps_snap)) - 1
    span = eps[min(i + 1, len(eps) - 1)] - eps[max(i, 0)]
    j = int(np.searchsorted(res.series[:, 0], res.eps_snap))
    change = abs(res.series[j, 2] - res.series[j - 1, 2])
    ulp = float(np.spacing(np.float32(res.scene.D)))
    assert span > 0 and change > 0
    assert abs(d["eps_snap"] - res.eps_snap) <= 4.0 * ulp / change * span
    assert abs(d["eps_snap"] - res.eps_snap) <= 0.01 * span
    assert len(traj.eps) == len(res.series) and np.all(np.diff(traj.eps) >= 0)


def test_universe_is_the_corrected_mdanalysis_universe(thin_run):
    _, path = thin_run
    u = Trajectory(path).universe
    raw = raw_dump_frames(path)
    u.trajectory[-1]
    order = np.argsort(u.atoms.ids)
    np.testing.assert_allclose(u.atoms.positions[order, :2], raw[-1], atol=2e-7)


def test_animation_has_labelled_axes_and_holds_the_clamps(thin_run, tmp_path, monkeypatch):
    from matplotlib import animation as mpl_animation

    from beadchain.analysis import plots

    seen = {}
    real_save = mpl_animation.Animation.save

    def save(self, filename, *a, **kw):  # keep the axes the GIF is drawn on
        seen["ax"] = self._fig.axes[0]
        return real_save(self, filename, *a, **kw)

    monkeypatch.setattr(mpl_animation.Animation, "save", save)
    traj = Trajectory(thin_run[1])
    paths = plots.animate(traj, tmp_path, max_frames=8)
    assert paths["gif"].stat().st_size > 1000
    ax = seen["ax"]
    assert "x" in ax.get_xlabel() and "L" in ax.get_xlabel() and "y" in ax.get_ylabel()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    beads = np.concatenate([traj.beam("thin"), traj.beam("thick")], axis=1).reshape(-1, 2)
    # every bead, the clamp pairs at y = -+(1/2 + 1/N) included, lies inside the limits
    assert x0 < beads[:, 0].min() and beads[:, 0].max() < x1 and y0 < beads[:, 1].min() and beads[:, 1].max() < y1
    assert beads[:, 1].max() >= 0.5 + 1 / 4 - 1e-6


def test_a_dump_ends_on_the_state_the_run_was_decided_on(tmp_path):
    # after contact the run halts on its checks (every check_every_after steps), which are not
    # frames of the dump (every frame_every steps) at this rate: the last state is appended
    p = bc.Protocol(rate_factor=0.02, approach_rate_factor=0.08)
    path = tmp_path / "lo.lammpstrj"
    res = bc.run(bc.Scene(0.02, 0.03, 4, 0.05986191, protocol=p), dump={"path": str(path)})
    traj = Trajectory(path)
    d = traj.derive()
    assert res.outcome == d["outcome"] == "thick"
    # the last frame is the state the run halted on (its last sample), and that state is decided;
    # a frame between two checks may show the decision first (frames are finer than the checks)
    assert traj.eps[-1] == pytest.approx(res.series[-1, 0], rel=1e-12)
    assert int(traj.series()[-1, 4]) in (1, 2) and d["frame_decided"] <= len(traj.eps) - 1
    assert d["eps_snap"] == pytest.approx(res.eps_snap, rel=1e-3)
    # the frames keep the check strain's spacing (down to 100 steps), finer than the checks (>= 400)
    import json

    n = res.numerics
    assert json.loads((tmp_path / "lo.lammpstrj.json").read_text())["every"] == n["frame_every"] < n["check_every"]
    shape = traj.snap_shape()
    assert shape["thick"]["shape"] == "asymmetric" and shape["thin"]["shape"] == "symmetric"


def test_a_dump_with_the_slow_rate_from_slow_from_maps_its_frames_to_strain(tmp_path):
    """The rate changes at slow_from, not at contact: the sidecar's strain pieces say so, and the
    outcome re-derived from the trajectory is the run's."""
    import json

    s = bc.Scene(0.026, 0.072, 2, 0.14, protocol=bc.Protocol(rate_factor=0.02, approach_rate_factor=0.08, slow_from=0.0125))
    path = tmp_path / "w.lammpstrj"
    from beadchain.engine.numerics import resolve

    res = bc.run(s, dump={"path": str(path), "every": resolve(s).check_every})  # frames at the checks
    pieces = json.loads((tmp_path / "w.lammpstrj.json").read_text())["strain"]
    assert len(pieces) == 2 and pieces[1][1] == pytest.approx(0.0125, abs=2 * pieces[0][2])
    assert pieces[1][2] == pytest.approx(pieces[0][2] / 4, rel=1e-12)
    d = Trajectory(path).derive()
    assert d["outcome"] == res.outcome == "thin"
    assert d["eps_contact"] == pytest.approx(res.eps_contact, rel=1e-9)
    # eps_s is interpolated between samples: the frames (every check_every steps) and the series
    # (every check_every_after steps after the switch) sample the slow stretch differently
    n = res.numerics
    assert abs(d["eps_snap"] - res.eps_snap) < 0.05 * n["rate"] * n["dt"] * n["check_every_after"]
