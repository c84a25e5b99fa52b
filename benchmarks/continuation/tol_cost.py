#!/usr/bin/env python
"""What a 100x tighter tolerance costs: verified D* searches at tol 1e-4 and 1e-6, side by side.

    python benchmarks/continuation/tol_cost.py [--pair 2,0.026,0.072 ...] [--repeat 3] [--workers 2]

For each (N, t, T) the two searches alternate, each on a fresh cache, --repeat times; the medians
and their ratio are written to tol_cost.md (goal: tol 1e-6 at most 2x tol 1e-4).
"""
import argparse
import os
import statistics
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def search(N, t, T, tol, workers):
    import beadchain as bc
    from beadchain.engine import continuation

    continuation.forget_paths()
    with tempfile.TemporaryDirectory(prefix="bc-tol-") as cache:  # a fresh cache, removed after
        os.environ["BEADCHAIN_CACHE"] = cache
        return bc.find_dstar(bc.Pair(t, T, N), tol=tol, workers=workers)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pair", action="append", default=None, help="N,t,T (repeatable)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(HERE / "tol_cost.md"))
    args = ap.parse_args()
    pairs = [tuple(float(v) for v in p.split(",")) for p in (args.pair or ["2,0.026,0.072", "4,0.026,0.072", "62,0.02,0.03"])]
    lines = [f"Verified D* searches (default protocol), fresh caches, {args.workers} workers, {os.cpu_count()} cores; "
             f"tol 1e-4 and 1e-6 alternating, median of {args.repeat}.", "",
             "| N | t | T | D* at 1e-4 (err) | D* at 1e-6 (err) | runs | wall 1e-4 s | wall 1e-6 s | ratio |",
             "|---|---|---|---|---|---|---|---|---|"]
    for N, t, T in pairs:
        N = int(N)
        walls = {1e-4: [], 1e-6: []}
        last = {}
        for _ in range(args.repeat):
            for tol in (1e-4, 1e-6):
                res = search(N, t, T, tol, args.workers)
                walls[tol].append(res.wall_s)
                last[tol] = res
                print(N, t, T, tol, res.dstar, res.err, res.status, len(res.runs), round(res.wall_s, 1), flush=True)
        a, b = statistics.median(walls[1e-4]), statistics.median(walls[1e-6])
        lines.append(f"| {N} | {t:g} | {T:g} | {last[1e-4].dstar:.7f} ({last[1e-4].err:.1e}) | {last[1e-6].dstar:.7f} "
                     f"({last[1e-6].err:.1e}) | {len(last[1e-4].runs)}, {len(last[1e-6].runs)} | {a:.1f} | {b:.1f} | {b / a:.2f} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
