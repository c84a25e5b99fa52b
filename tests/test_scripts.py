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


def test_continuation_benchmarks_on_their_smallest_cases(tmp_path):
    here = ROOT / "benchmarks" / "continuation"
    run([here / "regimes_qs.py", "--N", "2", "--limit", "1", "--workers", "1", "--out", tmp_path / "r.csv"], tmp_path)
    run([here / "report.py", "--csv", tmp_path / "r.csv"], tmp_path)
    assert "| 2 | 0.015 | 0.045 |" in (tmp_path / "r.md").read_text() and (tmp_path / "r.png").is_file()
    out = run([here / "profile_run.py", "--t", "0.026", "--T", "0.072", "--N", "2", "--D", "0.1186", "--repeat", "1",
               "--out", tmp_path / "p.md"], tmp_path)
    assert "outcome thin" in out and "force calls" in out
