#!/usr/bin/env python
"""A faster approach before contact, measured side by side with the default search.

    python scripts/bench_approach_rate.py --out data/results/bench_approach_rate [--N 62]
        [--pair 0.015,0.09 ...] [--factor 4] [--repeat 1] [--workers 2]

Before the beams touch, each beam only buckles on its own; the default runs that stretch at
the rate after contact (rate_factor 0.08, in units tied to the thin beam's slowest mode).  At
large T/t contact comes late (near the thick beam's buckling strain, (T/t)^2 times the thin
one's), and at N = 62 that approach is the largest part of a search.  This script runs each
pair's default search and the same search with the approach --factor times faster
(``Protocol(approach_rate_factor=factor * rate_factor)``), alternating, with fresh caches.  The
search checks the faster approach itself: its push check runs push / 10 with the approach / 4
(down to the rate after contact), as for any search whose approach runs faster than its rate.

Writes bench_approach_rate.csv, .md (the table: D*, err, runs, wall time of each, their ratio,
the converged reference of data/results/regimes.csv) and .png into --out; each search's record
(levels, checks, runs) goes to bench_approach_rate.jsonl.  Rows are appended as they finish.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
from pathlib import Path

from _csvrows import append_rows, read_rows, regime_pairs
from _fresh import fresh_caches
from _report import pyplot, write_markdown

FIELDS = ["N", "t", "T", "ratio", "variant", "approach_rate_factor", "dstar", "err", "lo", "hi", "status", "runs",
          "levels", "wall_s", "walls", "ref_dstar", "diff_ref", "cores"]


def search(t, T, N, protocol, workers, tol):
    from beadchain.search.dstar import Pair, find_dstar

    with fresh_caches():  # nothing reused between searches
        return find_dstar(Pair(t, T, N), tol=tol, protocol=protocol, workers=workers, cache=None)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/bench_approach_rate")
    ap.add_argument("--N", type=int, action="append", default=None)
    ap.add_argument("--pair", action="append", default=None, help="t,T (repeatable) [default: 0.015,0.09 and 0.02,0.1]")
    ap.add_argument("--factor", type=float, default=4.0, help="the approach's rate over the rate after contact")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--regimes", default="data/results/regimes.csv", help="where the converged references are")
    args = ap.parse_args()

    import beadchain as bc

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    p0 = bc.Protocol()
    variants = [("default", p0), (f"approach x {args.factor:g}", p0.replace(approach_rate_factor=args.factor * p0.rate_factor))]
    pairs = [tuple(float(v) for v in p.split(",")) for p in (args.pair or ["0.015,0.09", "0.02,0.1"])]
    csv_path = out / "bench_approach_rate.csv"
    done = {(int(r["N"]), float(r["t"]), float(r["T"]), r["variant"]) for r in read_rows(csv_path)}
    Ns = args.N or [62]
    refs = regime_pairs(Path(args.regimes), Ns)
    for N in Ns:
        for t, T in pairs:
            if all((N, t, T, name) in done for name, _ in variants):
                continue
            walls = {name: [] for name, _ in variants}
            last = {}
            for _ in range(args.repeat):
                for name, p in variants:  # alternating: both see the same machine
                    res = search(t, T, N, p, args.workers, args.tol)
                    walls[name].append(res.wall_s)
                    last[name] = res
                    print(f"N={N} ({t}, {T}) {name}: D* {res.dstar:.6f} +- {res.err:.1e} {res.status}, "
                          f"{len(res.runs)} runs, {res.wall_s:.1f} s", flush=True)
            ref = refs.get((N, t, T))
            rows = []
            for name, p in variants:
                res = last[name]
                rows.append(dict(N=N, t=t, T=T, ratio=round(T / t, 4), variant=name,
                                 approach_rate_factor=p.approach_rate_factor or p.rate_factor, dstar=res.dstar,
                                 err=res.err, lo=res.lo, hi=res.hi, status=res.status, runs=len(res.runs),
                                 levels=len(res.levels), wall_s=statistics.median(walls[name]),
                                 walls=" ".join(f"{w:.1f}" for w in walls[name]), ref_dstar=ref,
                                 diff_ref=None if ref is None else res.dstar - ref, cores=os.cpu_count()))
                with open(out / "bench_approach_rate.jsonl", "a") as fh:
                    fh.write(json.dumps(dict(N=N, t=t, T=T, variant=name, **{k: v for k, v in res.to_dict().items()
                                                                             if k in ("dstar", "lo", "hi", "err", "status",
                                                                                      "protocol", "wall_s", "levels",
                                                                                      "checks", "runs")})) + "\n")
            append_rows(csv_path, FIELDS, rows)
    report(csv_path, out, args)


def report(csv_path: Path, out: Path, args):
    rows = read_rows(csv_path)
    by = {}
    for r in rows:
        by.setdefault((int(r["N"]), float(r["t"]), float(r["T"])), {})[r["variant"]] = r
    lines = [f"Each pair's default D* search and the same search with the approach before contact faster, "
             f"alternating, fresh caches, tol {args.tol:g}, {args.workers} workers, {os.cpu_count()} cores. "
             "`ref`: the converged reference of regimes.csv.", "",
             "| N | t | T | T/t | search | approach rate_factor | D* | err | bracket | status | runs | wall s | "
             "wall / default | D* - ref |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (N, t, T), vs in sorted(by.items()):
        base = float(vs["default"]["wall_s"]) if "default" in vs else None
        for name, r in vs.items():
            diff = f"{float(r['diff_ref']):+.1e}" if r.get("diff_ref") else "-"
            ratio = f"{float(r['wall_s']) / base:.2f}" if base else "-"
            lines.append(f"| {N} | {t:g} | {T:g} | {T / t:.3g} | {name} | {float(r['approach_rate_factor']):g} | "
                         f"{float(r['dstar']):.6f} | {float(r['err']):.1e} | [{float(r['lo']):.6f}, {float(r['hi']):.6f}] | "
                         f"{r['status']} | {r['runs']} | {r['walls']} | {ratio} | {diff} |")
    write_markdown(out / "bench_approach_rate.md", lines)
    plt = pyplot()

    keys = sorted(by)
    fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(keys) + 2), 3.5))
    names = sorted({n for vs in by.values() for n in vs}, key=lambda n: n != "default")
    w = 0.8 / len(names)
    for j, name in enumerate(names):
        ax.bar([i + (j - (len(names) - 1) / 2) * w for i in range(len(keys))],
               [float(by[k][name]["wall_s"]) if name in by[k] else 0 for k in keys], width=w, label=name)
    ax.set_xticks(range(len(keys)), [f"N={N}\n({t:g}, {T:g})" for N, t, T in keys], fontsize=8)
    ax.set_ylabel("wall time of one D* search [s]")
    ax.set_title("approach before contact: default against faster", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "bench_approach_rate.png", dpi=120)


if __name__ == "__main__":
    main()
