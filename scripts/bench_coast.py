#!/usr/bin/env python
"""The coast of the approach path against the plain path, run by run and search by search.

    python scripts/bench_coast.py runs data/results/bench_regimes/bench_dstar.jsonl [...]
        [--regimes data/results/regimes.csv] [--N 62] --out data/results/bench_coast
    python scripts/bench_coast.py searches --N 62 --pair 0.015,0.09 [...] --out data/results/bench_coast

A D* search starts its runs from a shared approach path (beadchain.engine.approach).  With
``Protocol.coast_rate_factor`` (the default) that path crosses the stretch where the thin beam
has long buckled and the thick one is still far below its buckling strain at a faster rate, and
goes back to the approach rate early enough for the damping to settle it before the thick beam
buckles (beadchain.engine.numerics.coast_window); the states inside that stretch are never
started from.

``runs``: for every final bracket in the given bench_dstar.jsonl files (and the rows of
regimes.csv that keep their final_protocol) where the coast applies, both ends are run at the
search's final settings and at those of its push check (push / 10, approach / 4), once from the
plain path (coast_rate_factor None) and once from the coasting path, each path computed fresh
and timed.  Outcome, eps_c and eps_s must be the same.  Writes bench_coast_runs.csv / .md.

``searches``: the default search (coasting) and the same search with coast_rate_factor None,
alternating, fresh caches: D*, bracket, runs and wall time of each.  Writes
bench_coast_searches.csv / .md / .png and the searches' records to bench_coast_searches.jsonl.
Rows are appended as they finish; a case already in the CSV is not run again.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _csvrows import append_rows, case_key, final_brackets, read_rows
from _fresh import fresh_caches
from _report import write_markdown
from _side_by_side import add_options, run_and_report

RUN_FIELDS = ["N", "t", "T", "ratio", "setting", "lo", "hi", "coast_rate_factor", "coast_from", "coast_to",
              "coast_settled", "eps_b_thick", "sample_strain", "path_s", "states", "plain_states", "lo_outcome", "lo_eps_c",
              "lo_eps_s", "lo_start", "lo_wall_s", "hi_outcome", "hi_eps_c", "hi_eps_s", "hi_start", "hi_wall_s",
              "cores"]


def _settings(protocol: dict):
    """(name, Protocol): the final settings and those of their push check."""
    from beadchain.model.scene import Protocol
    from beadchain.search.convergence import _moved

    p = Protocol(**protocol).replace(decide_early=False)
    return [("final", p), ("push check", _moved(p, "push", 0.0))]


def _one_path(t, T, N, lo, hi, p):
    """The path of settings ``p`` computed fresh and timed, and full runs at lo and hi from it."""
    import beadchain as bc
    from beadchain.engine import approach
    from beadchain.engine.numerics import resolve
    from beadchain.engine.runner import LammpsRunner

    with fresh_caches():
        top = bc.Scene(t, T, N, hi, protocol=p)
        start = time.perf_counter()
        ap = approach.get_approach(top, need=hi)
        row = dict(path_s=round(time.perf_counter() - start, 2), states=len(ap.eps), plain_states=int(ap.plain.sum()))
        for name, D in (("lo", lo), ("hi", hi)):
            sc = top.replace(D=D)
            st = ap.state_before(D)
            r = LammpsRunner(reuse_approach=True).run(sc)
            row.update({f"{name}_outcome": r.outcome, f"{name}_eps_c": r.eps_contact, f"{name}_eps_s": r.eps_snap,
                        f"{name}_start": 0.0 if st is None else st.eps, f"{name}_wall_s": round(r.wall_s, 2)})
        num = resolve(top)
    return row, num


def compare_case(case):
    """Both paths (plain, coasting) of one case and setting, one after the other in this process."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    (N, t, T), lo, hi, setting, pdict = case
    from beadchain.model.scene import DEFAULT_COAST_RATE_FACTOR, Protocol

    p = Protocol(**pdict)
    rows = []
    for coast in (None, DEFAULT_COAST_RATE_FACTOR):
        row, num = _one_path(t, T, N, lo, hi, p.replace(coast_rate_factor=coast))
        rows.append(dict(N=N, t=t, T=T, ratio=round(T / t, 4), setting=setting, lo=lo, hi=hi, coast_rate_factor=coast,
                         coast_from=num.coast_from, coast_to=num.coast_to, coast_settled=num.coast_settled,
                         eps_b_thick=num.eb_thick, sample_strain=num.check_every_after * num.rate * num.dt,
                         cores=os.cpu_count(), **row))
    return rows


