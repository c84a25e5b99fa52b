#!/usr/bin/env python
"""How fast could a verified D* search be at its own final settings?  A lower bound from its runs.

    python scripts/speed_bound.py data/results/bench_regimes/n62/bench_dstar.jsonl [...] \
        [--workers 2] --out data/results/bench_regimes/speed_bound

(a pair in several files: the last file's search counts, the first of its repeats)

A verified search ends at a bracket [lo, hi] at its final settings, and MODEL.md's limit asks
for three checks at both ends there: push / 10, rate / 4 and imperfection / 10 (the issue's
list), and, where one flips an end, a measurement of how far it moved D* (here: the probe run).
Even a search that knew D* and its final settings in advance would run at least these: the two
bracket ends at the final settings (the faster of the runs recorded there, an early-decided
one for the thin end), the six required check runs, and the probes of the final level.  From
their recorded wall times this script gives, per search, two lower bounds on its wall time with
``--workers`` workers: their sum over the workers, and the critical path (the slower bracket end,
then the slowest check with its probe after it).  The search's own extra checks (the thin end
in full, the rate from contact) and every earlier level are left out, so the bound is below what
any search that verifies these checks can take at this cost per MD step, with its runs simulated
as today's are (each from the shared approach path through contact to its decision).  A second
bound allows ideal restarts (a run from a nearby D's state at the same settings, for free): each
setting still runs one end in full.

Writes speed_bound.csv and .md into --out.
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from _report import write_markdown
from bench_dstar import goal  # the goals, as the benchmark states them

def same(a, b, rel=1e-9) -> bool:
    return a is not None and b is not None and abs(a - b) <= rel * max(abs(a), abs(b))


def bound(rec: dict, workers: int) -> dict:
    last = rec["levels"][-1]
    p, lo, hi = last["protocol"], last["lo"], last["hi"]
    push, rf, imp = p["push"], p["rate_factor"], p["imperfection"]
    moved = {"push": (push / 10, rf, imp), "rate": (push, rf / 4, imp), "imperfection": (push, rf, imp / 10)}
    final = (push, rf, imp)

    def runs_at(D, settings):
        return [r["wall_s"] for r in rec["runs"] if same(r["D"], D)
                and all(same(a, b) for a, b in zip((r["push"], r["rate_factor"], r["imperfection"]), settings))]

    level = len(rec["levels"]) - 1
    probes = {}
    for c in rec["checks"]:
        if c["level"] == level and c["setting"] in moved and not (same(c["D"], lo) or same(c["D"], hi)):
            probes[c["setting"]] = c["D"]
    ends = [min(runs_at(D, final)) for D in (lo, hi)]
    checks, missing = {}, []
    for name, settings in moved.items():
        walls = []
        for D in (lo, hi):
            w = runs_at(D, settings)
            if w:
                walls.append(min(w))
            else:
                missing.append(f"{name} at {D:.6g}")
        probe = runs_at(probes[name], settings) if name in probes else []
        checks[name] = (walls, min(probe) if probe else 0.0)
    total = sum(ends) + sum(sum(w) + pr for w, pr in checks.values())
    path = max(ends) + max(max(w, default=0.0) + pr for w, pr in checks.values())
    lower = max(total / workers, path)
    # with ideal restarts (a run from a nearby D's state at the same settings costing nothing):
    # each of the four settings still runs one end in full, from the shared approach path; the
    # cheaper one, if the search could know which
    firsts = [min(ends)] + [min(w) for w, _ in checks.values() if w]
    restart = max(sum(firsts) / workers, max(firsts))
    ratio = rec["T"] / rec["t"]
    return dict(N=rec["N"], t=rec["t"], T=rec["T"], ratio=round(ratio, 4), final_rate_factor=rf, final_push=push,
                wall_s=rec["wall_s"], bracket_runs_s=sum(ends),
                rate_check_s=sum(checks["rate"][0]), rate_probe_s=checks["rate"][1],
                other_checks_s=sum(sum(checks[k][0]) + checks[k][1] for k in ("push", "imperfection")),
                sum_over_workers_s=total / workers, critical_path_s=path, lower_bound_s=lower,
                slowest_first_run_s=max(firsts), ideal_restart_bound_s=restart,
                goal_s=goal(rec["N"], rec["t"], rec["T"]), missing="; ".join(missing))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("jsonl", nargs="+")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--N", type=int, action="append", default=None, help="only these N (repeat)")
    ap.add_argument("--out", default="results/speed_bound")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    latest = {}  # (N, t, T) -> the row of the last file that holds it: a later file supersedes an earlier
    for path in args.jsonl:
        for line in Path(path).read_text().splitlines():
            rec = json.loads(line)
            if args.N and rec["N"] not in args.N:
                continue
            if rec.get("status") != "converged" or not rec.get("runs"):
                continue
            key = (rec["N"], rec["t"], rec["T"])
            if key in latest and latest[key]["source"] == path:
                continue  # repeats of one benchmark: its first search
            latest[key] = dict(bound(rec, args.workers), source=path)
    rows = list(latest.values())
    rows.sort(key=lambda r: (r["N"], r["ratio"], r["t"]))
    with open(out / "speed_bound.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["# A lower bound on a verified search's wall time at its own final settings (`scripts/speed_bound.py`)", "",
             f"From the recorded runs of each search, {args.workers} workers: the two bracket ends at the final "
             "settings, the checks the issue requires at both ends (push / 10, rate / 4, imperfection / 10) and the "
             "probes of the final level, nothing else (no earlier level, no check of this package's own shortcuts). "
             "bound = max(their sum / workers, critical path: slower bracket end + slowest check with its probe). "
             "A search that knew D* and its final settings in advance could not be faster at this cost per MD step, "
             "with each run simulated as today's are (from the shared approach path through contact to its decision).", "",
             "With restarts: if every run could start for free from the state of a run at a nearby D with the same "
             "settings (`scripts/restart_window.py` measures how much of a run that could skip), each of the four "
             "settings (final, push / 10, rate / 4, imperfection / 10) would still need one end run in full, there "
             "being no run at its settings before it: the cheaper end. 'ideal restarts' = max(their sum / workers, "
             "the slowest of them).", "",
             "| N | (t, T) | T/t | final rate_factor, push | search wall s | bracket ends s | rate check s | "
             "its probe s | push + imperfection checks s | sum / workers s | critical path s | bound s | goal s | "
             "bound above goal | search / bound | slowest first run s | ideal restarts s | above goal |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['N']} | ({r['t']:g}, {r['T']:g}) | {r['ratio']:.3g} | {r['final_rate_factor']:g}, "
                     f"{r['final_push']:.0e} | {r['wall_s']:.3g} | {r['bracket_runs_s']:.1f} | {r['rate_check_s']:.1f} | "
                     f"{r['rate_probe_s']:.1f} | {r['other_checks_s']:.1f} | {r['sum_over_workers_s']:.1f} | "
                     f"{r['critical_path_s']:.1f} | **{r['lower_bound_s']:.1f}** | {r['goal_s']:g} | "
                     f"{'yes' if r['lower_bound_s'] > r['goal_s'] else 'no'} | {r['wall_s'] / r['lower_bound_s']:.1f} | "
                     f"{r['slowest_first_run_s']:.1f} | **{r['ideal_restart_bound_s']:.1f}** | "
                     f"{'yes' if r['ideal_restart_bound_s'] > r['goal_s'] else 'no'} |"
                     + (f" (not found: {r['missing']})" if r["missing"] else ""))
    write_markdown(out / "speed_bound.md", lines)


if __name__ == "__main__":
    main()
