#!/usr/bin/env python
"""The timestep against the final brackets of a benchmark: both ends run again at dt / 2.

    python scripts/dt_check.py data/results/bench_regimes/bench_dstar.jsonl [...] [--regimes data/results/regimes.csv]
        --out data/results/dt_check

The D* search's own checks move the push, the rate and the imperfection (MODEL.md's limits);
the timestep is numerics and is not among them.  This script measures what it does where
the default was benchmarked: for each final bracket [lo thick, hi thin] in the given
bench_dstar.jsonl files (written by scripts/bench_dstar.py), it runs lo and hi again with
the search's final settings and dt_factor halved, and reports whether each end keeps its
outcome.  An end that keeps it means the D* at dt / 2 lies inside the same bracket.
Writes dt_check.csv and dt_check.md into --out (a case already there is not run again).
"""
from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _csvrows import append_rows, case_key, final_brackets, read_rows

FIELDS = ["N", "t", "T", "dstar", "lo", "hi", "dt_factor", "check_dt_factor", "push", "rate_factor", "imperfection",
          "lo_outcome", "hi_outcome", "held", "lo_eps_c", "hi_eps_c", "wall_s"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("jsonl", nargs="*", help="bench_dstar.jsonl files")
    ap.add_argument("--regimes", default=None, metavar="CSV",
                    help="also the rows of this regimes.csv that hold the default's final_protocol (scripts/regimes.py)"
                         " and are not in the jsonl files: their bracket at those settings")
    ap.add_argument("--out", default="results/dt_check")
    ap.add_argument("--factor", type=float, default=0.5, help="the check's dt_factor over the search's [0.5]")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args()

    from beadchain.model.scene import Protocol, Scene
    from beadchain.search.dstar import _run_one  # one run as a D* search runs it (shared approach)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "dt_check.csv"
    rows = read_rows(csv_path)
    done = {case_key(r) for r in rows}
    cases = final_brackets(args.jsonl, args.regimes)  # the last search of each case
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for (N, t, T), rec in sorted(cases.items(), key=lambda kv: (kv[0][0], kv[0][2] / kv[0][1])):
            if (N, t, T) in done:
                continue
            p = Protocol(**rec["protocol"])
            q = p.replace(dt_factor=p.dt_factor * args.factor)
            start = time.perf_counter()
            lo, hi = pool.map(_run_one, [Scene(t=t, T=T, N=N, D=rec[k], protocol=q).to_dict() for k in ("lo", "hi")])
            row = dict(N=N, t=t, T=T, dstar=rec["dstar"], lo=rec["lo"], hi=rec["hi"], dt_factor=p.dt_factor,
                       check_dt_factor=q.dt_factor, push=p.push, rate_factor=p.rate_factor, imperfection=p.imperfection,
                       lo_outcome=lo["outcome"], hi_outcome=hi["outcome"],
                       held=int(lo["outcome"] == "thick" and hi["outcome"] == "thin"),
                       lo_eps_c=lo["eps_contact"], hi_eps_c=hi["eps_contact"], wall_s=time.perf_counter() - start)
            print(f"N={N} ({t}, {T}) [{rec['lo']:.6f}, {rec['hi']:.6f}] at dt_factor {q.dt_factor:g}: "
                  f"{lo['outcome']} / {hi['outcome']} ({'held' if row['held'] else 'FLIPPED'})", flush=True)
            append_rows(csv_path, FIELDS, [row])
            rows.append(row)
    lines = [f"Final brackets of the benchmarked D* searches, both ends run again with dt_factor x {args.factor:g} "
             "(the search's final push, rate and imperfection kept). `held`: lo stays thick and hi thin, so the D* at "
             "the smaller timestep lies in the same bracket.", "",
             "| N | t | T | bracket | dt_factor search / check | push | rate_factor | lo | hi | held |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (int(r["N"]), float(r["T"]) / float(r["t"]))):
        lines.append(f"| {r['N']} | {float(r['t']):g} | {float(r['T']):g} | [{float(r['lo']):.6f}, {float(r['hi']):.6f}] | "
                     f"{float(r['dt_factor']):g} / {float(r['check_dt_factor']):g} | {float(r['push']):g} | "
                     f"{float(r['rate_factor']):g} | {r['lo_outcome']} | {r['hi_outcome']} | "
                     f"{'yes' if int(r['held']) else 'NO'} |")
    held = sum(int(r["held"]) for r in rows)
    lines += ["", f"{held} of {len(rows)} brackets held."]
    (out / "dt_check.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
