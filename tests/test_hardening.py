"""Hostile input: paths, numbers and files a user hands the package.  Each test names the
defect of the issue "Hardening" it guards against; every failure must be one line on stderr
and exit code 2, never a traceback, a hang or a wrong number."""
import json
import os
import sqlite3
import time

import numpy as np
import pytest
from click.testing import CliRunner

import beadchain as bc
from beadchain.cli import main

PAIR = ["--t", "0.026", "--T", "0.072"]
N2 = PAIR + ["--N", "2"]


def cli(*args, **kw):
    result = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=True, **kw)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise AssertionError(f"traceback for {args}: {result.exception!r}") from result.exception
    return result


def assert_one_line_error(result, *words):
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert "Traceback" not in result.output + result.stderr
    lines = [ln for ln in result.stderr.splitlines() if ln.startswith("Error")]  # progress lines may precede it
    assert len(lines) == 1 and result.stderr.rstrip().endswith(lines[0]), result.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


# ---------------------------------------------------------------- 1. paths never reach the LAMMPS parser
def test_dump_path_with_newline_does_not_run_shell(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    evil = str(tmp_path / "inj.lammpstrj id\nshell touch PWNED\n#")
    r = cli("run", *N2, "--D", "0.10", "--dump", evil)
    assert not (tmp_path / "PWNED").exists()
    assert r.exit_code == 0 and "outcome      thick" in r.output
    assert os.path.exists(evil) and os.path.exists(evil + ".json")  # written under exactly that name


def test_dump_path_with_dollar_and_spaces_is_taken_literally(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cli("run", *N2, "--D", "0.10", "--dump", "run_v${eps} a b.lammpstrj")
    assert r.exit_code == 0
    assert (tmp_path / "run_v${eps} a b.lammpstrj").exists()
    assert not (tmp_path / "run_v0.lammpstrj").exists()
    assert cli("inspect", "run_v${eps} a b.lammpstrj", "--no-animation").exit_code == 0


def test_temporary_folder_with_spaces(tmp_path, monkeypatch):
    spaced = tmp_path / "with space $HOME #x"
    spaced.mkdir()
    monkeypatch.setenv("TMPDIR", str(spaced))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    res = bc.run(bc.Scene(0.026, 0.072, 2, 0.10))
    assert res.outcome == "thick"


def test_a_quote_in_a_run_folder_is_refused_with_its_reason(tmp_path):
    from beadchain.engine.runner import LammpsRunner

    folder = tmp_path / "it's"
    with pytest.raises(bc.ParameterError, match="quotes"):
        LammpsRunner(workdir=folder).run(bc.Scene(0.026, 0.072, 2, 0.10))


# ---------------------------------------------------------------- 2. searches end
def test_tolerance_below_resolution_is_refused():
    assert_one_line_error(cli("dstar", *N2, "--tol", "1e-20", "--no-cache"), "tol")


def test_search_that_never_meets_contact_ends(tmp_path):
    start = time.perf_counter()
    r = cli("dstar", *N2, "--eps-max", "0.004", "--cache", tmp_path / "c.jsonl")
    assert_one_line_error(r, "eps-max")
    assert time.perf_counter() - start < 120


def test_rounds_count_even_without_new_points():
    from beadchain.search.bisect import Searcher
    from beadchain.errors import SearchError

    s = Searcher(lambda Ds: [dict(outcome="thick") for _ in Ds], dmin=0.05, tol=1e-4, max_rounds=5)
    with pytest.raises(SearchError, match="rounds"):
        for _ in range(10):
            s._eval([0.1])  # the same point again and again


# ---------------------------------------------------------------- 3. budgets are errors
def test_step_budget_is_an_error_naming_its_flag(tmp_path, monkeypatch):
    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    r = cli("run", *N2, "--D", "0.10", "--max-steps", "30000")
    assert_one_line_error(r, "--max-steps")


def test_step_budget_does_not_mark_the_approach_complete(tmp_path, monkeypatch):
    from beadchain.engine.approach import compute_approach

    s = bc.Scene(0.026, 0.072, 2, 0.10, protocol=bc.Protocol(max_steps=30000))
    assert not compute_approach(s).complete


# ---------------------------------------------------------------- 4. workers and tolerances
def test_workers_are_capped_to_the_cores(tmp_path):
    from beadchain.search.bisect import cap_workers

    notes = []
    assert cap_workers(1000, notes.append) == (os.cpu_count() or 1) and "cores" in notes[0]
    with pytest.raises(bc.ParameterError, match="workers"):
        cap_workers(0)


def test_sweep_workers_and_tol_are_checked(tmp_path):
    db = tmp_path / "r.sqlite"
    for args, word in ((("--workers", "-1"), "workers"), (("--workers", "0"), "workers"), (("--tol", "0"), "tol")):
        r = cli("sweep", "--N", "2", "--grid", "t=0.02:0.02:1,T=0.04:0.04:1", "--db", db, *args, "--no-progress")
        assert_one_line_error(r, word)


# ---------------------------------------------------------------- 5. databases checked first
def sqlite_with(path, table_sql):
    conn = sqlite3.connect(path)
    conn.execute(table_sql)
    conn.commit()
    conn.close()
    return path


def test_database_of_another_schema_is_refused_before_any_run(tmp_path):
    db = sqlite_with(tmp_path / "other.sqlite", "CREATE TABLE results (a, b)")
    before = db.read_bytes()
    start = time.perf_counter()
    r = cli("sweep", "--N", "2", "--grid", "t=0.02:0.02:1,T=0.04:0.04:1", "--db", db, "--no-progress")
    assert_one_line_error(r, "schema")
    assert time.perf_counter() - start < 10 and db.read_bytes() == before
    assert not (tmp_path / "other.sqlite-wal").exists()


@pytest.mark.parametrize("content", [b"not a database at all\n", b"\x00\xff" * 100])
def test_a_file_that_is_not_a_database(tmp_path, content):
    db = tmp_path / "x.sqlite"
    db.write_bytes(content)
    assert_one_line_error(cli("fit", "--db", db), "db")
    assert db.read_bytes() == content


def test_database_with_foreign_tables_is_left_alone(tmp_path):
    db = sqlite_with(tmp_path / "mine.sqlite", "CREATE TABLE experiments (x)")
    assert_one_line_error(cli("fit", "--db", db), "other tables")


# ---------------------------------------------------------------- 6. inspect trusts nothing
@pytest.fixture(scope="module")
def dumped(tmp_path_factory):
    d = tmp_path_factory.mktemp("dump")
    path = d / "run.lammpstrj"
    res = bc.run(bc.Scene(0.026, 0.072, 2, 0.10), dump={"path": str(path)})
    return res, path


def test_a_dump_cut_mid_frame_is_refused(dumped, tmp_path):
    _, path = dumped
    cut = tmp_path / "cut.lammpstrj"
    text = path.read_text()
    cut.write_text(text[: int(len(text) * 0.6)])
    (tmp_path / "cut.lammpstrj.json").write_text(path.with_name(path.name + ".json").read_text())
    assert_one_line_error(cli("inspect", cut, "--no-animation"), "cut")


def test_a_stale_sidecar_is_refused(dumped, tmp_path):
    _, path = dumped
    other = tmp_path / "other.lammpstrj"
    bc.run(bc.Scene(0.026, 0.072, 4, 0.14), dump={"path": str(other)})
    (tmp_path / "other.lammpstrj.json").write_text(path.with_name(path.name + ".json").read_text())
    assert_one_line_error(cli("inspect", other, "--no-animation"), "sidecar")


def test_a_failed_run_leaves_no_new_dump_beside_an_old_sidecar(tmp_path, monkeypatch):
    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    path = tmp_path / "run.lammpstrj"
    r = cli("run", *N2, "--D", "0.10", "--max-steps", "1000", "--dump", path)
    assert r.exit_code == 2
    assert not path.exists() and not (tmp_path / "run.lammpstrj.json").exists()


@pytest.mark.parametrize("content", ["", "hello\nworld\n", "\x00\x01binary"])
def test_inspect_of_files_that_are_not_dumps(tmp_path, content):
    p = tmp_path / "x.lammpstrj"
    p.write_text(content)
    (tmp_path / "x.lammpstrj.json").write_text("{}")
    assert_one_line_error(cli("inspect", p, "--no-animation"))


def test_inspect_with_a_bad_sidecar(dumped, tmp_path):
    _, path = dumped
    p = tmp_path / "y.lammpstrj"
    p.write_text(path.read_text())
    for junk in ("{not json", "[1, 2]", json.dumps({"scene": {"t": "x"}})):
        (tmp_path / "y.lammpstrj.json").write_text(junk)
        assert_one_line_error(cli("inspect", p, "--no-animation"), "sidecar")


# ---------------------------------------------------------------- 7-8. caches and CSV files
def test_junk_and_cut_lines_in_the_run_cache(tmp_path):
    from beadchain.search.runcache import RunCache

    path = tmp_path / "runs.jsonl"
    s1, s2 = bc.Scene(0.026, 0.072, 2, 0.10), bc.Scene(0.026, 0.072, 2, 0.11)
    c = RunCache(path)
    c.put(s1, dict(outcome="thick"))
    with open(path, "ab") as fh:
        fh.write(b"\x00\xffjunk\n{\"key\": 1}\n[1,2]\n{\"key\": \"x\", \"result\": {\"outc")  # ends cut, no newline
    c2 = RunCache(path)
    assert c2.get(s1) == dict(outcome="thick") and c2.skipped == 4
    c2.put(s2, dict(outcome="thin"))  # starts on its own line: not glued to the cut one
    c3 = RunCache(path)
    assert c3.get(s1) == dict(outcome="thick") and c3.get(s2) == dict(outcome="thin")


def test_a_truncated_approach_file_heals(tmp_path, monkeypatch):
    from beadchain.engine import approach

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    s = bc.Scene(0.026, 0.072, 2, 0.10)
    approach._memo.clear()
    approach.get_approach(s)
    (f,) = tmp_path.glob("approach-*.npz")
    f.write_bytes(f.read_bytes()[:100])
    approach._memo.clear()
    ap = approach.get_approach(s)
    assert len(ap.eps) > 2
    approach._memo.clear()
    assert len(approach.get_approach(s).eps) == len(ap.eps)  # the file was replaced by a good one


@pytest.mark.parametrize("content", [b"t,T\nabc,0.04\n", b"t,T\n,\n", b"t,T\n0.02\n", b"t,T\n\xff\xfe,0.04\n", b"",
                                     b"a,b\n1,2\n"])
def test_bad_pairs_csv(tmp_path, content):
    p = tmp_path / "pairs.csv"
    p.write_bytes(content)
    r = cli("sweep", "--N", "2", "--pairs", p, "--db", tmp_path / "r.sqlite", "--no-progress")
    assert_one_line_error(r, "pairs")


def test_duplicate_csv_rows_are_one_task(tmp_path):
    from beadchain.study.sweep import read_pairs

    p = tmp_path / "pairs.csv"
    p.write_text("t,T\n0.02,0.04\n0.02,0.04\n0.03,0.05\n")
    assert read_pairs(p) == [(0.02, 0.04), (0.03, 0.05)]


def test_unwritable_outputs(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert_one_line_error(cli("run", *N2, "--D", "0.1", "--write-input", blocker / "sub"))
    assert_one_line_error(cli("run", *N2, "--D", "0.1", "--dump", blocker / "x.lammpstrj"), "dump")
    assert_one_line_error(cli("dstar", *N2, "--cache", blocker / "runs.jsonl"), "cache")
    assert_one_line_error(cli("sweep", "--N", "2", "--grid", "t=0.02:0.02:1,T=0.04:0.04:1", "--db", blocker / "r.sqlite",
                              "--no-progress"), "db")


def test_bad_scheduler_address(tmp_path, monkeypatch):
    from beadchain.study import sweep

    monkeypatch.setattr(sweep, "SCHEDULER_TIMEOUT", "1s")  # the message, not the wait, is under test
    r = cli("sweep", "--N", "2", "--grid", "t=0.02:0.02:1,T=0.04:0.04:1", "--db", tmp_path / "r.sqlite",
            "--scheduler", "tcp://127.0.0.1:1", "--no-progress")
    assert_one_line_error(r, "scheduler")


# ---------------------------------------------------------------- 7, 9. values and messages
@pytest.mark.parametrize("args,word", [
    (["run", "--t", "1e-13", "--T", "0.072", "--N", "2", "--D", "0.1"], "t"),
    (["run", *N2, "--D", "0.1", "--Ec", "1e30"], "Ec"),
    (["run", *N2, "--D", "0.1", "--rate", "1e-300"], "rate"),
    (["run", *N2, "--D", "0.1", "--push", "10"], "push"),
    (["run", *N2, "--D", "0.1", "--imperfection", "-1"], "imperfection"),
    (["theory", "--N", "1000000"], "N"),
    (["theory", "--N", "4", "--xi", "-1"], "xi"),
    (["dstar", *N2, "--guess", "0", "--no-cache"], "guess"),
    (["dstar", *N2, "--guess", "-1", "--no-cache"], "guess"),
])
def test_absurd_values_name_their_parameter(args, word):
    r = cli(*args)
    assert_one_line_error(r, word)


def test_bond_atoms_missing_gets_its_hint():
    from beadchain.engine.dynamic import DynamicDriver
    from beadchain.engine.numerics import resolve

    s = bc.Scene(0.026, 0.072, 2, 0.1)
    msg = str(DynamicDriver.explain(RuntimeError("ERROR: Bond atoms 8 9 missing on proc 0 at step 120"), s, resolve(s)))
    assert "timestep" in msg and "dt-factor" in msg


def test_fit_with_one_pair_per_N(tmp_path):
    from beadchain.study.sweep import connect, write_row

    db = tmp_path / "r.sqlite"
    conn = connect(db)
    write_row(conn, dict(task_key="a", t=0.02, T=0.04, N=2, Ec=1e4, tol=1e-4, protocol="{}", status="ok",
                         dstar=0.07, runs=1, wall_s=0.0, finished_at="x"))
    conn.close()
    assert_one_line_error(cli("fit", "--db", db), "2 or more")


def test_an_approach_file_of_the_wrong_shape_is_run_again_not_rescaled(tmp_path, monkeypatch):
    # a saved path whose arrays do not fit the scene (written by hand under the right name) is
    # neither used nor rescaled into the imperfection check's path: it is run again

    from beadchain.engine import approach

    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    s = bc.Scene(0.026, 0.072, 4, 0.13)
    approach._memo.clear()
    good = approach.get_approach(s, need=0.13)
    (f,) = tmp_path.glob("approach-*.npz")
    np.savez(f, eps=good.eps, dc=good.dc, rel=good.rel[:, :5], vel=good.vel[:, :5], complete=good.complete)
    approach._memo.clear()
    check = approach.get_approach(s.with_protocol(imperfection=1e-5), need=0.13)
    assert check.rel.shape == good.rel.shape and np.isfinite(check.rel).all()
    np.savez(f, eps=good.eps, dc=good.dc, rel=np.full_like(good.rel, np.nan), vel=good.vel, complete=good.complete)
    approach._memo.clear()
    again = approach.get_approach(s, need=0.13)
    assert (again.rel == good.rel).all()
    approach._memo.clear()
