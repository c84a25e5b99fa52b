"""Every kept script and benchmark runs on its smallest case (or, where that takes minutes, answers
--help): a script that no longer matches the package fails here, not in a user's hands."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "data" / "results"


def run(args, tmp_path, timeout=300):
    out = subprocess.run([sys.executable, *map(str, args)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=timeout, env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
                                               "BEADCHAIN_CACHE": str(tmp_path / "cache"), "MPLBACKEND": "Agg"})
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    return out.stdout


@pytest.mark.parametrize("script", ["regimes.py", "reproduce_paper.py", "dt_check.py", "bench_versions.py",
                                    "bench_dstar.py", "lambda_guess_table.py", "bellini_figure.py"])
def test_help(script, tmp_path):
    assert "usage" in run([ROOT / "scripts" / script, "--help"], tmp_path).lower()


def test_lambda_guess_table_from_the_shipped_results(tmp_path):
    out = run([ROOT / "scripts" / "lambda_guess_table.py", "--out", tmp_path / "l.json"], tmp_path)
    assert "N = 62" in out and (tmp_path / "l.json").stat().st_size > 100


def test_bellini_figure_from_the_shipped_sweep(tmp_path):
    shutil.copy(RESULTS / "paper_sweep.sqlite", tmp_path / "s.sqlite")
    run([ROOT / "scripts" / "bellini_figure.py", "--db", tmp_path / "s.sqlite", "--out", tmp_path / "fig"], tmp_path)
    assert (tmp_path / "fig" / "bellini_n2.png").is_file()


def test_regimes_and_reproduce_paper_report_from_what_is_there(tmp_path):
    shutil.copy(RESULTS / "regimes.csv", tmp_path / "regimes.csv")
    run([ROOT / "scripts" / "regimes.py", "--report-only", "--out", tmp_path], tmp_path)
    assert (tmp_path / "regimes.md").read_text().count("|") > 100
    out = subprocess.run([sys.executable, ROOT / "scripts" / "reproduce_paper.py", "--report-only", "--out",
                          tmp_path / "empty"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "no finished task" in out.stderr


def test_bench_dstar_on_one_bellini_pair(tmp_path):
    run([ROOT / "scripts" / "bench_dstar.py", "--N", "2", "--pair", "0.026,0.072", "--repeat", "1", "--workers", "1",
         "--out", tmp_path / "b"], tmp_path)
    text = (tmp_path / "b" / "bench_dstar.md").read_text()
    assert "| 2 | 0.026 | 0.072 |" in text and "converged" in text
    import csv

    row = next(csv.DictReader(open(tmp_path / "b" / "bench_dstar.csv")))
    assert 1.0 < float(row["probe_us"]) < 1e4  # the machine's speed beside the case: a force call in us


def test_continuation_benchmarks_on_their_smallest_cases(tmp_path):
    here = ROOT / "benchmarks" / "continuation"
    run([here / "regimes_qs.py", "--N", "2", "--limit", "1", "--workers", "1", "--out", tmp_path / "r.csv"], tmp_path)
    run([here / "report.py", "--csv", tmp_path / "r.csv"], tmp_path)
    assert "| 2 | 0.015 | 0.045 |" in (tmp_path / "r.md").read_text() and (tmp_path / "r.png").is_file()
    out = run([here / "profile_run.py", "--t", "0.026", "--T", "0.072", "--N", "2", "--D", "0.1186", "--repeat", "1",
               "--out", tmp_path / "p.md"], tmp_path)
    assert "outcome thin" in out and "force calls" in out


def test_reproduce_paper_takes_seeded_quasistatic_searches_for_its_tasks(tmp_path):
    """--seed-search puts finished quasi-static searches into the sweep's database under the
    sweep's own task keys (any N of its tasks), so the sweep and its reports use them; a dynamic
    search's record, or one of a pair the sweep does not hold, is not taken."""
    import json

    def record(N, dstar, protocol="quasistatic", t=0.02, T=0.06):
        end = dict(eps_contact=0.011, eps_snap=0.016)
        return dict(t=t, T=T, N=N, dstar=dstar, lo=dstar - 4e-5, hi=dstar + 4e-5, err=6e-5, status="converged",
                    protocol=dict(protocol=protocol), lo_run=end, hi_run=end, runs=[{}] * 20, wall_s=100.0)

    recs = [record(128, 0.1223), record(256, 0.1224), record(512, 0.1225, protocol="dynamic"),
            record(256, 0.2, t=0.021)]
    files = []
    for i, rec in enumerate(recs):
        files += ["--seed-search", tmp_path / f"s{i}.json"]
        (tmp_path / f"s{i}.json").write_text(json.dumps(rec))
    out = subprocess.run([sys.executable, ROOT / "scripts" / "reproduce_paper.py", "--report-only", "--out",
                          tmp_path / "o", *files, "--nconv-N", "128", "--nconv-N", "256", "--nconv-N", "512"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert "seeded from searches: [(0.02, 0.06, 128), (0.02, 0.06, 256)]" in out.stdout
    # under the keys of the sweep's own tasks (the quasi-static default), so the sweep takes them
    import beadchain as bc
    from beadchain.study.sweep import connect, finished_keys, make_tasks, read_rows

    tasks = make_tasks([(0.02, 0.06)], [128, 256], 1e-4, bc.Protocol(protocol="quasistatic"), 1e4, None,
                       first_rate_by_regime=True)
    conn = connect(tmp_path / "o" / "results.sqlite")
    try:
        assert finished_keys(conn) == {task["key"] for task in tasks}
    finally:
        conn.close()
    rows = sorted((r["N"], r["dstar"]) for r in read_rows(tmp_path / "o" / "results.sqlite"))
    assert rows == [(128, 0.1223), (256, 0.1224)]
