#!/usr/bin/env python
"""Re-run a sweep's D* at another strain rate, pair by pair.

    python scripts/sweep_rate_check.py --sweep data/results/paper_sweep.csv --N 2 --rate-factor 0.02 \
        [--rate-factor 0.32] [--out data/results/sweep_rate_check]

For every finished (t, T, N) of the sweep, D* is searched again with rate_factor changed
(everything else at the sweep's settings), starting from the sweep's bracket and bisecting
to the same bracket width.  The shift D*(rate) - D*(sweep) is then set against the error
the sweep states for that pair (bracket half-width + the error model's rate error).  The
error study (scripts/error_vs_runtime.py) varies the rate at two pairs only: this checks
every pair of a sweep.  Rows are appended to OUT.jsonl as they finish (resumable); OUT.md
is the table per N and rate.
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweep", default="data/results/paper_sweep.csv", help="CSV of the sweep (beadchain fit --out writes it)")
    ap.add_argument("--N", type=int, action="append", default=[])
    ap.add_argument("--rate-factor", type=float, action="append", default=[])
    ap.add_argument("--out", default="results/sweep_rate_check")
    ap.add_argument("--report-only", action="store_true", help="only write OUT.md from OUT.jsonl")
    ap.add_argument("--clean-only", action="store_true", help="only the pairs whose D* is clean (the ones lambda fits use)")
    ap.add_argument("--quasistatic", action="store_true",
                    help="search with the quasi-static protocol instead (recorded as rate_factor 0), starting at the "
                         "slowest dynamic D* already in OUT.jsonl (spread 0.5%%) or the sweep's")
    ap.add_argument("--max-ratio", type=float, default=None, help="only pairs with T/t at most this")
    ap.add_argument("--min-ratio", type=float, default=None, help="only pairs with T/t at least this")
    args = ap.parse_args()
    if args.report_only:
        return report(Path(args.out).with_suffix(".jsonl"), Path(args.out).with_suffix(".md"))
    import beadchain as bc
    from beadchain.search.dstar import Pair, find_dstar

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    jsonl = out.with_suffix(".jsonl")
    cache = out.with_suffix(".runs.jsonl")
    previous = []
    if jsonl.exists():
        for line in jsonl.read_text().splitlines():
            try:
                previous.append(json.loads(line))
            except ValueError:
                continue  # a line cut short by a kill
    done = {(r["N"], r["rate_factor"], r["t"], r["T"]) for r in previous}
    rows = [r for r in csv.DictReader(open(args.sweep)) if r["status"] == "ok"
            and (not args.clean_only or _clean(r))
            and (args.max_ratio is None or float(r["T"]) / float(r["t"]) <= args.max_ratio * (1 + 1e-9))
            and (args.min_ratio is None or float(r["T"]) / float(r["t"]) >= args.min_ratio * (1 - 1e-9))]
    if args.quasistatic:
        args.rate_factor = [0.0]
    for N in args.N:
        for rf in args.rate_factor:
            for r in (r for r in rows if int(r["N"]) == N):
                t, T, lo, hi = (float(r[k]) for k in ("t", "T", "lo", "hi"))
                if (N, rf, t, T) in done:
                    continue
                width = hi - lo
                if rf == 0.0:
                    slow = sorted((p for p in previous if (p["N"], p["t"], p["T"]) == (N, t, T) and p["rate_factor"] > 0),
                                  key=lambda p: p["rate_factor"])
                    guess = slow[0]["dstar"] if slow else 0.5 * (lo + hi)
                    res = find_dstar(Pair(t, T, N), tol=width * 1.0001, protocol=bc.Protocol(protocol="quasistatic"),
                                     guess=guess, spread=0.005, cache=cache)
                else:
                    res = find_dstar(Pair(t, T, N), tol=width * 1.0001, protocol=bc.Protocol(rate_factor=rf),
                                     guess=0.5 * (lo + hi), spread=0.5 * width / (0.5 * (lo + hi)), cache=cache)
                shift = res.dstar - float(r["dstar"])
                rec = dict(N=N, rate_factor=rf, t=t, T=T, dstar_sweep=float(r["dstar"]), err_sweep=float(r["err"]),
                           lo=res.lo, hi=res.hi, dstar=res.dstar, shift=shift, within=abs(shift) <= float(r["err"]),
                           clean=_clean(r), runs=len(res.runs),
                           wall_s=round(res.wall_s, 2), version=bc.__version__)
                with open(jsonl, "a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                print(f"N={N} rate_factor={rf} t={t} T={T}: D* {res.dstar:.6f} (sweep {float(r['dstar']):.6f}, "
                      f"shift {shift:+.1e}, stated error {float(r['err']):.1e}){'' if rec['within'] else ' OUTSIDE'}",
                      flush=True)
    report(jsonl, out.with_suffix(".md"))


def _clean(row: dict) -> bool:
    """The sweep CSV's clean flag (written as 1/0 or True/False)."""
    return row["clean"] in ("1", "True", "true")


