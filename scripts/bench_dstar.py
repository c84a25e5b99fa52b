#!/usr/bin/env python
"""Benchmark of `beadchain dstar`: D*, error, runs and wall time for N = 2, 4, 62.

    python scripts/bench_dstar.py [--out results/bench] [--workers 2] [--tol 1e-4] [--pair t,T ...] [--compare-early]

Writes bench_dstar.csv, bench_dstar.md and bench_dstar.png into --out, and prints the
table.  Every search runs with the default protocol (verified, as always) and fresh
caches, --repeat times, one after the other in one process, and the median wall time is
reported, with the machine's core count.
"""
from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path

GOALS = {2: 2.0, 4: 5.0, 62: 20.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/bench")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--pair", action="append", default=None, help="t,T (repeatable) [default: 0.026,0.072]")
    ap.add_argument("--N", type=int, action="append", default=None)
    ap.add_argument("--protocol", default="dynamic", choices=("dynamic", "quasistatic"))
    ap.add_argument("--repeat", type=int, default=3, help="searches per N (fresh caches each); the median wall time is reported")
    ap.add_argument("--compare-early", action="store_true",
                    help="also run every search with --full-runs (no early decision), alternating with the default, "
                         "and report both medians and their ratio, measured side by side")
    args = ap.parse_args()
    Ns = args.N or [2, 4, 62]

    import beadchain as bc
    from beadchain.search.dstar import Pair, find_dstar

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import statistics
    import tempfile

    from beadchain.engine import approach

    pairs = [tuple(float(v) for v in p.split(",")) for p in (args.pair or ["0.026,0.072"])]
    modes = [("early", True), ("full", False)] if args.compare_early else [("early", True)]
    rows = []
    for N in Ns:
        for t, T in pairs:
            walls = {m: [] for m, _ in modes}
            last = {}
            for _ in range(args.repeat):
                for mode, early in modes:  # alternating: both see the same machine load
                    with tempfile.TemporaryDirectory() as cache:  # nothing reused between repeats
                        os.environ["BEADCHAIN_CACHE"] = cache
                        approach._memo.clear()
                        res = find_dstar(Pair(t, T, N), tol=args.tol, workers=args.workers,
                                         protocol=bc.Protocol(protocol=args.protocol), cache=None, decide_early=early)
                    walls[mode].append(res.wall_s)
                    last[mode] = res
                    print(f"N={N} ({t}, {T}) {mode}: D*={res.dstar:.6f} +- {res.err:.1e} {res.status} "
                          f"runs={len(res.runs)} wall={res.wall_s:.1f} s", flush=True)
            for mode, _ in modes:
                res = last[mode]
                w = walls[mode]
                rows.append(dict(N=N, t=t, T=T, mode=mode, dstar=res.dstar, err=res.err, status=res.status, **{'lambda': res.lam},
                                 runs=len(res.runs), rounds=res.rounds, wall_s=statistics.median(w),
                                 wall_min=min(w), wall_max=max(w), goal_s=GOALS.get(N), cores=os.cpu_count(),
                                 full_over_early=(statistics.median(walls["full"]) / statistics.median(walls["early"])
                                                  if "full" in walls else None)))
    with open(out / "bench_dstar.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [f"tol = {args.tol}, protocol = {args.protocol}, workers = {args.workers}, {os.cpu_count()} cores, "
             f"median of {args.repeat} fresh searches", "",
             "| N | t | T | mode | D* | err (measured) | status | runs | median wall s (min-max) | full / early | goal s |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = f"{r['full_over_early']:.2f}" if r["full_over_early"] else "-"
        lines.append(f"| {r['N']} | {r['t']} | {r['T']} | {r['mode']} | {r['dstar']:.6f} | {r['err']:.1e} | {r['status']} | "
                     f"{r['runs']} | {r['wall_s']:.1f} ({r['wall_min']:.1f}-{r['wall_max']:.1f}) | {ratio} | {r['goal_s']} |")
    (out / "bench_dstar.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(5, 0.35 * len(rows) + 2), 4))
    rows = [r for r in rows if r["mode"] == "early"] if not args.compare_early else rows
    x = range(len(rows))
    ax.bar([i - 0.2 for i in x], [r["wall_s"] for r in rows], width=0.4, label="measured (median)")
    ax.bar([i + 0.2 for i in x], [r["goal_s"] or 0 for r in rows], width=0.4, label="goal", alpha=0.5)
    ax.set_xticks(list(x), [f"N={r['N']} {r['mode']}\n({r['t']}, {r['T']})" for r in rows], fontsize=6, rotation=90)
    ax.set_yscale("log")
    ax.set_ylabel("wall time of one D* search [s]")
    ax.set_title(f"beadchain dstar, {args.protocol}, {args.workers} workers")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "bench_dstar.png", dpi=120)


if __name__ == "__main__":
    main()
