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
from pathlib import Path

from _side_by_side import add_options, run_and_report

FIELDS = ["N", "t", "T", "ratio", "variant", "approach_rate_factor", "dstar", "err", "lo", "hi", "status", "runs",
          "levels", "wall_s", "walls", "ref_dstar", "diff_ref", "cores"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/bench_approach_rate")
    ap.add_argument("--factor", type=float, default=4.0, help="the approach's rate over the rate after contact")
    add_options(ap)
    args = ap.parse_args()

    import beadchain as bc

    p0 = bc.Protocol()
    variants = [("default", p0), (f"approach x {args.factor:g}", p0.replace(approach_rate_factor=args.factor * p0.rate_factor))]
    run_and_report(args, Path(args.out) / "bench_approach_rate", variants,
                   "Each pair's default D* search and the same search with the approach before contact faster",
                   base="default", title="approach before contact: default against faster", fields=FIELDS,
                   extra=lambda name, p: dict(approach_rate_factor=p.approach_rate_factor or p.rate_factor),
                   columns=[("approach rate_factor", lambda r: f"{float(r['approach_rate_factor']):g}")])


if __name__ == "__main__":
    main()