def report(jsonl: Path, md: Path):
    import numpy as np

    recs = [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()]
    lines = ["# Sweep D* re-run at other strain rates", "",
             "Each pair's D* searched again at rate_factor r, from the sweep's bracket to the same width.",
             "shift = D*(r) - D*(sweep); 'within' = |shift| <= the error the sweep states for that pair",
             "(bracket half-width + the error model's rate error).  rate_factor 0 = the quasi-static protocol.", "",
             "Clean pairs (contact after the thick beam buckled) are the ones the lambda fits use.", "",
             "| N | rate_factor | pairs | within stated error | median shift | largest abs(shift) (t, T) | median stated error | wall s |",
             "|---|---|---|---|---|---|---|---|"]
    groups = sorted({(r["N"], r["rate_factor"], r["clean"]) for r in recs}, key=lambda g: (g[0], g[1], not g[2]))
    for N, rf, clean in groups:
        sub = [r for r in recs if (r["N"], r["rate_factor"], r["clean"]) == (N, rf, clean)]
        worst = max(sub, key=lambda r: abs(r["shift"]))
        lines.append(f"| {N} | {rf:g} | {len(sub)} {'clean' if clean else 'unclean'} | {sum(r['within'] for r in sub)} | "
                     f"{np.median([r['shift'] for r in sub]):+.1e} | {worst['shift']:+.1e} ({worst['t']:g}, {worst['T']:g}) | {np.median([r['err_sweep'] for r in sub]):.1e} | "
                     f"{sum(r['wall_s'] for r in sub):.0f} |")
    from beadchain import Protocol
    from beadchain.study.sweep import fit_lambda

    r0 = Protocol().rate_factor  # the sweep ran at the default rate
    lines += ["", f"lambda over the clean pairs (through the origin, as `beadchain fit`), from the sweep's D* "
              f"(rate_factor {r0:g}), from D*(r), and extrapolated to rate 0 assuming D* linear in the rate "
              f"(D*(r) - r (D*({r0:g}) - D*(r)) / ({r0:g} - r)):", "",
              "| N | r | clean pairs | lambda, sweep | lambda at r | lambda at rate 0 |", "|---|---|---|---|---|---|"]
    for N, rf in sorted({(r["N"], r["rate_factor"]) for r in recs}):
        sub = [r for r in recs if (r["N"], r["rate_factor"]) == (N, rf) and r["clean"]]
        if len(sub) < 2 or rf >= r0:
            continue
        if rf == 0.0:  # quasi-static: no extrapolation
            f0 = fit_lambda([r["t"] + r["T"] for r in sub], [r["dstar_sweep"] for r in sub])
            f1 = fit_lambda([r["t"] + r["T"] for r in sub], [r["dstar"] for r in sub])
            lines.append(f"| {N} | quasi-static | {len(sub)} | {f0['lambda']:.4f} +- {f0['se']:.4f} | "
                         f"{f1['lambda']:.4f} +- {f1['se']:.4f} | - |")
            continue
        sums = [r["t"] + r["T"] for r in sub]
        f0 = fit_lambda(sums, [r["dstar_sweep"] for r in sub])
        f1 = fit_lambda(sums, [r["dstar"] for r in sub])
        fx = fit_lambda(sums, [r["dstar"] - rf * (r["dstar_sweep"] - r["dstar"]) / (r0 - rf) for r in sub])
        lines.append(f"| {N} | {rf:g} | {len(sub)} | {f0['lambda']:.4f} +- {f0['se']:.4f} | {f1['lambda']:.4f} +- {f1['se']:.4f} | "
                     f"{fx['lambda']:.4f} +- {fx['se']:.4f} |")
    for N in sorted({r["N"] for r in recs}):
        best = {}
        for r in recs:  # per clean pair: quasi-static where measured, else the slowest rate
            if r["N"] == N and r["clean"]:
                k = (r["t"], r["T"])
                rank = -1.0 if r["rate_factor"] == 0.0 else r["rate_factor"]
                if k not in best or rank < best[k][0]:
                    best[k] = (rank, r)
        if len(best) >= 2 and any(rank == -1.0 for rank, _ in best.values()):
            sub = [r for _, r in best.values()]
            f = fit_lambda([r["t"] + r["T"] for r in sub], [r["dstar"] for r in sub])
            nq = sum(rank == -1.0 for rank, _ in best.values())
            lines += ["", f"N = {N}, every clean pair at its most converged D* ({nq} quasi-static, the rest at the slowest "
                      f"rate): lambda = {f['lambda']:.4f} +- {f['se']:.4f} over {f['n']} pairs; D*/(t+T) by T/t: "
                      + ", ".join(f"{r['T'] / r['t']:.3g}: {r['dstar'] / (r['t'] + r['T']):.4f}"
                                  for r in sorted(sub, key=lambda r: r["T"] / r["t"]))]
    lines += ["", "| N | rate_factor | t | T | D* sweep | D*(r) | shift | stated error | clean |", "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(recs, key=lambda r: (r["N"], r["rate_factor"], r["t"], r["T"])):
        lines.append(f"| {r['N']} | {r['rate_factor']:g} | {r['t']:g} | {r['T']:g} | {r['dstar_sweep']:.6f} | {r['dstar']:.6f} | "
                     f"{r['shift']:+.1e} | {r['err_sweep']:.1e} | {'yes' if r['clean'] else 'no'} |")
    md.write_text("\n".join(lines) + "\n")
    print(md.read_text())


if __name__ == "__main__":
    main()
