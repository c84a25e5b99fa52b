"""Sweeps: resumable after kill -9, safe with two writers, lambda fit, a LocalCluster run."""
import json
import os
import signal
import multiprocessing
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

import beadchain as bc
from beadchain.search.start import start_rate_factor
from beadchain.study.sweep import connect, fit_lambda, make_tasks, parse_grid, read_rows, write_row

PAIRS = [(0.02, 0.04), (0.02, 0.05), (0.03, 0.04), (0.03, 0.05)]


def fake_row(i, t=0.02, T=0.04):
    return dict(task_key=f"task-{i}", t=t, T=T, N=2, Ec=1e4, tol=1e-4, protocol="{}", status="ok",
                dstar=1.2 * (t + T), lo=0.0, hi=0.0, err=0.0, runs=1, wall_s=0.0, finished_at="now")


def test_grid_parsing_and_validation():
    pairs = parse_grid("t=0.01:0.03:3,T=0.02:0.04:3", max_sum=0.06)
    assert all(t < T and t + T < 0.06 for t, T in pairs)
    with pytest.raises(bc.ParameterError, match="grid"):
        parse_grid("t=0.01:0.03:3")
    with pytest.raises(bc.ParameterError, match="t"):
        make_tasks([(0.05, 0.03)], [2], 1e-4, bc.Protocol(), 1e4, None)


def test_fit_on_synthetic_data_recovers_lambda():
    rng = np.random.default_rng(1)
    s = rng.uniform(0.03, 0.15, 40)
    d = 1.4 * s + rng.normal(0, 1e-4, 40)
    f = fit_lambda(s, d)
    assert f["lambda"] == pytest.approx(1.4, abs=4 * f["se"])
    assert 0 < f["se"] < 1e-3 and f["n"] == 40
    exact = fit_lambda(s, 1.25 * s)
    assert exact["lambda"] == pytest.approx(1.25, rel=1e-12) and exact["se"] < 1e-12


WRITER = r"""
import sys, time
sys.path.insert(0, {root!r})
from beadchain.study.sweep import connect, write_row
conn = connect({db!r})
for i in range({n}):
    write_row(conn, dict(task_key="{tag}-%d" % i, t=0.02, T=0.04, N=2, Ec=1e4, tol=1e-4, protocol="{{}}",
                         status="ok", dstar=0.07, runs=1, wall_s=0.0, finished_at="x"))
    time.sleep({pause})
"""


def _writer(db, tag, n, pause):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = WRITER.format(root=root, db=str(db), n=n, tag=tag, pause=pause)
    return subprocess.Popen([sys.executable, "-c", code])


def test_two_concurrent_writers(tmp_path):
    db = tmp_path / "r.sqlite"
    a, b = _writer(db, "a", 200, 0.0), _writer(db, "b", 200, 0.0)
    assert a.wait(120) == 0 and b.wait(120) == 0
    rows = read_rows(db)
    assert len(rows) == 400 and len({r["task_key"] for r in rows}) == 400
    assert sqlite3.connect(db).execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def _open_at_once(db, barrier, failures):
    barrier.wait()
    try:
        connect(db).close()
    except sqlite3.OperationalError:
        with failures.get_lock():
            failures.value += 1


