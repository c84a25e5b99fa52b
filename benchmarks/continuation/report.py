#!/usr/bin/env python
"""Table and figure of regimes_qs.csv: the quasi-static default beside the dynamic converged references.

    python benchmarks/continuation/report.py [--csv benchmarks/continuation/regimes_qs.csv]

Writes regimes_qs.md and regimes_qs.png beside the CSV.
"""
import argparse
import csv
import math
import statistics
from pathlib import Path

HERE = Path(__file__).resolve().parent
GOALS = {2: 1.0, 4: 2.0, 62: 10.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", default=str(HERE / "regimes_qs.csv"))
    args = ap.parse_args()
    path = Path(args.csv)
    rows = list(csv.DictReader(open(path)))
    for r in rows:
        r["N"], r["ratio"] = int(r["N"]), float(r["ratio"])
    rows.sort(key=lambda r: (r["N"], r["ratio"], float(r["t"]) + float(r["T"])))
    ok = [r for r in rows if r["qs_dstar"]]
    lines = [f"{len(rows)} regime pairs, {len(ok)} with a quasi-static D*; one fresh search each (default protocol, "
             f"tol 1e-4, 2 workers, {rows[0]['cores'] if rows else '?'} cores). `ref`: the dynamic protocol's converged "
             "reference (data/results/regimes.csv). `within`: |D* - ref| <= err + ref err.", ""]
    for N in sorted({r["N"] for r in rows}):
        sub = [r for r in rows if r["N"] == N]
        good = [r for r in sub if r["qs_dstar"]]
        within = sum(1 for r in good if r["within_errs"] == "True")
        below = sum(1 for r in good if r["qs_err_below_tol"] == "True")
        walls = [float(r["qs_wall_s"]) for r in good]
        lines.append(f"- N = {N}: {len(good)} of {len(sub)} with a D*, {within} of them within the two errs, err < 1e-4 at "
                     f"{below}; median wall {statistics.median(walls):.1f} s (max {max(walls):.1f} s), goal "
                     f"{GOALS.get(N, '-')} s" if good else f"- N = {N}: no D*")
    lines += ["", "| N | t | T | T/t | D* (quasi-static) | err | status | runs | wall s | ref D* | ref err | D* - ref | within |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["qs_dstar"]:
            lines.append(f"| {r['N']} | {float(r['t']):g} | {float(r['T']):g} | {r['ratio']:.3g} | {float(r['qs_dstar']):.6f} | "
                         f"{float(r['qs_err']):.1e} | {r['qs_status']} | {r['qs_runs']} | {float(r['qs_wall_s']):.1f} | "
                         f"{float(r['ref_dstar']):.6f} | {float(r['ref_err']):.1e} | {float(r['diff']):+.1e} | "
                         f"{'yes' if r['within_errs'] == 'True' else 'no'} |")
        else:
            lines.append(f"| {r['N']} | {float(r['t']):g} | {float(r['T']):g} | {r['ratio']:.3g} | - | - | "
                         f"{r['qs_status'].replace('|', '/')} | - | {float(r['qs_wall_s']):.1f} | {float(r['ref_dstar']):.6f} | "
                         f"{float(r['ref_err']):.1e} | - | - |")
    (path.with_suffix(".md")).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(max(6, 0.3 * len(rows) + 2), 6), sharex=True)
    x = range(len(rows))
    a1.bar(x, [float(r["qs_wall_s"]) for r in rows], color=["C0" if r["qs_dstar"] else "C3" for r in rows])
    a1.scatter(x, [GOALS.get(r["N"], math.nan) for r in rows], marker="_", s=200, color="k", label="goal")
    a1.set_yscale("log")
    a1.set_ylabel("wall time of one search [s]")
    a1.legend(fontsize=8)
    for i, r in enumerate(rows):
        if r["qs_dstar"]:
            a2.errorbar(i, float(r["diff"]), yerr=float(r["qs_err"]) + float(r["ref_err"]), fmt="o", ms=3,
                        color="C0" if r["within_errs"] == "True" else "C3")
    a2.axhline(0, color="k", lw=0.5)
    a2.set_ylabel("D* (quasi-static) - ref, with err + ref err")
    a2.set_xticks(list(x), [f"N={r['N']} ({float(r['t']):g}, {float(r['T']):g})" for r in rows], rotation=90, fontsize=6)
    fig.suptitle("quasi-static default against the dynamic converged references (red: no D* / outside)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path.with_suffix(".png"), dpi=120)


if __name__ == "__main__":
    main()
