#!/usr/bin/env python
"""The bracket-end runs of committed D* search records, run again with the present engine.

    python benchmarks/continuation/glide_records.py [--record FILE ...] [--workers 2] [--out glide_records.md]

Each record (by default the N = 512 (0.02, 0.06) record of data/results/paper_sweep_qs/, whose
snaps ran on LAMMPS's dynamics alone: its implicit stages could not converge below the forces'
round-off then) keeps the runs at the two ends of its final bracket (lo_run, hi_run) with their
outcome, events and the MD steps of their snaps.  Each is run again at its D with the default
quasi-static protocol (each in a process of its own from a pool of --workers).  The table says
whether the two agree (outcome, and the events' kinds and strains within 2 check_strain), beside the MD
steps and the steps crossed by implicit steps, then and now.  A record whose runs crossed nothing
by implicit steps (0 in the "implicit then" column) was a run of the snaps by LAMMPS's dynamics
alone, so the comparison is the glide's against the dynamics at that N.  Writes glide_records.md.
"""
import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from glide_check import one

HERE = Path(__file__).resolve().parent
SWEEP = HERE.parent.parent / "data" / "results" / "paper_sweep_qs"
# events are located to check_strain; two runs' are the same within twice that (as the glide's
# tests compare them): a run made afresh is not bit for bit the search's before its first snap
# either (its approach path is computed to another extent)
SHIFT = 2.0


def runs_of(path: Path):
    rec = json.loads(path.read_text())
    for side in ("lo_run", "hi_run"):
        r = rec[side]
        d = r["diagnostics"]
        yield (int(rec["N"]), float(rec["t"]), float(rec["T"]), float(r["D"])), dict(
            outcome=r["outcome"], events=[(e["kind"], e["eps"]) for e in d["events"]],
            md=d["snap_md_steps"], glided=d["snap_glided_steps"] + d["snap_leapt_steps"], wall=r["wall_s"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="append", default=None, help="a search record (JSON of beadchain dstar --json)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(HERE / "glide_records.md"))
    args = ap.parse_args()
    records = [Path(p) for p in args.record] if args.record else [SWEEP / "nconv_N512_0.02_0.06.json"]
    todo = [(case, then, path.name) for path in records for case, then in runs_of(path)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        now = list(pool.map(one, [c for c, _, _ in todo], ["default"] * len(todo)))
    total = time.perf_counter() - t0
    lines = [f"{len(todo)} runs of {len(records)} records, each run again with the present engine; {args.workers} "
             f"workers, {os.cpu_count()} cores, {total:.0f} s in all.", "",
             "| record | N | t | T | D | outcome then / now | same events | events | event kinds | largest event shift "
             "(check_strain) | MD steps then | implicit then | MD steps now | implicit now | wall s then | wall s now |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    agree = 0
    for (case, then, name), a in zip(todo, now):
        N, t, T, D = case
        kinds = [k for k, _ in then["events"]] == [k for k, _ in a["events"]]
        shift = (max(abs(x - y) for (_, x), (_, y) in zip(then["events"], a["events"])) / a["check_strain"]
                 if kinds and a["events"] else None)
        same = a["outcome"] == then["outcome"] and kinds and (shift is None or shift <= SHIFT)
        agree += same
        lines.append(f"| {name} | {N} | {t:g} | {T:g} | {D:.7f} | {then['outcome']} / {a['outcome']} | "
                     f"{'yes' if same else '**no**'} | {len(then['events'])} / {len(a['events'])} | "
                     f"{'same' if kinds else 'differ: ' + ', '.join(k for k, _ in a['events'])} | "
                     f"{'-' if shift is None else f'{shift:.3g}'} | {then['md']} | "
                     f"{then['glided']} | {a['md']} | {a['leapt'] + a['glided']} | {then['wall']:.0f} | {a['wall']:.0f} |")
    lines += ["", f"The same outcome and events (their strains within {SHIFT:g} check_strain) in {agree} of {len(todo)} runs."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
