#!/usr/bin/env python
"""The quasi-static default beside the dynamic converged references, at every regime pair.

For each row of data/results/regimes.csv (N = 2, 4, 62; T/t 1.2-10; t + T 0.03-0.15) this runs
``find_dstar`` with the default protocol (the continuation) on a fresh cache, 2 workers, tol 1e-4,
and writes the D*, err, status, runs and wall time beside the row's dynamic converged reference
(``ref_dstar`` +- ``ref_err``), with the difference and whether it lies within the two errs combined.

    python benchmarks/continuation/regimes_qs.py --out benchmarks/continuation/regimes_qs.csv [--N 62]
"""
import argparse
import csv
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "regimes_qs.csv"))
    ap.add_argument("--N", type=int, action="append", help="only these N (repeatable)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--limit", type=int, default=None, help="only the first LIMIT pairs (a smoke test)")
    args = ap.parse_args()
    rows = list(csv.DictReader(open(ROOT / "data" / "results" / "regimes.csv")))
    if args.N:
        rows = [r for r in rows if int(r["N"]) in args.N]
    rows = rows[:args.limit]
    done = set()
    out = Path(args.out)
    if out.exists():
        done = {(r["N"], r["t"], r["T"]) for r in csv.DictReader(open(out))}
    fields = ["N", "t", "T", "ratio", "qs_dstar", "qs_err", "qs_status", "qs_lo", "qs_hi", "qs_runs", "qs_wall_s",
              "ref_dstar", "ref_err", "diff", "within_errs", "qs_err_below_tol", "cores"]
    new = not out.exists()
    with open(out, "a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        if new:
            w.writeheader()
        for r in rows:
            if (r["N"], r["t"], r["T"]) in done:
                continue
            import beadchain as bc

            with tempfile.TemporaryDirectory(prefix="bc-qs-") as cache:  # a fresh cache, removed after
                os.environ["BEADCHAIN_CACHE"] = cache
                t0 = time.perf_counter()
                try:
                    res = bc.find_dstar(bc.Pair(float(r["t"]), float(r["T"]), int(r["N"])), tol=args.tol,
                                        workers=args.workers)
                    qs = dict(qs_dstar=res.dstar, qs_err=res.err, qs_status=res.status, qs_lo=res.lo, qs_hi=res.hi,
                              qs_runs=len(res.runs))
                except bc.BeadchainError as exc:
                    qs = dict(qs_dstar="", qs_err="", qs_status=f"error: {exc}"[:200], qs_lo="", qs_hi="", qs_runs="")
                wall = time.perf_counter() - t0
            ref, ref_err = float(r["ref_dstar"]), float(r["ref_err"])
            diff = (qs["qs_dstar"] - ref) if qs["qs_dstar"] != "" else ""
            within = (abs(diff) <= qs["qs_err"] + ref_err) if diff != "" else ""
            w.writerow(dict(N=r["N"], t=r["t"], T=r["T"], ratio=r["ratio"], qs_wall_s=round(wall, 1), ref_dstar=ref,
                            ref_err=ref_err, diff=diff, within_errs=within,
                            qs_err_below_tol=(qs["qs_err"] < args.tol) if qs["qs_err"] != "" else "",
                            cores=os.cpu_count(), **qs))
            fh.flush()
            print(r["N"], r["t"], r["T"], qs.get("qs_dstar"), qs.get("qs_err"), qs.get("qs_status"), "ref", ref,
                  "diff", diff, "within", within, f"{wall:.1f}s", flush=True, file=sys.stderr)


if __name__ == "__main__":
    main()
