#!/usr/bin/env python
"""Accuracy of the default D* across regimes: each pair's default search beside a slow
converged search of the same pair.

    python scripts/regimes.py [--out data/results] [--N 2 --N 4 --N 62] [--workers 2] [--only-default]

Per (t, T, N):
- default: `find_dstar` as `beadchain dstar` runs it (protocol None: the first settings by
  regime, beadchain/search/start.py) and tol 1e-4, verified as always (push / 10,
  rate / 4, imperfection / 10 at the final bracket), fresh caches, --workers processes;
- converged: a slow search at push / 10, rate / 4 and the default imperfection, tol 5e-5,
  verified in turn (so its checks run push / 100, rate / 16, imperfection / 10): push
  / 10 and / 100, rate / 4 and / 16, the antisymmetric imperfection at two sizes.

Writes regimes.csv (one row per pair and N, appended as each finishes: an interrupted run
resumes where it stopped) and regimes.md (the table) into --out; regimes.md shows the
quasi-static default's D* beside the references too (from --quasistatic, the regime bench's
table; `--report-only` rewrites regimes.md alone).  A row's final_protocol is
the default search's final settings as JSON (rows made before that column have none), the
value to pass to --beyond-protocol for a reference beyond them; an older regimes.csv is
rewritten with today's columns before rows are added to it.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

from _csvrows import append_rows, case_key
from _fresh import fresh_search

QS_CSV = Path(__file__).resolve().parents[1] / "benchmarks" / "continuation" / "regimes_qs.csv"

# (t, T): T/t from 1.2 to 10, t + T from 0.03 to 0.15
PAIRS = [
    (0.02, 0.025), (0.02, 0.03), (0.03, 0.04), (0.035, 0.05), (0.03, 0.05), (0.04, 0.06),
    (0.01, 0.02), (0.02, 0.04), (0.026, 0.072), (0.015, 0.045), (0.01, 0.04), (0.02, 0.1),
    (0.015, 0.09), (0.01, 0.06), (0.005, 0.05), (0.0125, 0.0175),
]
FIELDS = ["N", "t", "T", "ratio", "sum", "dstar", "err", "status", "lo", "hi", "runs", "wall_s", "clean",
          "final_push", "final_rate_factor", "levels",
          "ref_dstar", "ref_err", "ref_status", "ref_lo", "ref_hi", "ref_runs", "ref_wall_s",
          "diff", "within_1e-4", "within_err", "ref_push", "ref_rate_factor", "ref_final_push", "ref_final_rate_factor",
          "superseded_ref_dstar", "final_protocol"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="data/results")
    ap.add_argument("--N", type=int, action="append", default=None)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--pair", action="append", default=None, help="t,T (repeatable); default: the regime set")
    ap.add_argument("--only-default", action="store_true", help="skip the converged reference")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--quasistatic", default=str(QS_CSV),
                    help="the quasi-static default's D* per pair (benchmarks/continuation/report.py's regimes_qs.csv), "
                         "shown beside the references in regimes.md")
    ap.add_argument("--redo-default", action="store_true",
                    help="search the default again for the rows of --N / --pair that have one (for example after a "
                         "change of the default settings), keeping their converged reference; diff and within_* are "
                         "then against that reference")
    ap.add_argument("--fill-refs", action="store_true",
                    help="only compute the converged reference of rows (of --N / --pair) that have a default but none")
    ap.add_argument("--beyond-final", action="store_true",
                    help="with --fill-refs: (re)compute the reference of rows whose default search refined its settings, "
                         "starting from push / 10 and rate / 4 of the settings the default ended at (the reference is "
                         "then slower than anything the default used); the old reference D* is kept as "
                         "superseded_ref_dstar")
    ap.add_argument("--beyond-protocol", default=None, metavar="JSON",
                    help="with --fill-refs: (re)compute the reference of the rows of --N / --pair starting from push "
                         "/ 10 and rate / 4 of this protocol (a JSON dict of beadchain.Protocol fields, for example "
                         "the final protocol of a newer default search: its approach rate and slow_from are kept); "
                         "the old reference D* is kept as superseded_ref_dstar")
    args = ap.parse_args()

    import beadchain as bc
    from beadchain.errors import BeadchainError

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "regimes.csv"
    done = {}
    if csv_path.exists():
        with open(csv_path, newline="") as fh:
            reader = csv.DictReader(fh)
            for r in reader:
                done[case_key(r)] = r
            header = reader.fieldnames
        if header != FIELDS:  # an older file: rewrite it with today's columns before appending rows
            rewrite(csv_path, done)
    pairs = [tuple(float(v) for v in p.split(",")) for p in args.pair] if args.pair else PAIRS
    Ns = args.N or [2, 4, 62]
    if args.fill_refs:
        p0 = bc.Protocol()
        for N in Ns:
            for t, T in pairs:
                row = done.get((N, t, T))
                if row is None or row.get("dstar") in (None, ""):
                    continue
                start = None
                if args.beyond_protocol:
                    start = bc.Protocol(**json.loads(args.beyond_protocol))
                elif args.beyond_final:
                    push, rate_factor = float(row["final_push"]), float(row["final_rate_factor"])
                    beyond = reference_protocol((push, rate_factor))
                    if (push, rate_factor) == (p0.push, p0.rate_factor) or (
                            row.get("ref_push") not in (None, "")
                            and (float(row["ref_push"]), float(row["ref_rate_factor"])) == (beyond.push, beyond.rate_factor)):
                        continue  # the default did not refine (the standard reference is beyond it), or done
                    start = (push, rate_factor)
                if start is not None:
                    old = row.get("ref_dstar")
                    res = reference(t, T, N, float(row["dstar"]), float(row["err"]), args.workers, start=start)
                    if "ref_dstar" not in res:  # failed: the row keeps its reference, the log says why
                        print(json.dumps(dict(N=N, t=t, T=T, **res)), flush=True)
                        continue
                    row.update(res, superseded_ref_dstar=old)
                elif row.get("ref_dstar") not in (None, ""):
                    continue
                else:
                    row.update(reference(t, T, N, float(row["dstar"]), float(row["err"]), args.workers))
                print(json.dumps(row), flush=True)
                rewrite(csv_path, done)
    elif not args.report_only:
        for N in Ns:
            for t, T in pairs:
                again = args.redo_default and (N, t, T) in done
                if (N, t, T) in done and not again:
                    continue
                row = dict(done[(N, t, T)]) if again else dict(N=N, t=t, T=T, ratio=round(T / t, 4), sum=round(t + T, 6))
                try:
                    d = fresh_search(t, T, N, None, 1e-4, args.workers, runs_file=True)  # as `beadchain dstar`
                    row.update(dstar=d.dstar, err=d.err, status=d.status, lo=d.lo, hi=d.hi, runs=len(d.runs),
                               wall_s=round(d.wall_s, 1), clean=int(d.clean), final_push=d.protocol["push"],
                               final_rate_factor=d.protocol["rate_factor"], levels=len(d.levels),
                               final_protocol=json.dumps(d.protocol, sort_keys=True))
                except BeadchainError as exc:
                    row.update(status="error: " + " ".join(str(exc).split())[:200])
                print(json.dumps(row), flush=True)
                if again and str(row.get("status", "")).startswith("error"):
                    continue  # the row keeps its earlier default; the log line above says why
                if again:  # the reference stands; the default is compared with it again
                    if row.get("ref_dstar") not in (None, "") and row.get("dstar") not in (None, ""):
                        row.update(compare(float(row["dstar"]), float(row["err"]), float(row["ref_dstar"])))
                    done[(N, t, T)] = row
                    rewrite(csv_path, done)
                    continue
                if not args.only_default and "dstar" in row:
                    row.update(reference(t, T, N, row["dstar"], row["err"], args.workers))
                    print(json.dumps(row), flush=True)
                append_rows(csv_path, FIELDS, [row])
                done[(N, t, T)] = row
    write_report(csv_path, out / "regimes.md", Path(args.quasistatic))


def reference_protocol(start=None):
    """The settings a reference starts from: push / 10 and rate / 4 of the default protocol, or
    of ``start`` = (push, rate_factor), or of ``start`` a Protocol (its other settings kept)."""
    import beadchain as bc

    p0 = bc.Protocol()
    if isinstance(start, bc.Protocol):
        return start.replace(push=start.push / 10, rate_factor=start.rate_factor / 4, decide_early=True)
    push, rate_factor = start or (p0.push, p0.rate_factor)
    return p0.replace(push=push / 10, rate_factor=rate_factor / 4)


def reference(t, T, N, dstar, err, workers, start=None) -> dict:
    """The slow converged search of a pair, and how the default (dstar, err) compares with it.

    It runs at push / 10 and rate / 4 of the default protocol, or of ``start`` = (push,
    rate_factor), the settings a default search that refined them ended at.

    It starts at the default's D* (``guess``, spread by twice its err): that changes how many runs
    the bracketing takes, not the bracket, whose ends are outcomes of runs at the slow settings
    (an end that lies outside the first points is found by stepping outward, as in any search).
    """
    from beadchain.errors import BeadchainError

    slow = reference_protocol(start)
    try:
        r = fresh_search(t, T, N, slow, 5e-5, workers, runs_file=True, guess=dstar,
                         spread=min(0.1, max(2.0 * err / dstar, 5e-4)))
    except BeadchainError as exc:
        return dict(ref_status="error: " + " ".join(str(exc).split())[:200])
    started = dict(ref_push=slow.push, ref_rate_factor=slow.rate_factor, ref_final_push=r.protocol["push"],
                   ref_final_rate_factor=r.protocol["rate_factor"])
    return dict(ref_dstar=r.dstar, ref_err=r.err, ref_status=r.status, ref_lo=r.lo, ref_hi=r.hi,
                ref_runs=len(r.runs), ref_wall_s=round(r.wall_s, 1), **started, **compare(dstar, err, r.dstar))


def compare(dstar: float, err: float, ref_dstar: float) -> dict:
    """A default (dstar, err) against its reference: diff = default - reference, and whether it
    lies within 1e-4 and within err."""
    diff = dstar - ref_dstar
    return {"diff": diff, "within_1e-4": int(abs(diff) <= 1e-4), "within_err": int(abs(diff) <= err)}


def rewrite(csv_path: Path, rows: dict):
    """The whole CSV again (atomically), after a row was completed in place."""
    tmp = csv_path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        for row in rows.values():
            w.writerow({k: row.get(k) for k in FIELDS})
    os.replace(tmp, csv_path)


def _f(v, fmt):
    try:
        return format(float(v), fmt)
    except (TypeError, ValueError):
        return str(v) if v not in (None, "") else "-"


def _settings(push, rate_factor) -> str:
    try:
        return f"{float(push):.0e}, {float(rate_factor):g}"
    except (TypeError, ValueError):
        return "-"


def write_report(csv_path: Path, md_path: Path, qs_path: Path = QS_CSV):
    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    rows.sort(key=lambda r: (int(r["N"]), float(r["ratio"]), float(r["sum"])))
    qs = {}
    if qs_path.is_file():
        with open(qs_path, newline="") as fh:
            qs = {case_key(r): r for r in csv.DictReader(fh)}
    import beadchain as bc
    from beadchain.search.start import FAST_BANDS

    standard = reference_protocol()
    lines = ["# D* by regime: the quasi-static default and the dynamic protocol, beside a slow converged search", "",
             "Quasi-static (the default of `beadchain dstar`): tol 1e-4, verified (strain step / 4, Newton tolerance "
             "/ 10, difference step / 10, step-off / 10, damping x 2 and / 2), median wall of 3 fresh searches "
             f"(`{qs_path.name}`, written by `benchmarks/continuation/report.py --from-bench`); `qs - conv` = "
             "quasi-static - converged, `within`: |qs - conv| <= its err + the converged err.", "",
             "Dynamic: tol 1e-4, verified (push / 10, rate / 4, imperfection / 10 at the final bracket), fresh "
             "caches, from the first settings by regime (`beadchain dstar` without a rate: rate_factor "
             f"{' or '.join(sorted({f'{rf:g}' for *_, rf in FAST_BANDS}))} in the bands of beadchain/search/start.py, "
             f"{bc.Protocol().rate_factor:g} elsewhere; rows made before them started at {bc.Protocol().rate_factor:g}, "
             "the column `dynamic ended at` shows where each ended). Converged: push / 10, rate / 4 of the default, tol 5e-5, verified in turn (push / 100, "
             "rate / 16, imperfection at 1e-4 and 1e-5). `diff` = dynamic - converged.", "",
             f"A reference starts at push / 10 and rate / 4 of the default protocol "
             f"({_settings(standard.push, standard.rate_factor)}), or, where the "
             "default search refined its settings and the reference was made with `--beyond-final`, of the settings "
             "the default ended at (column `ref from`): then it is slower than anything the default used.", "",
             "| N | t | T | T/t | t+T | quasi-static D* | err | wall s | qs - conv | within | dynamic D* | err | status | "
             "runs | wall s | dynamic ended at | converged D* | its err | runs | wall s | ref from | diff | ok |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    superseded = []
    for r in rows:
        ref_from = "-"
        if r.get("ref_dstar") not in (None, ""):
            ref_from = _settings(r.get("ref_push") or standard.push, r.get("ref_rate_factor") or standard.rate_factor)
        if r.get("superseded_ref_dstar") not in (None, ""):
            superseded.append(f"N = {r['N']} ({r['t']}, {r['T']}): {_f(r['superseded_ref_dstar'], '.6f')}")
        ok = "-"
        if r.get("diff") not in (None, ""):
            ok = "yes" if r["within_1e-4"] == "1" and r["within_err"] == "1" else "NO"
        q = qs.get(case_key(r), {})
        q_diff, q_ok = "-", "-"
        if q.get("diff") not in (None, ""):  # (report.py's comparison with the same reference)
            q_diff = f"{float(q['diff']):+.1e}"
            q_ok = "yes" if q["within_errs"] == "True" else "NO"
        lines.append(f"| {r['N']} | {r['t']} | {r['T']} | {_f(r['ratio'], '.3g')} | {_f(r['sum'], '.3g')} | "
                     f"{_f(q.get('qs_dstar'), '.6f')} | {_f(q.get('qs_err'), '.1e')} | {_f(q.get('qs_wall_s'), '.1f')} | "
                     f"{q_diff} | {q_ok} | "
                     f"{_f(r.get('dstar'), '.6f')} | {_f(r.get('err'), '.1e')} | {r.get('status') or '-'} | "
                     f"{r.get('runs') or '-'} | {r.get('wall_s') or '-'} | {_settings(r.get('final_push'), r.get('final_rate_factor'))} | "
                     f"{_f(r.get('ref_dstar'), '.6f')} | "
                     f"{_f(r.get('ref_err'), '.1e')} | {r.get('ref_runs') or '-'} | {r.get('ref_wall_s') or '-'} | "
                     f"{ref_from} | {_f(r.get('diff'), '+.1e')} | {ok} |")
    if superseded:
        lines += ["", "References made again `--beyond-final`; the reference before it was: "
                  + "; ".join(superseded) + "."]
    md_path.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
