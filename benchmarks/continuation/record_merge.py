#!/usr/bin/env python
"""The kick and damping checks started from a run's record of its events, against the same checks
run in full: one base run at D* -+ delta of every regime pair, then each check both ways, in one
process.

    python benchmarks/continuation/record_merge.py [--delta 2e-5] [--N 2 --N 4 --N 62]

A run that differs from another only in the step-off (kick) or the snap's damping starts at the
other's first event and leaves every event with its own settings; where it reaches the state the
other reached (within continuation.MERGE x its kick), or its mirror image, it takes the other's path
(or its mirror image) to the next event (ContinuationRun._resumed).  D* from benchmarks/continuation/speed/bench_dstar.csv.  Per check
run: the outcome both ways, whether the events are the same (kinds in order, strains within
check_strain), the strain of the first decided state both ways, the events after which the
resumed run took the record's path (and of them, its mirror image), and the wall of each.  Writes record_merge.md.
"""
import argparse
import csv
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CHECKS = (("kick / 10", dict(kick=1e-5)), ("damping x 2", dict(damping_ratio=1.0)),
          ("damping / 2", dict(damping_ratio=0.25)))


def one(C, sc, num, D, resume=None):
    """(outcome, [(kind, eps)], strain of the first decided state, wall, record, merged events,
    those of them where it took the record's mirror image)."""
    with tempfile.TemporaryDirectory(prefix="bc-record-") as tmp:
        run = C.ContinuationRun(sc, Path(tmp), num, resume=resume)
        if resume is None:
            run.path.extend(D * 1.5)  # the approach path before the clock starts, as a search has it
        t0 = time.perf_counter()
        out, _ = run.run()
        wall = time.perf_counter() - t0
        series = run.series()
        decided = np.nonzero(series[:, 4])[0]
        first = float(series[decided[0], 0]) if decided.size else None
        events = [(e.kind, e.eps) for e in run.events]
        record, merged, mirrored = run.checkpoint, list(run.merged), list(run.mirrored_at)
        run.close()
    return out, events, first, wall, record, merged, mirrored


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delta", type=float, default=2e-5)
    ap.add_argument("--N", type=int, action="append", help="only these N (default: every N of the bench)")
    ap.add_argument("--bench", default=str(HERE / "speed" / "bench_dstar.csv"))
    ap.add_argument("--out", default=str(HERE / "record_merge.md"))
    args = ap.parse_args()
    from beadchain import Pair
    from beadchain.engine import continuation as C
    from beadchain.engine.numerics import resolve
    from beadchain.model.scene import Protocol

    rows, t_all = [], time.perf_counter()
    for r in csv.DictReader(open(args.bench)):
        N, t, T, dstar = int(r["N"]), float(r["t"]), float(r["T"]), float(r["dstar"])
        if args.N and N not in args.N:
            continue
        for D in (dstar - args.delta, dstar + args.delta):
            pair = Pair(t, T, N)
            base = pair.at(D, Protocol(protocol="quasistatic"))
            record = one(C, base, resolve(base), D)[4]
            if record is None:  # no event: nothing to start from
                continue
            record = json.loads(json.dumps(record))  # as a search hands it to a worker
            for name, kw in CHECKS:
                sc = pair.at(D, Protocol(protocol="quasistatic", **kw))
                num = resolve(sc)
                full = one(C, sc, num, D)
                resumed = one(C, sc, num, D, resume=record)
                kinds = [k for k, _ in full[1]] == [k for k, _ in resumed[1]]
                row = dict(N=N, t=t, T=T, D=D, check=name, full=full[0], resumed=resumed[0], kinds=kinds,
                           same=kinds and all(abs(x - y) <= num.check_strain for (_, x), (_, y) in zip(full[1], resumed[1])),
                           decided=(None if full[2] is None or resumed[2] is None else abs(full[2] - resumed[2]) / num.check_strain),
                           events=len(record["marks"]), merged=len(resumed[5]), mirrored=len(resumed[6]),
                           walls=(full[3], resumed[3]))
                rows.append(row)
                print(row, flush=True)
    yes = {True: "yes", False: "no"}
    lines = [f"The kick and damping checks started from the record of the events of the default run at D* -+ {args.delta:g} "
             f"of the pairs of {Path(args.bench).name}, against the same checks run in full, in one process; "
             f"{os.cpu_count()} cores, {time.perf_counter() - t_all:.0f} s in all.", ""]
    for N in sorted({r["N"] for r in rows}):
        rs = [r for r in rows if r["N"] == N]
        ratios = sorted(r["walls"][1] / r["walls"][0] for r in rs)
        dec = [r["decided"] for r in rs if r["decided"] is not None]
        lines.append(f"- N = {N}: {len(rs)} check runs, the same outcome at {sum(r['full'] == r['resumed'] for r in rs)}, "
                     f"the same events (kinds in order, strains within check_strain) at {sum(r['same'] for r in rs)}, "
                     f"the same kinds at {sum(r['kinds'] for r in rs)}; first decided state at most "
                     f"{max(dec) if dec else 0:.2f} check_strain apart; the record's path taken after "
                     f"{sum(r['merged'] for r in rs)} of {sum(r['events'] for r in rs)} events "
                     f"(its mirror image after {sum(r['mirrored'] for r in rs)}); "
                     f"wall resumed / full {ratios[0]:.2f}-{ratios[-1]:.2f}, median {statistics.median(ratios):.2f}")
    lines += ["", "| N | t | T | D | check | outcome full | outcome resumed | same events | first decided, apart "
              "(check_strain) | record's path taken after (mirrored) | wall full s | wall resumed s | resumed / full |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        wf, wr = r["walls"]
        dec = "-" if r["decided"] is None else f"{r['decided']:.2f}"
        lines.append(f"| {r['N']} | {r['t']:g} | {r['T']:g} | {r['D']:.7f} | {r['check']} | {r['full']} | {r['resumed']} | "
                     f"{yes[r['same']]} | {dec} | {r['merged']} of {r['events']} ({r['mirrored']}) | {wf:.3f} | {wr:.3f} | {wr / wf:.2f} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:6]))


if __name__ == "__main__":
    main()
