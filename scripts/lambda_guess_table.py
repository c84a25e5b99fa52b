#!/usr/bin/env python
"""The first-guess table of D* searches: this model's lambda = D*/(t+T) by T/t, for each N measured.

A D* search starts near lambda (t + T) and brackets outward from there, so the guess changes
how many runs a search needs, never its result.  lambda varies with T/t (N = 4: 1.18 at
T/t = 1.25 to 1.36 at 10; N = 62: 1.44 to 1.55, with a step between T/t = 1.5 and 2) and
hardly with t + T, so the table holds lambda against T/t:

- data/results/regimes.csv: each pair's converged reference, else its default D*;
- data/results/paper_sweep.csv: every D* with status ok (this fills N = 62 at T/t 2 to 8).

Pairs at the same T/t are averaged.  Writes the "by_ratio" entry of beadchain/data/lambda_measured.json
(the rest of that file is kept):

    python scripts/lambda_guess_table.py [--regimes data/results/regimes.csv] [--sweep data/results/paper_sweep.csv]
"""
from __future__ import annotations

import argparse
import csv
import json
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def table(regimes: Path, sweep: Path) -> dict:
    lams = defaultdict(list)  # (N, T/t rounded) -> lambdas
    for r in csv.DictReader(regimes.open()):
        ref = r.get("ref_dstar") or ""
        if ref and r.get("ref_status") == "converged":
            d = float(ref)
        elif r.get("status") == "converged":
            d = float(r["dstar"])
        else:
            continue
        t, T = float(r["t"]), float(r["T"])
        lams[(int(r["N"]), round(T / t, 4))].append(d / (t + T))
    if sweep.exists():
        for r in csv.DictReader(sweep.open()):
            if r.get("status") != "ok" or not r.get("dstar"):
                continue
            t, T = float(r["t"]), float(r["T"])
            lams[(int(r["N"]), round(T / t, 4))].append(float(r["dstar"]) / (t + T))
    out = defaultdict(list)
    for (N, ratio), v in sorted(lams.items()):
        out[str(N)].append([ratio, round(sum(v) / len(v), 5)])
    return dict(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--regimes", type=Path, default=ROOT / "data" / "results" / "regimes.csv")
    ap.add_argument("--sweep", type=Path, default=ROOT / "data" / "results" / "paper_sweep.csv")
    ap.add_argument("--out", type=Path, default=ROOT / "beadchain" / "data" / "lambda_measured.json")
    args = ap.parse_args()
    doc = json.loads(args.out.read_text()) if args.out.exists() else {}
    doc["by_ratio"] = table(args.regimes, args.sweep)
    doc["by_ratio_note"] = ("lambda = D*/(t+T) against T/t for each N: [T/t, lambda] rows, from "
                            "data/results/regimes.csv (references, else defaults) and data/results/paper_sweep.csv "
                            "(scripts/lambda_guess_table.py). A search interpolates it in log(T/t) for its first "
                            "guess; the spread of the first runs comes from the neighbouring rows.")
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    for N, rows in doc["by_ratio"].items():
        print(f"N = {N}: " + ", ".join(f"{r:g}: {lam:.4f}" for r, lam in rows))


if __name__ == "__main__":
    main()
