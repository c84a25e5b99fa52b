#!/usr/bin/env python
"""The direct D* solve beside the bisection, at every regime pair (and optionally more N).

    python benchmarks/direct/regimes_direct.py [--N 2 --N 4 --N 62] [--extra 16,0.02,0.06 ...] [--out DIR]
    python benchmarks/direct/regimes_direct.py --from-sweep data/results/paper_sweep_qs/paper_sweep.csv --out DIR

For each pair of data/results/regimes.csv (N = 2, 4, 62; T/t 1.2-10), one verified quasi-static
bisection (fresh cache, 2 workers, tol 1e-4) and then beadchain.search.direct.find_dstar_direct
from its final bracket: whether the bifurcation point was found and confirmed (thick at D_c - delta,
thin at D_c + delta, delta = 1% of the bracket), its difference from the bisection's D* against
that D*'s err, and from the dynamic converged reference against the reference's err plus delta.
Writes regimes_direct.csv and regimes_direct.md; resumes from the csv. ``--from-sweep`` takes the
pairs and their committed brackets, D* and err from a sweep's CSV instead (no new bisection; the
bisection columns are the sweep's, with its wall time), and has no dynamic references.
"""
import argparse
import csv
import os
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FIELDS = ["N", "t", "T", "ratio", "bisect_dstar", "bisect_err", "bisect_status", "bisect_wall_s", "direct_status",
          "direct_dstar", "direct_eps", "delta", "direct_minus_bisect", "within_bisect_err", "ref_dstar", "ref_err",
          "direct_minus_ref", "within_ref_err", "direct_wall_s", "parting_last", "parting_separation", "note"]


def pairs(Ns, extra):
    out = []
    for r in csv.DictReader(open(ROOT / "data" / "results" / "regimes.csv")):
        if int(r["N"]) in Ns:
            out.append((int(r["N"]), float(r["t"]), float(r["T"]), float(r["ref_dstar"]), float(r["ref_err"])))
    for e in extra:
        N, t, T = e.split(",")
        out.append((int(N), float(t), float(T), float("nan"), float("nan")))
    return out


def from_sweep(path):
    """(N, t, T, ref, ref_err, its DstarResult) of every finished row of a sweep's CSV."""
    from brackets import from_sweep as results

    return [(N, t, T, float("nan"), float("nan"), res) for (N, t, T), res in results(path).items()]


