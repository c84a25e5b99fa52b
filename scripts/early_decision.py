#!/usr/bin/env python
"""The early decision against the full run: outcome, eps_c, eps_s, the strain at which the run
ended, MD steps and wall time, at D just below and just above D* (N = 2, 4, 62).

    python scripts/early_decision.py [--out data/results]

Writes early_decision.csv and early_decision.md.  Each run starts from eps = 0 (no shared
approach), so the steps compare whole runs; the two runs of a case are made one after the
other in one process.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

# (N, t, T, D below D*, D above D*); D* from data/results/regimes.md (N = 62 (0.02, 0.03) at
# the default rate lies between the two D)
CASES = [(2, 0.02, 0.1, 0.1447, 0.1451), (4, 0.02, 0.1, 0.1565, 0.1570), (2, 0.026, 0.072, 0.1180, 0.1186),
         (4, 0.026, 0.072, 0.1226, 0.1232), (62, 0.02, 0.03, 0.0730, 0.0745), (62, 0.015, 0.09, 0.1610, 0.1615)]
FIELDS = ["N", "t", "T", "D", "mode", "outcome", "eps_contact", "eps_snap", "eps_end", "steps", "wall_s"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="data/results")
    args = ap.parse_args()
    import beadchain as bc

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for N, t, T, lo, hi in CASES:
        for D in (lo, hi):
            for mode, early in (("full", False), ("early", True)):
                r = bc.run(bc.Scene(t, T, N, D, protocol=bc.Protocol(decide_early=early)))
                row = dict(N=N, t=t, T=T, D=D, mode=mode, outcome=r.outcome, eps_contact=r.eps_contact,
                           eps_snap=r.eps_snap, eps_end=r.eps_decided, steps=r.steps, wall_s=round(r.wall_s, 2))
                rows.append(row)
                print(row, flush=True)
    with open(out / "early_decision.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    f = lambda v: "-" if v is None else f"{v:.6g}"  # noqa: E731
    lines = ["# Early decision against the full run (default protocol, runs from eps = 0)", "",
             "| N | t | T | D | outcome full / early | eps_c full / early | eps_s full | run ended at eps, full / early | "
             "steps full / early | same outcome and eps_c |", "|---|---|---|---|---|---|---|---|---|---|"]
    for a, b in zip(rows[::2], rows[1::2]):
        same = a["outcome"] == b["outcome"] and a["eps_contact"] == b["eps_contact"]
        lines.append(f"| {a['N']} | {a['t']} | {a['T']} | {a['D']} | {a['outcome']} / {b['outcome']} | "
                     f"{f(a['eps_contact'])} / {f(b['eps_contact'])} | {f(a['eps_snap'])} | {f(a['eps_end'])} / "
                     f"{f(b['eps_end'])} | {a['steps']} / {b['steps']} ({b['steps'] / a['steps']:.2f}) | "
                     f"{'yes' if same else 'NO'} |")
    (out / "early_decision.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
