#!/usr/bin/env python
"""The direct solve at large N, from a given bracket (no bisection): the N-convergence beyond reach
of a verified search.

    python benchmarks/direct/nconv_direct.py --case 512,0.02,0.06,0.122557,0.122803 [--case ...]

Each case is N, t, T and a bracket lo, hi whose runs give thick and thin at the default quasi-static
settings (a first round of a search, or D* -+ err of a finished one). The direct solve
(beadchain.search.direct) runs both ends, solves for the bifurcation point from their dips and
confirms it by runs at D_c -+ 1% of the bracket. The bisection's checks of the settings (strain
step / 4, Newton / 10, ...) are not run: a confirmed D_c is located to -+ delta at the default
settings only. Appends to nconv_direct.jsonl and writes nconv_direct.md.
"""
import argparse
import json
import os
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", required=True, help="N,t,T,lo,hi")
    ap.add_argument("--out", default=str(HERE))
    args = ap.parse_args()
    import beadchain as bc
    from brackets import given

    out = Path(args.out)
    log = out / "nconv_direct.jsonl"
    for case in args.case:
        N, t, T, lo, hi = case.split(",")
        N, t, T, lo, hi = int(N), float(t), float(T), float(lo), float(hi)
        pair = bc.Pair(t, T, N)
        res = given(N, t, T, lo, hi)
        t0 = time.perf_counter()
        d = bc.find_dstar_direct(pair, res, progress=lambda m: print(m, flush=True))
        row = dict(N=N, t=t, T=T, lo=lo, hi=hi, wall_s=round(time.perf_counter() - t0, 1), cores=os.cpu_count(),
                   **{k: v for k, v in d.to_dict().items() if k not in ("bisection_dstar", "bisection_err", "difference", "wall_s")})
        print(json.dumps(row), flush=True)
        with open(log, "a") as fh:
            fh.write(json.dumps(row) + "\n")
    rows = [json.loads(x) for x in open(log)]
    lines = ["The direct solve from a given bracket, default quasi-static settings (the bisection's checks of them not run); "
             "one process.", "",
             "| N | t | T | bracket | status | D_c | eps | outcomes at D_c -+ delta | delta | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        dc = "" if r["dstar"] is None else f"{r['dstar']:.8f}"
        ec = "" if r["eps"] is None else f"{r['eps']:.6g}"
        lines.append(f"| {r['N']} | {r['t']:g} | {r['T']:g} | [{r['lo']:.7g}, {r['hi']:.7g}] | {r['status']} | {dc} | {ec} | "
                     f"{r['below'] or ''} / {r['above'] or ''} | {r['delta']:.2g} | {r['wall_s']:.0f} |")
    (out / "nconv_direct.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