def one(N, t, T, ref, ref_err, workers, res=None):
    from beadchain.engine.approach import disk_cache
    from beadchain.search.direct import find_dstar_direct
    from beadchain.search.dstar import Pair, find_dstar

    pair = Pair(t, T, N)
    before = os.environ.get("BEADCHAIN_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["BEADCHAIN_CACHE"] = tmp
        try:
            with disk_cache(True):
                if res is None:
                    t0 = time.perf_counter()
                    res = find_dstar(pair, workers=workers, cache=Path(tmp) / "runs.jsonl")
                    wall = time.perf_counter() - t0
                else:
                    wall = res.wall_s
                d = find_dstar_direct(pair, res)
        finally:  # (the caller's cache folder, or none, again)
            if before is None:
                os.environ.pop("BEADCHAIN_CACHE", None)
            else:
                os.environ["BEADCHAIN_CACHE"] = before
    parting = d.parting or {}
    row = dict(N=N, t=t, T=T, ratio=round(T / t, 4), bisect_dstar=res.dstar, bisect_err=res.err,
               bisect_status=res.status, bisect_wall_s=round(wall, 2), direct_status=d.status, direct_dstar=d.dstar,
               direct_eps=d.eps, delta=d.delta, direct_minus_bisect=d.difference,
               within_bisect_err=None if d.dstar is None else abs(d.difference) <= res.err,
               ref_dstar=ref, ref_err=ref_err,
               direct_minus_ref=None if d.dstar is None or ref != ref else d.dstar - ref,
               within_ref_err=None if d.dstar is None or ref != ref else abs(d.dstar - ref) <= ref_err + d.delta,
               direct_wall_s=round(d.wall_s, 2), parting_last=parting.get("last"),
               parting_separation=parting.get("separation"), note=d.note if d.status != "confirmed" else "")
    return row


def report(rows, out: Path, source=None):
    conf = [r for r in rows if r["direct_status"] == "confirmed"]
    head = (f"The direct solve beside the bisection: {len(rows)} pairs, one verified bisection each (tol 1e-4, 2 workers, "
            f"fresh cache, {os.cpu_count()} cores), then the direct solve from its final bracket.") if source is None else (
            f"The direct solve from the committed brackets of {source} ({len(rows)} pairs; the bisection's wall time is "
            f"the sweep's), {os.cpu_count()} cores.")
    lines = [head, "",
             "| N | t | T | T/t | bisection D* (err) | direct | D_c | D_c - D* | within err | D_c - dynamic ref (err) | "
             "runs part after (states apart, t) | bisection s | direct s |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    def fmt(r, k, spec):
        return "" if r.get(k) in (None, "") else format(float(r[k]), spec)

    def parted(r):  # the last event the bracket's runs share, and how far apart their states are after it
        last = r.get("parting_last") or ""
        return f"{last} ({fmt(r, 'parting_separation', '.2g')})" if last else ""

    for r in rows:
        f = lambda k, spec, r=r: fmt(r, k, spec)  # noqa: E731
        ref = "" if r["direct_minus_ref"] in (None, "") else f"{float(r['direct_minus_ref']):+.2e} ({float(r['ref_err']):.1e})"
        lines.append(f"| {r['N']} | {float(r['t']):g} | {float(r['T']):g} | {float(r['ratio']):g} | "
                     f"{float(r['bisect_dstar']):.7f} ({float(r['bisect_err']):.1e}) | {r['direct_status']} | "
                     f"{f('direct_dstar', '.9f')} | {f('direct_minus_bisect', '+.2e')} | {r['within_bisect_err'] or ''} | "
                     f"{ref} | {parted(r)} | {float(r['bisect_wall_s']):.1f} | {float(r['direct_wall_s']):.1f} |")
    within = sum(1 for r in conf if str(r["within_bisect_err"]) == "True")
    within_ref = sum(1 for r in conf if str(r["within_ref_err"]) == "True")
    with_ref = sum(1 for r in conf if str(r["within_ref_err"]) in ("True", "False"))
    refs = f", within the dynamic reference's err + delta in {within_ref} of {with_ref}" if with_ref else ""
    lines += ["", f"Confirmed at {len(conf)} of {len(rows)} pairs (thick at D_c - delta, thin at D_c + delta, delta = 1% of "
                  f"the bracket); of those, D_c within the bisection's err in {within}{refs}. 'Runs part after': the "
                  "last event the bracket's two runs share (a step-off that continued, or a snap) and the largest "
                  "difference of their first stable states after it, in units of t."]
    for r in rows:
        if r["direct_status"] != "confirmed":
            lines.append(f"- N = {r['N']} ({float(r['t']):g}, {float(r['T']):g}): {r['direct_status']}: {r['note']}")
    (out / "regimes_direct.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, action="append", default=None)
    ap.add_argument("--extra", action="append", default=[], help="N,t,T of a pair outside the regime set")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--from-sweep", default=None, help="a sweep's CSV: its pairs and brackets, no new bisection")
    ap.add_argument("--out", default=str(HERE))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "regimes_direct.csv"
    done = {(int(r["N"]), float(r["t"]), float(r["T"])): r for r in csv.DictReader(open(path))} if path.exists() else {}
    rows = []
    todo = from_sweep(args.from_sweep) if args.from_sweep else [
        p + (None,) for p in pairs(args.N or [2, 4, 62], args.extra)]
    for N, t, T, ref, ref_err, res in todo:
        if (N, t, T) in done:
            rows.append(done[(N, t, T)])
            continue
        row = one(N, t, T, ref, ref_err, args.workers, res)
        print(row, flush=True)
        rows.append(row)
        with open(path, "a" if path.exists() else "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=FIELDS)
            if fh.tell() == 0:
                w.writeheader()
            w.writerow(row)
    report(rows, out, args.from_sweep)


if __name__ == "__main__":
    main()
