#!/usr/bin/env python
"""The continuation's largest strain step, two values side by side: one quasi-static run each at
D* -+ delta of every regime pair, alternating in one process.

    python benchmarks/continuation/max_step.py [--before 400] [--after 1600] [--delta 2e-5] [--repeat 1]

D* from benchmarks/continuation/speed/bench_dstar.csv.  Per run: the outcome with each value, whether
the events are the same (strains within check_strain, kinds in order), whether their kinds are the
same, and the same once a snap at the first strain step after a snap is merged into it (as
glide_check.py merges them), the accepted strain steps, and the median wall of --repeat timed runs
of each (after one untimed run each).  Writes max_step.md.
"""
import argparse
import csv
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from glide_check import merged, resnap_window  # noqa: E402  (the re-snap merge of that check)


def one(C, sc, num, D, max_step):
    C.MAX_STEP = max_step
    with tempfile.TemporaryDirectory(prefix="bc-maxstep-") as tmp:
        run = C.ContinuationRun(sc, Path(tmp), num)
        run.path.extend(D * 1.5)
        t0 = time.perf_counter()
        out, _ = run.run()
        wall = time.perf_counter() - t0
        events = [(e.kind, e.eps) for e in run.events]
        accepted = run.accepted
        run.close()
    return out, events, accepted, wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=float, default=400)
    ap.add_argument("--after", type=float, default=1600)
    ap.add_argument("--delta", type=float, default=2e-5)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--bench", default=str(HERE / "speed" / "bench_dstar.csv"))
    ap.add_argument("--out", default=str(HERE / "max_step.md"))
    args = ap.parse_args()
    from beadchain import Pair
    from beadchain.engine import continuation as C
    from beadchain.engine.numerics import resolve
    from beadchain.model.scene import Protocol

    kept = C.MAX_STEP
    rows, t_all = [], time.perf_counter()
    try:
        for r in csv.DictReader(open(args.bench)):
            N, t, T, dstar = int(r["N"]), float(r["t"]), float(r["T"]), float(r["dstar"])
            for D in (dstar - args.delta, dstar + args.delta):
                sc = Pair(t, T, N).at(D, Protocol(protocol="quasistatic"))
                num = resolve(sc)
                res = {}
                for k in range(args.repeat + 1):
                    for name, ms in (("before", args.before), ("after", args.after)):
                        out, ev, acc, wall = one(C, sc, num, D, ms)
                        if k == 0:
                            res[name] = dict(out=out, ev=ev, acc=acc, walls=[])
                        else:
                            res[name]["walls"].append(wall)
                a, b = res["before"], res["after"]
                window = resnap_window() * num.check_strain

                def kinds(ev):
                    return [k for k, _ in ev]

                same_kinds = kinds(a["ev"]) == kinds(b["ev"])
                row = dict(N=N, t=t, T=T, D=D, before=a["out"], after=b["out"], kinds=same_kinds,
                           same=same_kinds and all(abs(x - y) <= num.check_strain
                                                   for (_, x), (_, y) in zip(a["ev"], b["ev"])),
                           merged=kinds(merged(a["ev"], window)) == kinds(merged(b["ev"], window)),
                           events=(len(a["ev"]), len(b["ev"])), accepted=(a["acc"], b["acc"]),
                           walls=(statistics.median(a["walls"]), statistics.median(b["walls"])))
                rows.append(row)
                print(row, flush=True)
    finally:
        C.MAX_STEP = kept
    n = len(rows)
    yes = {True: "yes", False: "no"}
    lines = [f"The largest strain step {args.before:g} against {args.after:g} check_strain: one quasi-static run each at "
             f"D* -+ {args.delta:g} of the {n // 2} pairs of {Path(args.bench).name}, alternating in one process, "
             f"median of {args.repeat} timed run(s) each; {os.cpu_count()} cores, {time.perf_counter() - t_all:.0f} s in all.", ""]
    for N in sorted({r["N"] for r in rows}):
        rs = [r for r in rows if r["N"] == N]
        ratios = sorted(r["walls"][1] / r["walls"][0] for r in rs)
        lines.append(f"- N = {N}: {len(rs)} runs, the same outcome at {sum(r['before'] == r['after'] for r in rs)}, the same "
                     f"events (within check_strain) at {sum(r['same'] for r in rs)}, the same kinds of event at "
                     f"{sum(r['kinds'] for r in rs)}, and with re-snaps merged at {sum(r['merged'] for r in rs)}; "
                     f"wall after / before {ratios[0]:.2f}-{ratios[-1]:.2f}, median {statistics.median(ratios):.2f}")
    lines += ["", "| N | t | T | D | outcome before | outcome after | same events | same kinds | same, re-snaps merged | "
              "events | accepted steps | wall before s | wall after s | after / before |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        (wa, wb), (ea, eb), (aa, ab) = r["walls"], r["events"], r["accepted"]
        lines.append(f"| {r['N']} | {r['t']:g} | {r['T']:g} | {r['D']:.7f} | {r['before']} | {r['after']} | {yes[r['same']]} | "
                     f"{yes[r['kinds']]} | {yes[r['merged']]} | {ea} / {eb} | {aa} / {ab} | {wa:.3f} | {wb:.3f} | {wb / wa:.2f} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:6]))


if __name__ == "__main__":
    main()
