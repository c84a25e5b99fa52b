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
import os
from pathlib import Path

from _side_by_side import report as side_by_side_report
from _side_by_side import side_by_side

FIELDS = ["N", "t", "T", "ratio", "variant", "approach_rate_factor", "dstar", "err", "lo", "hi", "status", "runs",
          "levels", "wall_s", "walls", "ref_dstar", "diff_ref", "cores"]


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
    side_by_side(csv_path, out / "bench_approach_rate.jsonl", variants, pairs, args.N or [62], args.repeat,
                 args.workers, args.tol, Path(args.regimes), fields=FIELDS,
                 extra=lambda name, p: dict(approach_rate_factor=p.approach_rate_factor or p.rate_factor))
    report(csv_path, out, args)


def report(csv_path: Path, out: Path, args):
    side_by_side_report(
        csv_path, out / "bench_approach_rate",
        f"Each pair's default D* search and the same search with the approach before contact faster, "
        f"alternating, fresh caches, tol {args.tol:g}, {args.workers} workers, {os.cpu_count()} cores. "
        "`ref`: the converged reference of regimes.csv.",
        base="default", title="approach before contact: default against faster",
        columns=[("approach rate_factor", lambda r: f"{float(r['approach_rate_factor']):g}")])


if __name__ == "__main__":
    main()
