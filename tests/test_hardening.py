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


# ================================================================ second pass (issue "Hardening, second pass")
# Each test names its defect (D1 ... D18); beadchain/files.py is the one place files are written and read.
S2 = ["--t", "0.026", "--T", "0.072", "--N", "2"]


def _db_with_a_row(path, **row):
    from beadchain.study.sweep import connect, write_row

    conn = connect(path)
    write_row(conn, dict(dict(task_key="k", t=0.026, T=0.072, N=2, Ec=1e4, tol=1e-4, protocol="{}", status="ok",
                              dstar=0.1183, err=8e-5, clean=1), **row))
    conn.close()


def test_d1_export_refuses_its_own_database_as_the_csv(tmp_path):
    db = tmp_path / "real.db"
    _db_with_a_row(db)
    before = db.read_bytes()
    assert_one_line_error(cli("export", "--db", db, "--csv", db), "csv", "input")
    link = tmp_path / "link.csv"
    link.symlink_to(db)
    assert_one_line_error(cli("export", "--db", db, "--csv", link), "csv", "symbolic link")
    assert db.read_bytes() == before
    ok = cli("export", "--db", db, "--csv", tmp_path / "out.csv")
    assert ok.exit_code == 0 and (tmp_path / "out.csv").read_text().startswith("N,t,T,dstar,err")


def test_d1_export_does_not_overwrite_a_file_that_is_not_its_csv(tmp_path):
    db = tmp_path / "real.db"
    _db_with_a_row(db)
    notes = tmp_path / "notes.csv"
    notes.write_text("my,own\n1,2\n")
    assert_one_line_error(cli("export", "--db", db, "--csv", notes), "csv", "not a beadchain")
    assert notes.read_text() == "my,own\n1,2\n"


def test_d2_dump_onto_a_symlink_is_refused_and_the_target_kept(tmp_path):
    target = tmp_path / "secret"
    target.write_text("keep me")
    os.chmod(target, 0o600)
    link = tmp_path / "run.lammpstrj"
    link.symlink_to(target)
    assert_one_line_error(cli("run", *S2, "--D", "0.10", "--dump", link), "dump", "symbolic link")
    assert target.read_text() == "keep me" and (os.stat(target).st_mode & 0o777) == 0o600
    assert not (tmp_path / "run.lammpstrj.json").exists()


def test_d2_dump_onto_a_device_or_a_folder_sidecar_is_refused(tmp_path):
    assert_one_line_error(cli("run", *S2, "--D", "0.10", "--dump", "/dev/null"), "dump", "device")
    (tmp_path / "x.lammpstrj.json").mkdir()
    assert_one_line_error(cli("run", *S2, "--D", "0.10", "--dump", tmp_path / "x.lammpstrj"), "folder")


def test_d3_a_cache_that_is_another_file_is_refused(tmp_path):
    from beadchain.search.runcache import RunCache

    pairs = tmp_path / "pairs.csv"
    pairs.write_text("t,T\n0.02,0.03\n")
    with pytest.raises(bc.ParameterError, match="not a run cache"):
        RunCache(pairs)
    db = tmp_path / "s.db"
    _db_with_a_row(db)
    with pytest.raises(bc.ParameterError, match="SQLite"):
        RunCache(db)
    assert pairs.read_text() == "t,T\n0.02,0.03\n"


def test_d4_a_hash_or_question_mark_in_a_db_name_is_checked_as_that_file(tmp_path):
    other = tmp_path / "p"
    conn = sqlite3.connect(other)
    conn.execute("CREATE TABLE mine (x)")
    conn.commit()
    conn.close()
    for name in ("p#3.db", "p?mode=rw.db"):
        evil = tmp_path / name
        evil.write_bytes(other.read_bytes())
        r = cli("sweep", "--N", "2", "--grid", "t=0.026:0.026:1,T=0.072:0.072:1", "--db", evil)
        assert_one_line_error(r, "other tables")
        tables = {row[0] for row in sqlite3.connect(evil).execute("SELECT name FROM sqlite_master")}
        assert tables == {"mine"}


