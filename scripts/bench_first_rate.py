#!/usr/bin/env python
"""The first rate by regime, measured side by side with a search that starts at rate_factor 0.08.

    python scripts/bench_first_rate.py --out data/results/bench_first_rate --N 2
        [--pair 0.03,0.12 ...] [--repeat 3] [--workers 2]
    python scripts/bench_first_rate.py --start 0.16 --N 2 --pair 0.03,0.05 ... --out .../bands

``beadchain dstar`` without a rate starts from ``first_settings`` (beadchain/search/start.py):
a faster rate in the bands of T/t where it was measured to hold, Protocol's default elsewhere.
This runs each pair's search from there (``find_dstar(protocol=None)``) and the same search from
``Protocol()`` (0.08 throughout), alternating, with fresh caches; both verify themselves (the
faster start's rate check runs at a quarter of its rate).  Default pairs: the regime
benchmark's pairs inside the N's band.  ``--start R`` measures a candidate band instead: the
search from ``Protocol(rate_factor=R)`` against the one from 0.08, at the pairs given (this is
how the bands of start.py were found, and where they end).

Writes bench_first_rate.csv, .md (D*, err, bracket, runs and wall times of each, their ratio,
the converged reference of data/results/regimes.csv) and .png into --out; each search's record
(levels, checks, runs) goes to bench_first_rate.jsonl.  Rows are appended as they finish.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from _csvrows import regime_pairs
from _side_by_side import add_options, run_and_report

BY_REGIME = "first rate by regime"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/bench_first_rate")
    ap.add_argument("--start", type=float, default=None, metavar="R",
                    help="compare a start at rate_factor R (a candidate band) instead of the first settings by regime")
    add_options(ap)
    args = ap.parse_args()

    import beadchain as bc
    from beadchain.search.start import start_rate_factor

    base = bc.Protocol()
    Ns = args.N or [62]
    if args.start is not None and args.pair is None:
        ap.error("--start needs --pair")
    if args.pair is None:  # the regime pairs inside the band, for one N at a time
        if len(Ns) != 1:
            ap.error("give one --N, or --pair for several")
        pairs = sorted({(t, T) for (N, t, T) in regime_pairs(Path(args.regimes), Ns)
                        if start_rate_factor(t, T, N) != base.rate_factor})
        args.pair = [f"{t},{T}" for t, T in pairs]
    if args.start is None:
        variants = [(BY_REGIME, None), ("0.08 throughout", base)]
        what = "Each pair's D* search from the first settings by regime (`beadchain dstar` without a rate)"
    else:
        variants = [(f"start {args.start:g}", base.replace(rate_factor=args.start)), ("0.08 throughout", base)]
        what = f"Each pair's D* search from rate_factor {args.start:g} (a candidate band of start.py)"

    def first_rate(r):
        if r["variant"] == BY_REGIME:
            return f"{start_rate_factor(float(r['t']), float(r['T']), int(r['N'])):g}"
        return r["variant"].split()[-1] if r["variant"].startswith("start ") else f"{base.rate_factor:g}"

    run_and_report(args, Path(args.out) / "bench_first_rate", variants,
                   what + " and the same search from rate_factor 0.08",
                   base="0.08 throughout", title="first rate: by regime against 0.08",
                   columns=[("first rate_factor", first_rate)])


if __name__ == "__main__":
    main()
