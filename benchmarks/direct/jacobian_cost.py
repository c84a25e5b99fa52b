#!/usr/bin/env python
"""The direct solve of two revisions side by side, from the same committed brackets: the D_c each
finds and its wall time (the bracket's runs, the Gauss-Newton steps and the confirmation runs).

    python benchmarks/direct/jacobian_cost.py --before 5d907f8 [--case N,t,T[,lo,hi] ...] [--repeat 1]

A case N,t,T takes its bracket from data/results/paper_sweep_qs/paper_sweep.csv, N,t,T,lo,hi a given
one (default quasi-static settings).  The earlier revision is checked out into a temporary git
worktree; each solve runs in a process of its own, the two versions alternating so that both see
the same machine.  Writes jacobian_cost.md.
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
SWEEP = ROOT / "data" / "results" / "paper_sweep_qs" / "paper_sweep.csv"
CASES = ["2,0.02,0.04", "2,0.06,0.08", "4,0.02,0.04", "4,0.025,0.03", "16,0.02,0.06,0.1182210,0.1183601",
         "62,0.02,0.03", "62,0.02,0.1", "128,0.02,0.06,0.1222358,0.1224036"]  # (N = 16, 128: D* -+ err of the sweep)

ONE = r"""
import json, sys, time
sys.path.insert(0, sys.argv[3])  # (brackets.py of this folder; beadchain from the revision's tree)
import beadchain as bc
from beadchain.search.direct import find_dstar_direct
from brackets import from_sweep, given
case, sweep = sys.argv[1].split(","), sys.argv[2]
N, t, T = int(case[0]), float(case[1]), float(case[2])
res = given(N, t, T, float(case[3]), float(case[4])) if len(case) == 5 else from_sweep(sweep)[(N, t, T)]
t0 = time.perf_counter()
d = find_dstar_direct(bc.Pair(t, T, N), res)
print(json.dumps(dict(status=d.status, dstar=d.dstar, wall_s=time.perf_counter() - t0,
                      iterations=[a.get("iterations") for a in d.attempts])))
"""


def solve(tree: Path, case: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", BEADCHAIN_NO_DISK_CACHE="1")
    out = subprocess.run([sys.executable, "-c", ONE, case, str(SWEEP), str(HERE)], env=env, capture_output=True, text=True,
                         check=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="a git revision of this repository")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--case", action="append", default=None, help="N,t,T or N,t,T,lo,hi (repeatable)")
    ap.add_argument("--out", default=str(HERE / "jacobian_cost.md"))
    args = ap.parse_args()
    git = lambda *a: subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()  # noqa: E731
    rev, now = git("rev-parse", "--short", args.before), git("rev-parse", "--short", "HEAD")
    lines = [f"The direct solve from the same brackets, `{rev}` against the working tree at `{now}`, alternating, "
             f"one process each, {os.cpu_count()} cores, median of {args.repeat}. Wall time: the bracket's two runs, "
             "the Gauss-Newton steps of every start tried and the confirmation runs.", "",
             "| N | t | T | status before | status now | D_c before | D_c now | GN steps before | GN steps now | "
             "wall before s | wall now s | now / before |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory(prefix="bc-before-") as tmp:
        old = Path(tmp) / "tree"
        git("worktree", "add", "--detach", str(old), rev)
        try:
            for case in args.case or CASES:
                runs = {"before": [], "now": []}
                for _ in range(args.repeat):
                    for name, tree in (("before", old), ("now", ROOT)):
                        runs[name].append(solve(tree, case))
                        print(case, name, json.dumps(runs[name][-1]), flush=True)
                b, n = runs["before"][-1], runs["now"][-1]
                wb = statistics.median(r["wall_s"] for r in runs["before"])
                wn = statistics.median(r["wall_s"] for r in runs["now"])
                fmt = lambda x: "" if x is None else f"{x:.10f}"  # noqa: E731
                N, t, T = case.split(",")[:3]
                lines.append(f"| {N} | {t} | {T} | {b['status']} | {n['status']} | {fmt(b['dstar'])} | {fmt(n['dstar'])} | "
                             f"{b['iterations']} | {n['iterations']} | {wb:.1f} | {wn:.1f} | {wn / wb:.2f} |")
        finally:
            git("worktree", "remove", "--force", str(old))
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
