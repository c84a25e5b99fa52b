#!/usr/bin/env python
"""The same D* search with two installs of beadchain, side by side: a code change's effect on
cost (and that it leaves D* alone), measured alternating in one invocation.

    python scripts/bench_versions.py --a PYTHON_A --b PYTHON_B --t 0.02 --T 0.1 --N 2 \\
        [--workers 2] [--repeats 3] [--out data/results/bench_versions]

Each repeat runs A then B (B then A on odd repeats), each with a fresh cache folder; writes a
CSV of every search and a Markdown table of the medians and their ratio.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path


def one(python: str, args, cache: Path) -> dict:
    cmd = [python, "-m", "beadchain.cli", "dstar", "--t", str(args.t), "--T", str(args.T), "--N", str(args.N),
           "--tol", str(args.tol), "--workers", str(args.workers), "--cache", str(cache / "runs.jsonl"), "--json"]
    env = dict(os.environ, BEADCHAIN_CACHE=str(cache), OMP_NUM_THREADS="1")
    start = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if out.returncode != 0:
        raise SystemExit(f"{python}: {out.stderr[-2000:]}")
    res = json.loads(out.stdout)
    return dict(wall_s=wall, dstar=res["dstar"], lo=res["lo"], hi=res["hi"], err=res["err"], runs=len(res["runs"]),
                status=res["status"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", required=True, help="Python of install A (the reference)")
    ap.add_argument("--b", required=True, help="Python of install B (the change)")
    ap.add_argument("--label-a", default="A")
    ap.add_argument("--label-b", default="B")
    ap.add_argument("--t", type=float, required=True)
    ap.add_argument("--T", type=float, required=True)
    ap.add_argument("--N", type=int, required=True)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="results/bench_versions")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k in range(args.repeats):
        order = [("a", args.a, args.label_a), ("b", args.b, args.label_b)]
        for which, python, label in (order if k % 2 == 0 else order[::-1]):
            with tempfile.TemporaryDirectory(prefix="bench-") as tmp:
                r = one(python, args, Path(tmp))
            rows.append(dict(repeat=k, which=which, label=label, N=args.N, t=args.t, T=args.T, **r))
            print(f"repeat {k} {label}: {r['wall_s']:.1f} s, D* = {r['dstar']:.6f} +- {r['err']:.2g}, {r['runs']} runs",
                  flush=True)
    stem = f"N{args.N}_t{args.t:g}_T{args.T:g}"
    with open(out / f"{stem}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    med = {w: statistics.median(r["wall_s"] for r in rows if r["which"] == w) for w in ("a", "b")}
    same = len({(r["lo"], r["hi"]) for r in rows}) == 1
    lines = [f"# {args.label_a} against {args.label_b}: N = {args.N}, (t, T) = ({args.t:g}, {args.T:g}), tol {args.tol:g}, "
             f"{args.workers} workers, fresh caches, {args.repeats} repeats alternating", "",
             "| install | median wall s | D* | err | runs |", "|---|---|---|---|---|"]
    for w, label in (("a", args.label_a), ("b", args.label_b)):
        r = next(r for r in rows if r["which"] == w)
        lines.append(f"| {label} | {med[w]:.1f} | {r['dstar']:.6f} | {r['err']:.2g} | {r['runs']} |")
    lines += ["", f"ratio {args.label_a} / {args.label_b}: {med['a'] / med['b']:.2f}; "
              f"every search gave the same bracket: {'yes' if same else 'NO'}"]
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
