#!/usr/bin/env python
"""Re-run the bracket ends of a sweep's D* at another strain rate.

    python scripts/sweep_rate_check.py --sweep data/results/paper_sweep.csv --N 2 --rate-factor 0.02 \
        [--rate-factor 0.32] [--out data/results/sweep_rate_check]

For every finished (t, T, N) of the sweep, the two ends lo (thick) and hi (thin) of its
final bracket are run again with rate_factor changed (everything else at the sweep's
settings).  If both outcomes are the same, the D* of that pair is unchanged by the rate to
within its bracket; if not, the rate error there is larger than the bracket.  The error
study (scripts/error_vs_runtime.py) varies the rate at two pairs only: this checks every
pair of a sweep.  Rows are appended to OUT.jsonl as they finish (resumable); OUT.md is the
table of how many pairs kept their bracket, per N and rate.
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweep", default="data/results/paper_sweep.csv", help="CSV of the sweep (beadchain fit --out writes it)")
    ap.add_argument("--N", type=int, action="append", required=True)
    ap.add_argument("--rate-factor", type=float, action="append", required=True)
    ap.add_argument("--out", default="results/sweep_rate_check")
    args = ap.parse_args()
    import beadchain as bc

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    jsonl = out.with_suffix(".jsonl")
    done = set()
    if jsonl.exists():
        for line in jsonl.read_text().splitlines():
            try:
                r = json.loads(line)
                done.add((r["N"], r["rate_factor"], r["t"], r["T"]))
            except (ValueError, KeyError):
                continue
    rows = [r for r in csv.DictReader(open(args.sweep)) if r["status"] == "ok"]
    for N in args.N:
        for rf in args.rate_factor:
            for r in (r for r in rows if int(r["N"]) == N):
                t, T, lo, hi = (float(r[k]) for k in ("t", "T", "lo", "hi"))
                if (N, rf, t, T) in done:
                    continue
                start = time.perf_counter()
                outcomes = [bc.run(bc.Scene(t, T, N, D, protocol=bc.Protocol(rate_factor=rf))).outcome for D in (lo, hi)]
                rec = dict(N=N, rate_factor=rf, t=t, T=T, lo=lo, hi=hi, clean=r["clean"] in ("1", "True", "true"),
                           outcomes=outcomes, same=outcomes == ["thick", "thin"],
                           wall_s=round(time.perf_counter() - start, 2), version=bc.__version__)
                with open(jsonl, "a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                print(f"N={N} rate_factor={rf} t={t} T={T}: {outcomes} {'same' if rec['same'] else 'DIFFERENT'}", flush=True)
    report(jsonl, out.with_suffix(".md"))


def report(jsonl: Path, md: Path):
    recs = [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()]
    lines = ["# Sweep brackets re-run at other strain rates", "",
             "Each pair's final bracket ends (lo thick, hi thin, from the sweep's default rate) run again at",
             "rate_factor r.  'same' = both outcomes unchanged: D* moves by less than the bracket there.", "",
             "| N | rate_factor | pairs | same | different (t, T: outcomes at lo, hi) | wall s |", "|---|---|---|---|---|---|"]
    for N, rf in sorted({(r["N"], r["rate_factor"]) for r in recs}):
        sub = [r for r in recs if (r["N"], r["rate_factor"]) == (N, rf)]
        diff = [f"({r['t']:g}, {r['T']:g}: {r['outcomes'][0]}, {r['outcomes'][1]}{'' if r['clean'] else ', unclean'})"
                for r in sub if not r["same"]]
        lines.append(f"| {N} | {rf:g} | {len(sub)} | {len(sub) - len(diff)} | {'; '.join(diff) or '-'} | "
                     f"{sum(r['wall_s'] for r in sub):.0f} |")
    md.write_text("\n".join(lines) + "\n")
    print(md.read_text())


if __name__ == "__main__":
    main()