def test_d5_fit_and_export_only_read(tmp_path):
    db = tmp_path / "r.db"
    _db_with_a_row(db)
    _db_with_a_row(db, task_key="k2", T=0.06, dstar=1.2 * 0.086)
    conn = sqlite3.connect(db)
    conn.execute("PRAGMA journal_mode=DELETE")
    conn.close()
    os.chmod(db, 0o444)
    before = db.read_bytes()
    assert cli("fit", "--db", db).exit_code == 0
    assert cli("export", "--db", db, "--csv", tmp_path / "o.csv").exit_code == 0
    assert db.read_bytes() == before
    assert sqlite3.connect(db).execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    empty = tmp_path / "empty.db"
    empty.write_bytes(b"")
    cli("fit", "--db", empty)
    assert empty.read_bytes() == b""


def test_d6_write_input_keeps_foreign_files_and_quotes_its_command(tmp_path):
    folder = tmp_path / "wi2; echo INJECTED &&"
    r = cli("run", *S2, "--D", "0.10", "--write-input", folder)
    assert r.exit_code == 0
    import shlex

    line = [ln for ln in r.output.splitlines() if ln.startswith("run it with:")][0]
    assert shlex.split(line.split(":", 1)[1])[:2] == ["cd", str(folder)]
    assert cli("run", *S2, "--D", "0.11", "--write-input", folder).exit_code == 0  # ours: replaced
    (folder / "in.beadchain").unlink()
    (folder / "in.beadchain").symlink_to(tmp_path / "elsewhere")
    assert_one_line_error(cli("run", *S2, "--D", "0.10", "--write-input", folder), "symbolic link")
    assert not (tmp_path / "elsewhere").exists()
    (folder / "in.beadchain").unlink()
    (folder / "in.beadchain").write_text("my own input\n")
    assert_one_line_error(cli("run", *S2, "--D", "0.10", "--write-input", folder), "not a beadchain")
    assert (folder / "in.beadchain").read_text() == "my own input\n"
    assert_one_line_error(cli("run", *S2, "--D", "0.10", "--write-input", tmp_path / "w", "--json"), "--json")


def test_d6_fit_out_does_not_write_through_a_symlink(tmp_path):
    db = tmp_path / "r.db"
    for i, (t, T) in enumerate(((0.02, 0.03), (0.02, 0.04))):
        _db_with_a_row(db, task_key=f"k{i}", t=t, T=T, dstar=1.2 * (t + T))
    out = tmp_path / "figs"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (out / "dstar_vs_sum.png").symlink_to(victim)
    assert_one_line_error(cli("fit", "--db", db, "--out", out), "symbolic link")
    assert victim.read_text() == "keep"


def test_d7_quasistatic_run_refuses_a_coarse_check_strain_and_gives_thick(tmp_path):
    r = cli("run", *S2, "--D", "0.09", "--protocol", "quasistatic", "--check-strain", "1e-4")
    assert_one_line_error(r, "check_strain", "at most")
    r = cli("run", *S2, "--D", "0.09", "--protocol", "quasistatic", "--json")
    d = json.loads(r.output)
    assert d["outcome"] == "thick" and abs(d["eps_contact"] - 0.0040) < 2e-4


@pytest.mark.parametrize("args,word", [(["--rate", "0.05"], "rate"), (["--rate", "0.01"], "rate"),
                                       (["--rate-factor", "50"], "rate_factor"),
                                       (["--check-strain", "0.02"], "check_strain")])
def test_d8_too_fast_rates_and_coarse_checks_are_refused(args, word):
    assert_one_line_error(cli("run", *S2, "--D", "0.09", *args), word)


def test_d9_an_edited_sidecar_or_nan_dump_is_refused(dumped, tmp_path):
    _, path = dumped
    side = json.loads(path.with_name(path.name + ".json").read_text())
    p = tmp_path / "e.lammpstrj"
    p.write_text(path.read_text())
    for edit in (lambda m: m["scene"].update(D=0.2), lambda m: m["scene"].update(t=0.03),
                 lambda m: m.pop("n_frames"), lambda m: m.pop("box")):
        m = json.loads(json.dumps(side))
        edit(m)
        (tmp_path / "e.lammpstrj.json").write_text(json.dumps(m))
        assert_one_line_error(cli("inspect", p, "--no-animation"))
    lines = path.read_text().splitlines(keepends=True)
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    parts = lines[k].split()
    parts[3] = "nan"
    lines[k] = " ".join(parts) + "\n"
    p.write_text("".join(lines))
    (tmp_path / "e.lammpstrj.json").write_text(json.dumps(side))
    assert_one_line_error(cli("inspect", p, "--no-animation"))


