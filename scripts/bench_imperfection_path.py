#!/usr/bin/env python
"""The imperfection check's approach path, rescaled from the search's own, against the run.

    python scripts/bench_imperfection_path.py data/results/bench_regimes/bench_dstar.jsonl [...] \
        --case 4,0.02,0.025 --case 62,0.015,0.09 [...] --out data/results/bench_imperfection_path

A D* search checks both ends of its bracket with the imperfection / 10.  That run's approach
path (before contact) used to be run from eps = 0 like any other; it is now the search's own
path with its antisymmetric part scaled by 1 / 10 (``beadchain.engine.approach.rescaled``).
For each case (the final bracket and settings of a bench_dstar.jsonl search), this script:

- runs the approach path at the search's imperfection a and at b = a / 10, and compares the
  rescaled path with the run at b, state by state: the largest difference in position and
  in velocity, beside the largest antisymmetric part of the run at b (what the check is
  about) and the largest difference between its symmetric part and the run at a's;
- runs both ends of the bracket at imperfection b in full (``decide_early`` off, so every
  run that snaps shows its snap strain), once from each path, and compares outcome, eps_c
  and eps_s;
- times both paths.

Writes bench_imperfection_path.csv and .md into --out (a case already there is not run again).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from _csvrows import append_rows, case_key, final_brackets, read_rows

FIELDS = ["N", "t", "T", "lo", "hi", "push", "rate_factor", "slow_from", "a", "b", "states",
          "max_dpos", "max_dvel", "max_antisym_pos", "max_antisym_vel", "max_sym_shift",
          "path_run_s", "path_rescaled_s",
          "lo_outcome_run", "lo_outcome_rescaled", "lo_eps_c_run", "lo_eps_c_rescaled", "lo_eps_s_run", "lo_eps_s_rescaled",
          "hi_outcome_run", "hi_outcome_rescaled", "hi_eps_c_run", "hi_eps_c_rescaled", "hi_eps_s_run", "hi_eps_s_rescaled",
          "same"]


def _fmt(v, spec=".3g"):
    try:
        return format(float(v), spec)
    except (TypeError, ValueError):
        return "-" if v in (None, "") else str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("jsonl", nargs="+", help="bench_dstar.jsonl files (the final bracket of each search)")
    ap.add_argument("--case", action="append", required=True, help="N,t,T (repeatable)")
    ap.add_argument("--out", default="results/bench_imperfection_path")
    args = ap.parse_args()

    os.environ["BEADCHAIN_NO_DISK_CACHE"] = "1"  # every path here is run or rescaled, never read from disk
    import numpy as np

    from beadchain.engine import approach
    from beadchain.engine.runner import LammpsRunner
    from beadchain.model.scene import Protocol, Scene

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "bench_imperfection_path.csv"
    rows = read_rows(csv_path)
    done = {case_key(r) for r in rows}
    recs = final_brackets(args.jsonl)  # the last search of each case
    for case in args.case:
        N, t, T = case.split(",")
        N, t, T = int(N), float(t), float(T)
        if (N, t, T) in done:
            continue
        rec = recs[(N, t, T)]
        p = Protocol(**rec["protocol"]).replace(decide_early=False)
        a = p.imperfection
        b = a / 10.0
        lo, hi = rec["lo"], rec["hi"]
        sa = Scene(t=t, T=T, N=N, D=hi, protocol=p)
        sb = sa.with_protocol(imperfection=b)
        reach = approach.EXTEND * hi
        path_a = approach.compute_approach(sa, reach)
        t1 = time.perf_counter()
        path_b = approach.compute_approach(sb, reach)
        t2 = time.perf_counter()
        resc = approach.rescaled(path_a, sb, a, b)
        t3 = time.perf_counter()
        K = min(len(path_b.eps), len(resc.eps))
        assert np.array_equal(path_b.eps[:K], resc.eps[:K])

        def anti(x):
            return approach.parts(x, N)[1]

        def sym(x):
            return approach.parts(x, N)[0]

        row = dict(N=N, t=t, T=T, lo=lo, hi=hi, push=p.push, rate_factor=p.rate_factor, slow_from=p.slow_from, a=a, b=b,
                   states=K, max_dpos=float(np.abs(path_b.rel[:K] - resc.rel[:K]).max()),
                   max_dvel=float(np.abs(path_b.vel[:K] - resc.vel[:K]).max()),
                   max_antisym_pos=float(np.abs(anti(path_b.rel[:K])).max()),
                   max_antisym_vel=float(np.abs(anti(path_b.vel[:K])).max()),
                   max_sym_shift=float(np.abs(sym(path_a.rel[:K]) - sym(path_b.rel[:K])).max()),
                   path_run_s=round(t2 - t1, 2), path_rescaled_s=round(t3 - t2, 3))
        same = True
        for end, D in (("lo", lo), ("hi", hi)):
            scene = sb.replace(D=D)
            res = {}
            for which, path in (("run", path_b), ("rescaled", resc)):
                approach._memo.clear()
                approach._memo[approach.key(scene)] = path
                r = LammpsRunner(reuse_approach=True).run(scene)
                res[which] = r
                row.update({f"{end}_outcome_{which}": r.outcome, f"{end}_eps_c_{which}": r.eps_contact,
                            f"{end}_eps_s_{which}": r.eps_snap})
            same = same and res["run"].outcome == res["rescaled"].outcome
        approach._memo.clear()
        row["same"] = int(same)
        print(json.dumps(row), flush=True)
        append_rows(csv_path, FIELDS, [row])
        rows.append({k: row.get(k) for k in FIELDS})
    write_report(rows, out / "bench_imperfection_path.md")


def write_report(rows, md_path: Path):
    lines = ["# The imperfection check's approach path: rescaled against run", "",
             "Per case, the final bracket [lo thick, hi thin] and settings of a default search. The approach path "
             "at imperfection b = a / 10, run from eps = 0, against the search's path at a with its "
             "antisymmetric part times b / a. `dpos`, `dvel`: largest difference over all saved states "
             "(positions relative to each beam's centre line, velocities); `antisym`: the largest "
             "antisymmetric part of the run at b (the check's seed); `sym shift`: the largest difference "
             "between the symmetric parts of the runs at a and at b (what the rescaling keeps of a; second "
             "order in the imperfection). Then both ends run in full at imperfection b from each path.", "",
             "| N | t | T | lo | hi | states | dpos | antisym pos | dvel | antisym vel | sym shift | path run s "
             "| lo: outcome, eps_c, eps_s (run / rescaled) | hi: outcome, eps_c, eps_s (run / rescaled) | same |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (int(r["N"]), float(r["T"]) / float(r["t"]))):
        ends = []
        for end in ("lo", "hi"):
            ends.append(f"{r[f'{end}_outcome_run']} / {r[f'{end}_outcome_rescaled']}, "
                        f"{_fmt(r[f'{end}_eps_c_run'], '.9g')} / {_fmt(r[f'{end}_eps_c_rescaled'], '.9g')}, "
                        f"{_fmt(r[f'{end}_eps_s_run'], '.9g')} / {_fmt(r[f'{end}_eps_s_rescaled'], '.9g')}")
        lines.append(f"| {r['N']} | {r['t']} | {r['T']} | {_fmt(r['lo'], '.7g')} | {_fmt(r['hi'], '.7g')} | {r['states']} "
                     f"| {_fmt(r['max_dpos'])} | {_fmt(r['max_antisym_pos'])} | {_fmt(r['max_dvel'])} "
                     f"| {_fmt(r['max_antisym_vel'])} | {_fmt(r['max_sym_shift'])} | {_fmt(r['path_run_s'], '.1f')} "
                     f"| {ends[0]} | {ends[1]} | {'yes' if str(r['same']) == '1' else 'NO'} |")
    md_path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
