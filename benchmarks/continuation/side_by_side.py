#!/usr/bin/env python
"""Two versions of the engine, side by side: verified D* searches alternating between a git
revision and the working tree, fresh caches, 2 workers.

    python benchmarks/continuation/side_by_side.py --before 15242fd [--repeat 3] [--case 62,0.02,0.03 ...]

The earlier revision is checked out into a temporary git worktree and imported from there (its
own templates included); each search runs as `python -m beadchain dstar --no-cache --json` in a
process of its own, the two versions alternating so that both see the same machine.  Writes
side_by_side.md: per case the D* and err of each, the median wall time of each and their ratio.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CASES = ["2,0.026,0.072", "4,0.026,0.072", "62,0.02,0.03"]


def search(tree: Path, N: int, t: float, T: float, workers: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-m", "beadchain", "dstar", "--t", str(t), "--T", str(T), "--N", str(N),
                          "--workers", str(workers), "--no-cache", "--json"], env=env, capture_output=True, text=True,
                         check=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="a git revision of this repository")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--case", action="append", default=None, help="N,t,T (repeatable)")
    ap.add_argument("--out", default=str(HERE / "side_by_side.md"))
    args = ap.parse_args()
    rev = subprocess.run(["git", "rev-parse", "--short", args.before], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.strip()
    now = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="bc-before-") as tmp:
        old = Path(tmp) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(old), rev], cwd=ROOT, check=True, capture_output=True)
        try:
            lines = [f"Verified D* searches, default protocol, tol 1e-4, {args.workers} workers, fresh caches, "
                     f"{os.cpu_count()} cores; `{rev}` against the working tree at `{now}`, alternating, "
                     f"median of {args.repeat}.", "",
                     "| N | t | T | D* before (err) | D* now (err) | wall before s | wall now s | before / now |",
                     "|---|---|---|---|---|---|---|---|"]
            for case in args.case or CASES:
                N, t, T = case.split(",")
                walls = {"before": [], "now": []}
                res = {}
                for _ in range(args.repeat):
                    for name, tree in (("before", old), ("now", ROOT)):
                        r = search(tree, int(N), float(t), float(T), args.workers)
                        walls[name].append(r["wall_s"])
                        res[name] = r
                        print(f"N={N} ({t}, {T}) {name}: D*={r['dstar']:.7f} +- {r['err']:.1e} wall={r['wall_s']:.1f} s",
                              flush=True)
                b, n = statistics.median(walls["before"]), statistics.median(walls["now"])
                lines.append(f"| {N} | {t} | {T} | {res['before']['dstar']:.7f} ({res['before']['err']:.1e}) | "
                             f"{res['now']['dstar']:.7f} ({res['now']['err']:.1e}) | {b:.1f} | {n:.1f} | {b / n:.2f} |")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT, capture_output=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
