#!/usr/bin/env python
"""Table and figure of regimes_qs.csv: the quasi-static default beside the dynamic converged references.

    python benchmarks/continuation/report.py [--csv benchmarks/continuation/regimes_qs.csv]
    python benchmarks/continuation/report.py --from-bench benchmarks/continuation/speed/bench_dstar.csv

Writes regimes_qs.md and regimes_qs.png beside the CSV.  ``--from-bench`` first writes the CSV from
a ``scripts/bench_dstar.py --pairs-from data/results/regimes.csv`` table (its median wall of the
repeats, the last repeat's D* and err: on two workers a repeat can end on another bracket, the
bench's ``dstar_spread``), with the references of data/results/regimes.csv.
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
    ap.add_argument("--from-bench", default=None, help="a bench_dstar.csv of the regime set: written into --csv first")
    args = ap.parse_args()
    path = Path(args.csv)
    if args.from_bench:
        from_bench(Path(args.from_bench), path)
    rows = list(csv.DictReader(open(path)))
    for r in rows:
        r["N"], r["ratio"] = int(r["N"]), float(r["ratio"])
    rows.sort(key=lambda r: (r["N"], r["ratio"], float(r["t"]) + float(r["T"])))
    ok = [r for r in rows if r["qs_dstar"]]
    reps = rows[0].get("qs_repeats") if rows else None
    lines = [f"{len(rows)} regime pairs, {len(ok)} with a quasi-static D*; "
             + (f"median wall of {reps} fresh searches each" if reps else "one fresh search each")
             + f" (default protocol, tol 1e-4, 2 workers, {rows[0]['cores'] if rows else '?'} cores). `ref`: the dynamic protocol's converged "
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


def from_bench(bench: Path, out: Path):
    refs = {(int(r["N"]), float(r["t"]), float(r["T"])): r for r in csv.DictReader(open(HERE.parent.parent / "data" /
                                                                                      "results" / "regimes.csv"))}
    fields = ["N", "t", "T", "ratio", "qs_dstar", "qs_err", "qs_status", "qs_runs", "qs_wall_s", "qs_repeats",
              "ref_dstar", "ref_err", "diff", "within_errs", "qs_err_below_tol", "cores"]
    rows = []
    for b in csv.DictReader(open(bench)):
        ref = refs[(int(b["N"]), float(b["t"]), float(b["T"]))]
        ok = b["dstar"] not in ("", "None")
        diff = float(b["dstar"]) - float(ref["ref_dstar"]) if ok else math.nan
        rows.append(dict(N=b["N"], t=b["t"], T=b["T"], ratio=b["ratio"], qs_dstar=b["dstar"] if ok else "",
                         qs_err=b["err"], qs_status=b["status"], qs_runs=b["runs"], qs_wall_s=b["wall_s"],
                         qs_repeats=b["repeats"], ref_dstar=ref["ref_dstar"], ref_err=ref["ref_err"], diff=diff,
                         within_errs=ok and abs(diff) <= float(b["err"]) + float(ref["ref_err"]),
                         qs_err_below_tol=ok and float(b["err"]) < 1e-4, cores=b["cores"]))
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