def test_many_processes_opening_a_new_database_at_once(tmp_path):
    # switching a new file to WAL skips SQLite's busy handler: before connect() retried it,
    # this failed 8 times in 600 openings here
    ctx = multiprocessing.get_context("fork")
    failures = ctx.Value("i", 0)
    for i in range(150):
        barrier = ctx.Barrier(4)
        procs = [ctx.Process(target=_open_at_once, args=(tmp_path / f"{i}.sqlite", barrier, failures)) for _ in range(4)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(60)
        assert all(p.exitcode == 0 for p in procs)
    assert failures.value == 0


def test_kill_minus_9_loses_no_finished_row(tmp_path):
    db = tmp_path / "r.sqlite"
    p = _writer(db, "k", 100000, 0.001)
    deadline = time.time() + 120  # wait for rows, not for a time: the kill comes mid-stream however loaded
    while time.time() < deadline and not (db.exists() and len(read_rows(db)) >= 20):
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait(30)
    rows = read_rows(db)
    keys = [r["task_key"] for r in rows]
    assert len(keys) > 10 and len(keys) == len(set(keys))
    # every row is whole, and they are the first ones, in order: nothing lost in between
    assert sorted(int(k.split("-")[1]) for k in keys) == list(range(len(keys)))
    assert all(r["dstar"] == 0.07 and r["finished_at"] == "x" for r in rows)
    assert sqlite3.connect(db).execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_write_row_skips_duplicates(tmp_path):
    conn = connect(tmp_path / "r.sqlite")
    assert write_row(conn, fake_row(1)) and not write_row(conn, fake_row(1))


SWEEP = [sys.executable, "-m", "beadchain.cli", "sweep", "--N", "2", "--grid", "t=0.02:0.03:2,T=0.04:0.05:2",
         "--tol", "1e-3", "--workers", "2", "--no-progress"]


def test_local_cluster_sweep_resumes_after_kill(tmp_path):
    db = tmp_path / "sweep.sqlite"
    # the run folders of the workers killed below (a kill -9 leaves them) go in this test's folder
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = dict(os.environ, BEADCHAIN_CACHE=str(tmp_path / "cache"), TMPDIR=str(scratch))
    cmd = SWEEP + ["--db", str(db), "--cache", str(tmp_path / "runs.jsonl")]
    # first: kill -9 the whole sweep (and its workers) once one task is in the database
    p = subprocess.Popen(cmd, env=env, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and p.poll() is None:
        if db.exists() and len(read_rows(db)) >= 1:
            break
        time.sleep(0.2)
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(30)
    first = read_rows(db)
    assert 1 <= len(first) <= 4
    # then: the same command finishes the rest, with no duplicates
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = read_rows(db)
    assert len(rows) == 4 and len({r["task_key"] for r in rows}) == 4
    assert {(r["t"], r["T"]) for r in rows} == set(PAIRS)
    assert all(r["status"] == "ok" and r["outcome_lo"] == "thick" and r["outcome_hi"] == "thin" for r in rows)
    assert all(r["lammps_version"] and r["beadchain_version"] == bc.__version__ for r in rows)
    # the settings each search ended on are kept (the shape runs at the bracket ends use them)
    # each task starts from its regime's first settings (N = 2 at T/t >= 2: rate_factor 0.16) and
    # never ends faster than it started
    assert all(json.loads(r["final_protocol"])["rate_factor"] <= start_rate_factor(r["t"], r["T"], r["N"]) for r in rows)
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert "4 already finished, 0 run now" in again.stdout


def test_weighted_fit_by_ratio_band_recovers_each_bands_lambda(tmp_path):
    """Synthetic D* with lambda 1.46 below T/t 1.55 and 1.52 above 2, each with its err: the
    weighted fit gives each band's lambda within its se, and the overall lambda lies between."""
    from beadchain.study.sweep import fit_db

    rng = np.random.default_rng(3)
    db = tmp_path / "r.sqlite"
    conn = connect(db)
    i = 0
    for lam, ratios in ((1.46, np.linspace(1.2, 1.5, 7)), (1.52, np.linspace(2.0, 4.4, 7))):
        for ratio in ratios:
            t = rng.uniform(0.01, 0.03)
            T = ratio * t
            err = rng.uniform(3e-5, 1.2e-4)
            d = lam * (t + T) + rng.normal(0, err)
            write_row(conn, dict(fake_row(i, t, T), dstar=d, err=err, lo=d - err, hi=d + err, clean=1))
            i += 1
    # an outlier with a huge err must hardly move the weighted fit
    write_row(conn, dict(fake_row(99, 0.02, 0.025), dstar=2.0 * 0.045, err=0.05, clean=1))
    conn.close()
    f = fit_db(db)[2]
    assert f["weighted"] and f["n"] == 15
    bands = {b["ratio_min"]: b for b in f["by_ratio"]}
    assert bands[1.0]["lambda"] == pytest.approx(1.46, abs=4 * bands[1.0]["se"] + 1e-4)
    assert bands[2.0]["lambda"] == pytest.approx(1.52, abs=4 * bands[2.0]["se"] + 1e-4)
    assert bands[1.0]["n"] == 8 and bands[2.0]["n"] == 7 and 1.55 not in bands  # no pair in [1.55, 2)
    assert 1.46 < f["lambda"] < 1.52
    assert f["chi2_red"] > 10  # one line does not describe two bands


def test_export_csv_and_sweep_json(tmp_path):
    import csv

    from click.testing import CliRunner

    from beadchain.cli import main

    db = tmp_path / "r.sqlite"
    conn = connect(db)
    write_row(conn, dict(fake_row(1, 0.02, 0.04), dstar=0.0725, err=6e-5))
    write_row(conn, dict(fake_row(2, 0.02, 0.03), status="no-dstar", message="push-dependent", dstar=None))
    conn.close()
    r = CliRunner().invoke(main, ["export", "--db", str(db), "--csv", str(tmp_path / "out.csv")])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(open(tmp_path / "out.csv")))
    assert list(rows[0])[:6] == ["N", "t", "T", "dstar", "err", "lambda"]
    ok = [x for x in rows if x["dstar"]]
    assert len(rows) == 2 and float(ok[0]["lambda"]) == pytest.approx(0.0725 / 0.06)
    # a sweep whose one task is finished runs nothing and lists the database: as JSON and as a table
    # (the CLI without --rate-factor starts each task from its regime's first settings)
    key = make_tasks([(0.02, 0.04)], [2], 1e-4, bc.Protocol(), 1e4, None, first_rate_by_regime=True)[0]["key"]
    conn = connect(db)
    write_row(conn, dict(fake_row(3, 0.02, 0.04), task_key=key, dstar=0.0726, err=5e-5))
    conn.close()
    args = ["sweep", "--N", "2", "--grid", "t=0.02:0.02:1,T=0.04:0.04:1", "--db", str(db), "--no-progress",
            "--protocol", "dynamic"]
    r = CliRunner().invoke(main, args + ["--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["summary"]["skipped"] == 1 and d["summary"]["finished"] == 0 and len(d["tasks"]) == 3
    assert sorted(t["lambda"] for t in d["tasks"] if t["lambda"]) == pytest.approx([0.0725 / 0.06, 0.0726 / 0.06])
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0 and "0.072600" in r.output and "push-dependent" in r.output


def test_fit_json_and_figures(tmp_path):

    from click.testing import CliRunner

    from beadchain.cli import main

    db = tmp_path / "r.sqlite"
    conn = connect(db)
    for i, (t, T) in enumerate([(0.02, 0.025), (0.03, 0.04), (0.02, 0.06), (0.02, 0.08)]):
        write_row(conn, dict(fake_row(i, t, T), N=4, dstar=1.2 * (t + T) * (1 + 0.01 * i), err=5e-5, clean=1))
    conn.close()
    r = CliRunner().invoke(main, ["fit", "--db", str(db), "--json", "--out", str(tmp_path / "figs")])
    assert r.exit_code == 0, r.output
    f = json.loads(r.output.splitlines()[0])["fits"]["4"]  # figure names follow on stderr
    assert {"lambda", "se", "n", "by_ratio"} <= set(f) and "lam" not in f
    assert [(b["ratio_min"], b["n"]) for b in f["by_ratio"]] == [(1.0, 2), (2.0, 2)]
    for stem in ("dstar_vs_sum", "lambda_collapse", "dstar_plane"):
        for ext in ("png", "pdf"):
            assert (tmp_path / "figs" / f"{stem}.{ext}").stat().st_size > 1000


def test_search_workers_runs_the_tasks_in_process_with_multi_section(tmp_path):
    """A few long tasks, fewer than the cores: each search gets the workers instead of each task."""
    from beadchain.errors import ParameterError
    from beadchain.study.sweep import run_sweep

    db = tmp_path / "sweep.sqlite"
    tasks = make_tasks([(0.02, 0.05)], [2], 1e-4, bc.Protocol(), 1e4, str(tmp_path / "runs.jsonl"))
    with pytest.raises(ParameterError, match="search_workers"):
        run_sweep(tasks, db, search_workers=0)
    summary = run_sweep(tasks, db, search_workers=2)
    assert summary["finished"] == 1 and summary["failed"] == 0
    (row,) = read_rows(db)
    assert row["message"] == "searched with 2 workers"
    assert row["outcome_lo"] == "thick" and row["outcome_hi"] == "thin" and row["hi"] - row["lo"] <= 1e-4
    # N = 2 is Bellini's truss: lambda 1.206-1.208 at every T/t in the paper sweep (data/results)
    assert abs(row["dstar"] / 0.07 - 1.2068) < 0.002
    assert run_sweep(tasks, db, search_workers=2)["skipped"] == 1


def test_the_queue_puts_the_longest_searches_first():
    """Sweep tasks go to the workers largest N first, then most unequal beams first (the
    searches measured longest), keeping the given order among equals."""
    from beadchain.study.sweep import expected_order

    tasks = [dict(N=2, t=0.02, T=0.03), dict(N=62, t=0.02, T=0.03), dict(N=62, t=0.0125, T=0.1),
             dict(N=128, t=0.02, T=0.06), dict(N=4, t=0.01, T=0.1), dict(N=62, t=0.03, T=0.045)]
    order = sorted(tasks, key=expected_order)
    assert [(d["N"], d["t"]) for d in order] == [(128, 0.02), (62, 0.0125), (62, 0.02), (62, 0.03), (4, 0.01), (2, 0.02)]