@pytest.mark.parametrize("row", [dict(dstar=None), dict(dstar=float("nan")), dict(dstar="x"), dict(t=0.0)])
def test_d10_d17_rows_marked_ok_without_a_number_are_refused(tmp_path, row):
    db = tmp_path / "r.db"
    _db_with_a_row(db, **row)
    assert_one_line_error(cli("fit", "--db", db), "db")


def _wait_for(cond, limit=90.0):
    start = time.monotonic()
    while not cond():
        assert time.monotonic() - start < limit, "the process never got there"
        time.sleep(0.2)


def test_d11_sigterm_kills_the_pool_and_leaves_no_temporary_folder(tmp_path):
    import subprocess
    import sys

    env = dict(os.environ, BEADCHAIN_CACHE=str(tmp_path / "c"), TMPDIR=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-m", "beadchain.cli", "dstar", *S2, "--workers", "2"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def children():
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True).stdout
        return [int(x) for x in out.split()]

    _wait_for(lambda: len(children()) >= 2 and list(tmp_path.glob("beadchain-*")))
    time.sleep(1)
    kids = children()
    proc.terminate()
    proc.wait(timeout=60)
    time.sleep(1)
    alive = [k for k in kids if os.path.exists(f"/proc/{k}") and "Z" not in open(f"/proc/{k}/stat").read().split()[2]]
    assert not alive, alive
    assert not list(tmp_path.glob("beadchain-*"))


