#!/usr/bin/env python
"""Benchmark of `beadchain dstar`: D*, error, runs and wall time for N = 2, 4, 62.

    python scripts/bench_dstar.py [--out results/bench] [--workers 2] [--tol 1e-4] [--pair t,T ...] [--compare-early]
    python scripts/bench_dstar.py --pairs-from data/results/regimes.csv --N 2   # the regime set

Writes bench_dstar.csv, bench_dstar.md and bench_dstar.png into --out, and prints the
table; bench_dstar.jsonl holds each case's final bracket and settings (for scripts/dt_check.py), and the last repeat's levels, checks and runs.  Every search runs with the default protocol (verified, as always) and fresh
caches, --repeat times, one after the other in one process, and the median wall time is
reported, with the machine's core count.  A (N, t, T) is written to bench_dstar.csv as soon
as its repeats are done, and one already there is not measured again: an interrupted
benchmark resumes.  With --pairs-from, the pairs are the rows of that regimes.csv for each N,
and its converged reference (where there is one) is shown beside the measured D*.

Goals (the quasi-static default): N = 2 <= 1 s, N = 4 <= 2 s, N = 62 <= 10 s (20 s the floor).
``--protocol dynamic`` times the dynamic protocol's searches (from its first settings by regime).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

from _csvrows import append_rows, regime_pairs
from _fresh import fresh_search, machine_probe
from _report import pyplot, write_markdown

GOALS = {2: 1.0, 4: 2.0, 62: 10.0}
RELAXED_GOAL = 20.0  # N = 62: the floor
FIELDS = ["N", "t", "T", "ratio", "mode", "dstar", "err", "status", "lambda", "runs", "rounds", "wall_s", "wall_min",
          "wall_max", "repeats", "goal_s", "meets_goal", "ref_dstar", "diff_ref", "cores", "full_over_early", "final_push", "final_rate_factor", "levels",
          "dstar_spread", "repeat_dstars", "probe_us"]


def goal(N: int, t: float, T: float):
    return GOALS.get(N)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/bench")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--pair", action="append", default=None, help="t,T (repeatable) [default: 0.026,0.072]")
    ap.add_argument("--pairs-from", default=None, help="a regimes.csv: its (t, T) rows for each --N (the regime set)")
    ap.add_argument("--skip", action="append", default=[], help="N,t,T to leave out (repeatable)")
    ap.add_argument("--N", type=int, action="append", default=None)
    ap.add_argument("--protocol", default="quasistatic", choices=("dynamic", "quasistatic"))
    ap.add_argument("--repeat", type=int, default=3, help="searches per N (fresh caches each); the median wall time is reported")
    ap.add_argument("--compare-early", action="store_true",
                    help="also run every search with --full-runs (no early decision), alternating with the default, "
                         "and report both medians and their ratio, measured side by side")
    args = ap.parse_args()
    Ns = args.N or [2, 4, 62]

    import beadchain as bc
    from beadchain.search.start import first_settings

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import statistics

    if args.pairs_from:
        cases = regime_pairs(Path(args.pairs_from), Ns)
    else:
        pairs = [tuple(float(v) for v in p.split(",")) for p in (args.pair or ["0.026,0.072"])]
        cases = {(N, t, T): None for N in Ns for t, T in pairs}
    skip = {tuple(float(v) for v in k.split(",")) for k in args.skip}
    cases = {k: v for k, v in cases.items() if (float(k[0]), k[1], k[2]) not in skip}
    modes = [("early", True), ("full", False)] if args.compare_early else [("early", True)]
    csv_path = out / "bench_dstar.csv"
    rows = []
    if csv_path.exists():  # resume: what is there is kept and not measured again
        with open(csv_path, newline="") as fh:
            rows = [r for r in csv.DictReader(fh)]
        for r in rows:
            for k in ("dstar", "err", "lambda", "wall_s", "wall_min", "wall_max", "t", "T", "ratio"):
                r[k] = float(r[k])
            r["N"], r["runs"] = int(r["N"]), int(r["runs"])
            for k in ("ref_dstar", "diff_ref", "goal_s", "full_over_early", "dstar_spread"):  # may be empty
                r[k] = float(r[k]) if r.get(k) else None
        with open(csv_path, "w", newline="") as fh:  # with FIELDS as header, so new rows append to it
            wr = csv.DictWriter(fh, fieldnames=FIELDS, extrasaction="ignore")
            wr.writeheader()
            wr.writerows(rows)
    done = {(r["N"], r["t"], r["T"]) for r in rows}
    for (N, t, T), ref in cases.items():
        if (N, t, T) in done:
            continue
        probe = machine_probe()  # the machine's speed as this case is measured
        walls = {m: [] for m, _ in modes}
        found = {m: [] for m, _ in modes}  # each repeat's (D*, err): on 2 workers they can differ
        last = {}
        for _ in range(args.repeat):
            for mode, early in modes:  # alternating: both see the same machine load
                res = fresh_search(t, T, N, first_settings(t, T, N) if args.protocol == "dynamic" else bc.Protocol(protocol=args.protocol),
                                   args.tol, args.workers,
                                   decide_early=early)  # nothing reused between repeats
                walls[mode].append(res.wall_s)
                found[mode].append((res.dstar, res.err))
                last[mode] = res
                print(f"N={N} ({t}, {T}) {mode}: D*={res.dstar:.6f} +- {res.err:.1e} {res.status} "
                      f"runs={len(res.runs)} wall={res.wall_s:.1f} s", flush=True)
        new = []
        for mode, _ in modes:
            res = last[mode]
            w = walls[mode]
            g = goal(N, t, T)
            new.append(dict(N=N, t=t, T=T, ratio=round(T / t, 4), mode=mode, dstar=res.dstar, err=res.err,
                            status=res.status, **{"lambda": res.lam}, runs=len(res.runs), rounds=res.rounds,
                            wall_s=statistics.median(w), wall_min=min(w), wall_max=max(w), repeats=len(w), goal_s=g,
                            meets_goal=(int(statistics.median(w) <= g) if g else None), ref_dstar=ref,
                            diff_ref=(res.dstar - ref if ref is not None else None), cores=os.cpu_count(),
                            full_over_early=(statistics.median(walls["full"]) / statistics.median(walls["early"])
                                             if "full" in walls else None),
                            final_push=res.protocol["push"], final_rate_factor=res.protocol["rate_factor"],
                            levels=len(res.levels),
                            dstar_spread=max(d for d, _ in found[mode]) - min(d for d, _ in found[mode]),
                            repeat_dstars="; ".join(f"{d:.7f} ({e:.1e})" for d, e in found[mode]),
                            probe_us=round(probe, 2)))
        with open(out / "bench_dstar.jsonl", "a") as fh:  # the final bracket and settings (scripts/dt_check.py)
            for mode, _ in modes:
                res = last[mode]
                fh.write(json.dumps(dict(N=N, t=t, T=T, mode=mode, dstar=res.dstar, lo=res.lo, hi=res.hi, err=res.err,
                                         status=res.status, protocol=res.protocol, wall_s=res.wall_s,
                                         levels=res.levels, checks=res.checks, runs=res.runs)) + "\n")
        append_rows(csv_path, FIELDS, new)
        rows.extend(new)
    rows.sort(key=lambda r: (r["N"], r["T"] / r["t"], r["t"] + r["T"], r["mode"]))
    lines = [f"tol = {args.tol}, protocol = {args.protocol}, workers = {args.workers}, {os.cpu_count()} cores, "
             f"median of {args.repeat} fresh searches. Goal: N = 2 <= 1 s, N = 4 <= 2 s, N = 62 <= 10 s "
             f"({RELAXED_GOAL:g} s the floor). `ref`: the pair's slow converged dynamic search "
             "(regimes.csv), where there is one. D* and err are the last repeat's; on two workers or more "
             "a repeat can end on another bracket, and `spread` is max - min of the repeats' D* "
             "(bench_dstar.csv: `repeat_dstars`). `probe`: microseconds per LAMMPS force call of the "
             "N = 62 (0.02, 0.03) scene, measured before the case (the machine's speed at the time; "
             "scripts/_fresh.py machine_probe).", "",
             "| N | t | T | T/t | mode | D* | err (measured) | spread | status | runs | median wall s (min-max) | "
             "full / early | goal s | met | ref D* | D* - ref | probe us |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = f"{r['full_over_early']:.2f}" if r["full_over_early"] else "-"
        met = {1: "yes", 0: "no"}.get(int(r["meets_goal"]) if r.get("meets_goal") not in (None, "") else None, "-")
        ref = f"{r['ref_dstar']:.6f}" if r.get("ref_dstar") is not None else "-"
        diff = f"{r['diff_ref']:+.1e}" if r.get("diff_ref") is not None else "-"
        spread = f"{r['dstar_spread']:.1e}" if r.get("dstar_spread") is not None else "-"
        probe = f"{float(r['probe_us']):.1f}" if r.get("probe_us") not in (None, "") else "-"
        lines.append(f"| {r['N']} | {r['t']:g} | {r['T']:g} | {r['T'] / r['t']:.3g} | {r['mode']} | {r['dstar']:.6f} | "
                     f"{r['err']:.1e} | {spread} | {r['status']} | {r['runs']} | {r['wall_s']:.1f} ({r['wall_min']:.1f}-"
                     f"{r['wall_max']:.1f}) | {ratio} | {r['goal_s'] if r['goal_s'] else '-'} | {met} | {ref} | {diff} | "
                     f"{probe} |")
    write_markdown(out / "bench_dstar.md", lines)
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(max(5, 0.35 * len(rows) + 2), 4))
    rows = [r for r in rows if r["mode"] == "early"] if not args.compare_early else rows
    x = range(len(rows))
    ax.bar([i - 0.2 for i in x], [r["wall_s"] for r in rows], width=0.4, label="measured (median)")
    ax.bar([i + 0.2 for i in x], [r["goal_s"] or 0 for r in rows], width=0.4, label="goal", alpha=0.5)
    ax.set_xticks(list(x), [f"N={r['N']}{' ' + r['mode'] if args.compare_early else ''}\n({r['t']:g}, {r['T']:g})"
                            for r in rows], fontsize=6, rotation=90)
    ax.set_yscale("log")
    ax.set_ylim(bottom=1.0, top=4 * max(max(r["wall_s"] for r in rows), max(r["goal_s"] or 0 for r in rows)))
    ax.set_ylabel("wall time of one D* search [s]")
    ax.set_title(f"beadchain dstar, {args.protocol}, {args.workers} workers")
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "bench_dstar.png", dpi=120)


if __name__ == "__main__":
    main()