def runs_main(args):
    from dataclasses import asdict

    from beadchain.engine.numerics import resolve
    from beadchain.model.scene import DEFAULT_COAST_RATE_FACTOR, Scene

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "bench_coast_runs.csv"
    done = {(case_key(r), r["setting"]) for r in read_rows(csv_path)}
    cases = final_brackets(args.jsonl, args.regimes)
    todo = []
    for (N, t, T), rec in sorted(cases.items(), key=lambda kv: (kv[0][0], kv[0][2] / kv[0][1])):
        if args.N and N not in args.N:
            continue
        for setting, p in _settings(rec["protocol"]):
            coasting = p.replace(coast_rate_factor=DEFAULT_COAST_RATE_FACTOR)
            if ((N, t, T), setting) in done or resolve(Scene(t, T, N, rec["hi"], protocol=coasting)).coast_rate is None:
                continue
            todo.append(((N, t, T), rec["lo"], rec["hi"], setting, asdict(p)))
    print(f"{len(todo)} cases to run", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for rows in pool.map(compare_case, todo):
            append_rows(csv_path, RUN_FIELDS, rows)
            a, b = rows
            print(f"N={a['N']} ({a['t']}, {a['T']}) {a['setting']}: path {a['path_s']} -> {b['path_s']} s, "
                  f"lo {a['lo_outcome']}/{b['lo_outcome']}, hi {a['hi_outcome']}/{b['hi_outcome']}", flush=True)
    runs_report(csv_path, out)


def _rel(a, b):
    if a in ("", None) or b in ("", None):
        return None
    a, b = float(a), float(b)
    return abs(a - b) / abs(a)


def runs_report(csv_path: Path, out: Path):
    rows = read_rows(csv_path)
    by = {}
    for r in rows:
        by.setdefault((case_key(r), r["setting"]), {})["coast" if r["coast_rate_factor"] else "plain"] = r
    lines = ["Both ends of each final bracket run in full from the plain approach path and from the coasting one "
             "(each computed fresh and timed, one after the other in one process; two such processes at once on "
             f"{os.cpu_count()} cores). `push check`: the final settings' push / 10 with the approach / 4. Coast: "
             "from the strain `from` (4 eps_b(t)) to `to` x eps_b(T), states started from again at `settled` x "
             "eps_b(T). eps_c and eps_s differences are relative, the largest of the two ends; eps_s is interpolated "
             "between the samples of a run, whose grid starts at the run's first state: `/ sample` is the eps_s "
             "difference over their strain spacing.", "",
             "| N | t | T | T/t | settings | coast from / to / settled | path s plain | path s coast | ratio | "
             "outcomes lo, hi (plain = coast) | eps_c diff | eps_s diff | / sample |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    worst = dict(ec=0.0, es=0.0, sample=0.0, same=0, n=0)
    ratios = []
    for ((N, t, T), setting), v in sorted(by.items(), key=lambda kv: (kv[0][0][0], kv[0][0][2] / kv[0][0][1], kv[0][1])):
        if set(v) != {"plain", "coast"}:
            continue
        a, b = v["plain"], v["coast"]
        same = a["lo_outcome"] == b["lo_outcome"] and a["hi_outcome"] == b["hi_outcome"]
        dec = [_rel(a[f"{e}_eps_c"], b[f"{e}_eps_c"]) for e in ("lo", "hi")]
        des = [_rel(a[f"{e}_eps_s"], b[f"{e}_eps_s"]) for e in ("lo", "hi")]
        dec, des = max(d for d in dec if d is not None), max(d for d in des if d is not None)
        abs_es = max(abs(float(a[f"{e}_eps_s"]) - float(b[f"{e}_eps_s"])) for e in ("lo", "hi")
                     if a[f"{e}_eps_s"] and b[f"{e}_eps_s"])
        per_sample = abs_es / float(b["sample_strain"]) if b.get("sample_strain") else None
        worst.update(ec=max(worst["ec"], dec), es=max(worst["es"], des), sample=max(worst["sample"], per_sample or 0.0),
                     same=worst["same"] + same, n=worst["n"] + 1)
        ratio = float(b["path_s"]) / float(a["path_s"])
        ratios.append(ratio)
        ebT = float(b["eps_b_thick"])
        lines.append(f"| {N} | {t:g} | {T:g} | {T / t:.3g} | {setting} | {float(b['coast_from']):.3g} / "
                     f"{float(b['coast_to']) / ebT:.3f} / {float(b['coast_settled']) / ebT:.2f} x eps_b(T) | "
                     f"{float(a['path_s']):.1f} | {float(b['path_s']):.1f} | {ratio:.2f} | "
                     f"{a['lo_outcome']}, {a['hi_outcome']} ({'same' if same else 'DIFFERENT'}) | {dec:.1e} | {des:.1e} | "
                     f"{'-' if per_sample is None else f'{per_sample:.1e}'} |")
    if worst["n"]:
        lines += ["", f"{worst['same']} of {worst['n']} cases keep both outcomes; largest eps_c difference "
                      f"{worst['ec']:.1e}, largest eps_s difference {worst['es']:.1e} (relative; "
                      f"{worst['sample']:.2g} of a sample spacing); path time coast / "
                      f"plain: median {statistics.median(ratios):.2f} (range {min(ratios):.2f}-{max(ratios):.2f})."]
    write_markdown(out / "bench_coast_runs.md", lines)


def searches_main(args):
    import beadchain as bc

    p0 = bc.Protocol()
    run_and_report(args, Path(args.out) / "bench_coast_searches",
                   [("default (coast)", p0), ("no coast", p0.replace(coast_rate_factor=None))],
                   "Each pair's default D* search (coasting approach path) and the same search with coast_rate_factor None",
                   base="no coast", title="approach path: plain against coasting")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("runs", help="both bracket ends from the plain and the coasting path")
    r.add_argument("jsonl", nargs="*", help="bench_dstar.jsonl files (scripts/bench_dstar.py)")
    r.add_argument("--regimes", default=None, metavar="CSV", help="also the rows of this regimes.csv with a final_protocol")
    r.add_argument("--N", type=int, action="append", default=None)
    r.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    r.add_argument("--out", default="results/bench_coast")
    s = sub.add_parser("searches", help="the default search against the same without the coast")
    add_options(s)
    s.add_argument("--out", default="results/bench_coast")
    args = ap.parse_args()
    (runs_main if args.what == "runs" else searches_main)(args)


if __name__ == "__main__":
    main()