def test_d11_a_second_sigterm_does_not_cut_a_workers_clean_up_short(tmp_path):
    """A pool worker's first SIGTERM unwinds its run and removes its temporary folder; a second
    one arriving during that clean-up (a broken pool's terminate, then the parent's death) is
    ignored.  Here the clean-up itself sends it, before removing anything."""
    import subprocess
    import sys

    code = f"""
import os, shutil, signal, tempfile
from beadchain.interrupts import Terminated, die_with_parent
die_with_parent()
real = shutil.rmtree
def rmtree(path, *a, **k):
    os.kill(os.getpid(), signal.SIGTERM)  # the second, as the clean-up starts
    return real(path, *a, **k)
shutil.rmtree = rmtree
try:
    with tempfile.TemporaryDirectory(prefix="beadchain-", dir={str(tmp_path)!r}) as d:
        open(os.path.join(d, "f"), "w").close()
        os.kill(os.getpid(), signal.SIGTERM)  # the first
        for _ in range(10**8):
            pass
except Terminated:
    print("unwound")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "unwound" in out.stdout, out.stderr
    assert not list(tmp_path.glob("beadchain-*"))


def _sleep_in_a_task(seconds):
    import time

    from beadchain.interrupts import task

    with task():
        time.sleep(seconds)
    return seconds


def test_d11_a_pool_stopped_with_a_run_going_prints_no_traceback(tmp_path):
    """A search that no longer needs a run still going stops its pool (Evaluator.close): the worker
    in the run unwinds it (its error goes back to the pool, as a task's), and the idle worker,
    waiting for a task, ends quietly instead of printing the traceback of a Terminated."""
    import subprocess
    import sys

    code = """
import time
from concurrent.futures import ProcessPoolExecutor
from beadchain.interrupts import die_with_parent
from test_hardening import _sleep_in_a_task
pool = ProcessPoolExecutor(max_workers=2, initializer=die_with_parent, initargs=(True,))
assert pool.submit(_sleep_in_a_task, 0.0).result() == 0.0
running = pool.submit(_sleep_in_a_task, 60.0)
time.sleep(1.0)  # both workers up: one in its task, one waiting
for proc in list(pool._processes.values()):
    proc.terminate()
pool.shutdown(wait=True, cancel_futures=True)
print("stopped")
"""
    here = os.path.dirname(os.path.abspath(__file__))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=here,
                         env=dict(os.environ, PYTHONPATH=here))
    assert "stopped" in out.stdout, out.stderr
    assert "Traceback" not in out.stderr, out.stderr


def test_d11_sigterm_of_a_dumping_run_leaves_nothing(tmp_path):
    import subprocess
    import sys

    env = dict(os.environ, BEADCHAIN_CACHE=str(tmp_path / "c"), TMPDIR=str(tmp_path))
    # (a quasi-static run: Python gets control between its strain steps; a dynamic run's chunk is
    # one LAMMPS command, after which the signal is acted on)
    proc = subprocess.Popen([sys.executable, "-m", "beadchain.cli", "run", "--t", "0.02", "--T", "0.06", "--N", "256",
                             "--D", "0.1224", "--protocol", "quasistatic", "--dump", str(tmp_path / "d.lammpstrj")],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: list(tmp_path.glob("beadchain-*/traj.lammpstrj")))
    assert proc.poll() is None  # running, its folder and a partial dump there
    proc.terminate()
    assert proc.wait(timeout=60) != 0
    assert not list(tmp_path.glob("beadchain-*")) and not (tmp_path / "d.lammpstrj").exists()


def test_d12_huge_values_and_endless_files_are_refused(tmp_path):
    assert_one_line_error(cli("run", *S2, "--D", "1e6"), "D")
    assert_one_line_error(cli("sweep", "--N", "2", "--grid", "t=0.01:0.05:20000,T=0.06:0.1:20000",
                              "--db", tmp_path / "g.db"), "grid", "COUNT")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for args in (["inspect", fifo], ["dstar", *S2, "--cache", fifo], ["sweep", "--N", "2", "--pairs", fifo,
                                                                      "--db", tmp_path / "f.db"]):
        assert_one_line_error(cli(*args), "FIFO")
    assert_one_line_error(cli("dstar", *S2, "--cache", "/dev/zero"), "device")


def test_d13_a_non_ascii_temporary_folder_is_refused_up_front(tmp_path, monkeypatch):
    import tempfile

    odd = tmp_path / "é"
    odd.mkdir()
    monkeypatch.setenv("TMPDIR", str(odd))
    monkeypatch.setattr(tempfile, "tempdir", None)
    assert_one_line_error(cli("run", *S2, "--D", "0.10"), "TMPDIR", "ASCII")


def test_d14_long_names_full_disks_and_leftovers(tmp_path, monkeypatch):
    assert_one_line_error(cli("run", *S2, "--D", "0.10", "--dump", tmp_path / ("x" * 251)), "dump", "longer")
    assert not list(tmp_path.iterdir())
    from beadchain import files

    target = files.output(tmp_path / "t.csv", "csv")

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    with pytest.raises(bc.ParameterError, match="disk is full"):
        with files.atomic(target, "csv") as fh:
            fh.write("a")
            monkeypatch.setattr(os, "fsync", full)
    assert not list(tmp_path.iterdir())  # neither the target nor a partial temporary


def test_d14_a_full_cache_disk_keeps_the_run_and_warns(tmp_path, monkeypatch, capsys):
    from beadchain.search.runcache import RunCache

    cache = RunCache(tmp_path / "runs.jsonl")

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    s = bc.Scene(0.026, 0.072, 2, 0.10)
    cache.put(s, {"outcome": "thick"})
    assert cache.get(s) == {"outcome": "thick"} and "disk is full" in capsys.readouterr().err


def test_d15_api_arguments_are_checked(tmp_path):
    s = bc.Scene(0.026, 0.072, 2, 0.10)
    for call, name in ((lambda: bc.run("s"), "scene"), (lambda: bc.run(None), "scene"),
                       (lambda: bc.Pair("a", 0.072, 2), "t"),
                       (lambda: bc.find_dstar(bc.Pair(0.026, 0.072, 2), cache=5), "cache"),
                       (lambda: bc.Trajectory(None), "path"),
                       (lambda: bc.Scene.from_dict(dict(s.to_dict(), colour=1)), "scene"),
                       (lambda: bc.run(s, dump={"path": str(tmp_path / "d"), "every": '100 "x" id\nshell touch F'}),
                        "dump"),
                       (lambda: bc.run(s, dump={"path": str(tmp_path / "d"), "colour": 1}), "dump")):
        with pytest.raises(bc.ParameterError) as info:
            call()
        assert info.value.name == name
    assert not (tmp_path / "F").exists() and not os.path.exists("F")
    from beadchain.engine.runner import LammpsRunner

    with pytest.raises(bc.ParameterError, match="progress callback raised ZeroDivisionError"):
        LammpsRunner(progress=lambda info: 1 / 0).run(s)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(bc.ParameterError, match="workdir"):
        LammpsRunner(workdir=tmp_path / "afile").run(s)


def test_d16_a_tolerance_no_search_can_reach_is_refused():
    assert_one_line_error(cli("dstar", *S2, "--tol", "5e-11"), "tol", "at least")
    assert_one_line_error(cli("dstar", *S2, "--tol", "5e-7", "--protocol", "dynamic"), "tol", "at least")


@pytest.mark.parametrize("xi", ["99", "30", "1e-20", "0.001"])
def test_d17_theory_over_the_whole_accepted_xi_range(xi):
    r = cli("theory", "--N", "4", "--t", "0.02", "--T", "0.03", "--xi", xi, "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["discriminant_dstar"] == pytest.approx(d["bellini_dstar"], rel=1e-9)


def test_d18_messages_and_flags_name_their_cause(tmp_path, monkeypatch):
    assert_one_line_error(cli("run", *S2, "--D", "0.09", "--gamma", "1e300"), "gamma")
    assert_one_line_error(cli("run", *S2, "--D", "0.09", "--damping-ratio", "1e12"), "damping_ratio")
    assert_one_line_error(cli("dstar", *S2, "--no-cache", "--cache", tmp_path / "c.jsonl"), "no-cache")
    for grid in ("t=0.02:0.03:0,T=0.04:0.05:2", "t=nan:0.03:2,T=0.04:0.05:2"):
        assert_one_line_error(cli("sweep", "--N", "2", "--grid", grid, "--db", tmp_path / "g.db"), "grid")
    assert_one_line_error(cli("sweep", "--N", "2", "--grid", "t=0.02:0.03:2,T=0.04:0.05:2", "--max-sum", "0",
                              "--db", tmp_path / "g.db"), "max_sum")
    bom = tmp_path / "bom.csv"
    bom.write_bytes("\ufefft,T\n0.026,0.072\n".encode("utf-8"))
    from beadchain.study.sweep import read_pairs

    assert read_pairs(bom) == [(0.026, 0.072)]
    monkeypatch.setenv("BEADCHAIN_CACHE", "~/beadchain-test-cache")
    from beadchain._resources import cache_dir

    assert "~" not in str(cache_dir())
    # $BEADCHAIN_CACHE names a folder: a file, or a name ending in .jsonl, is refused before any run
    # (it was made a folder of that name, holding a runs.jsonl of its own)
    runs_file = tmp_path / "runs.jsonl"
    for bad in (str(runs_file), str(bom)):
        monkeypatch.setenv("BEADCHAIN_CACHE", bad)
        with pytest.raises(bc.ParameterError, match="BEADCHAIN_CACHE"):
            cache_dir()
        assert_one_line_error(cli("dstar", *S2), "BEADCHAIN_CACHE")
    assert not runs_file.exists()
    monkeypatch.setenv("BEADCHAIN_CACHE", "~/beadchain-test-cache")
    from beadchain.engine.approach import no_disk

    monkeypatch.setenv("BEADCHAIN_NO_DISK_CACHE", "0")
    assert not no_disk()
    monkeypatch.setenv("BEADCHAIN_NO_DISK_CACHE", "1")
    assert no_disk()
    out = tmp_path / "pf"
    assert_one_line_error(cli("pitchfork", *S2, "--dstar", "nan", "--out", out), "dstar")
    assert not out.exists()
