#!/usr/bin/env python
"""The paper's central sweep: D* for (t, T) pairs and N = 2, 4, 62, and lambda_N fits.

    python scripts/reproduce_paper.py [--out results/paper] [--workers 2] [--tol 1e-4]

16 pairs per N with t in {0.015, 0.02, 0.03, 0.04}, T in {0.04, 0.06, 0.08, 0.1}
(t < T, t + T < 0.15), run as one `beadchain sweep` (SQLite database in --out; rerun to
resume), then `beadchain fit` over t + T < 0.15: the table beside the paper's values
(lambda.md, lambda.json), the figures (dstar_vs_sum.png/pdf, dstar_plane.png/pdf) and the
total wall time.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

T_VALUES = (0.04, 0.06, 0.08, 0.1)
t_VALUES = (0.015, 0.02, 0.03, 0.04)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/paper")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--N", type=int, action="append", default=None)
    ap.add_argument("--max-sum", type=float, default=0.15)
    args = ap.parse_args()

    import beadchain as bc
    from beadchain.analysis.plots import lambda_figures
    from beadchain.study.sweep import fit_db, make_tasks, paper_reference, read_rows, run_sweep

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = [(t, T) for t in t_VALUES for T in T_VALUES if t < T and t + T < args.max_sum]
    Ns = args.N or [2, 4, 62]
    start = time.perf_counter()
    tasks = make_tasks(pairs, Ns, args.tol, bc.Protocol(), 1e4, str(out / "runs.jsonl"))
    summary = run_sweep(tasks, out / "results.sqlite", workers=args.workers)
    wall = time.perf_counter() - start
    fits = fit_db(out / "results.sqlite", args.max_sum)
    paper = paper_reference()
    rows = [r for r in read_rows(out / "results.sqlite") if r["status"] == "ok"]
    failed = [r for r in read_rows(out / "results.sqlite") if r["status"] != "ok"]
    figs = lambda_figures(rows, fits, paper, out, args.max_sum)
    task_wall = sum(r["wall_s"] or 0.0 for r in read_rows(out / "results.sqlite"))
    lines = ["# lambda_N: this model beside the paper", "",
             f"{len(pairs)} pairs per N, t in {t_VALUES}, T in {T_VALUES}, t + T < {args.max_sum}; tol {args.tol}; "
             f"default protocol; {args.workers} workers.", "",
             "| N | pairs fitted | lambda (this model) | std. error | scatter of D*/(t+T) | paper (bead chains) |",
             "|---|---|---|---|---|---|"]
    for N, f in fits.items():
        ref = paper["bead_chain"].get(str(N))
        lines.append(f"| {N} | {f['n']} | {f['lambda']:.4f} | {f['se']:.4f} | {f['scatter']:.4f} | "
                     + (f"{ref['lambda']} +- {ref['err']} |" if ref else "- |"))
    lines += ["", f"paper: FEM {paper['fem']['lambda']} +- {paper['fem']['err']}, experiment "
              f"{paper['experiment']['lambda']} +- {paper['experiment']['err']}",
              f"tasks without a clean D*: {len(failed)}" + "".join(f"\n- t={r['t']}, T={r['T']}, N={r['N']}: {r['message']}" for r in failed),
              f"sweep wall time this invocation: {wall:.0f} s ({summary}); sum of task wall times: {task_wall:.0f} s"]
    (out / "lambda.md").write_text("\n".join(lines) + "\n")
    (out / "lambda.json").write_text(json.dumps(dict(fits={str(k): v for k, v in fits.items()}, paper=paper,
                                                     wall_s=wall, task_wall_s=task_wall), indent=1))
    print("\n".join(lines))
    print("figures:", ", ".join(str(p) for p in figs.values()))


if __name__ == "__main__":
    main()
