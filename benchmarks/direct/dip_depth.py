#!/usr/bin/env python
"""How deep the smallest eigenvalue dips near D*, against |D - D_c|: the imperfect bifurcation.

    python benchmarks/direct/dip_depth.py [--t 0.02 --T 0.04 --N 2] [--eps-from 0.003 --eps-to 0.0046]

The direct solve (beadchain.search.direct) for the pair's D_c, then one quasi-static run at each
of seven D on both sides: the smallest eigenvalue of the Hessian at the run's accepted states in
the strain window, its smallest value there (the dip; sampled at the accepted steps, so an upper
bound), and the fit dip = A |D - D_c|^(2/3), with a free exponent beside it. Writes dip_depth.md.
"""
import argparse
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def dip(t, T, N, D, lo, hi):
    import beadchain as bc
    from beadchain.engine.continuation import ContinuationRun
    from beadchain.engine.numerics import resolve

    scene = bc.Scene(t, T, N, D, protocol=bc.Protocol(protocol="quasistatic"))
    states = []
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), resolve(scene))
        run.on_state = lambda eps, q, K: states.append((eps, K.lowest())) if lo < eps < hi else None
        try:
            outcome, _ = run.run()
        finally:
            run.close()
    return outcome, min(states, key=lambda s: s[1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t", type=float, default=0.02)
    ap.add_argument("--T", type=float, default=0.04)
    ap.add_argument("--N", type=int, default=2)
    ap.add_argument("--eps-from", type=float, default=0.003)
    ap.add_argument("--eps-to", type=float, default=0.0046)
    ap.add_argument("--out", default=str(HERE / "dip_depth.md"))
    args = ap.parse_args()
    import beadchain as bc

    pair = bc.Pair(args.t, args.T, args.N)
    with tempfile.TemporaryDirectory() as tmp:
        res = bc.find_dstar(pair, verify=False, cache=Path(tmp) / "runs.jsonl")
    d = bc.find_dstar_direct(pair, res)
    if d.status != "confirmed":
        raise SystemExit(f"the direct solve was not confirmed here ({d.status}: {d.note})")
    Dc = d.dstar
    offsets = [-1.1e-4, -6e-5, -4e-5, 8e-6, 4e-5, 1.9e-4, 5.9e-4]
    rows = []
    for off in offsets:
        outcome, (eps, lam) = dip(args.t, args.T, args.N, Dc + off, args.eps_from, args.eps_to)
        rows.append((off, outcome, eps, lam))
        print(f"D_c {off:+.1e}: {outcome}, dip {lam:.3e} at eps = {eps:.6g}", flush=True)
    x = np.abs(np.array([r[0] for r in rows])) ** (2.0 / 3.0)
    lam = np.array([r[3] for r in rows])
    A = float(np.sum(x * lam) / np.sum(x * x))
    free = float(np.polyfit(np.log(np.abs([r[0] for r in rows])), np.log(lam), 1)[0])
    lines = [f"N = {args.N} ({args.t:g}, {args.T:g}): D_c = {Dc:.10g} (direct, confirmed), the smallest eigenvalue's dip "
             f"in eps ({args.eps_from:g}, {args.eps_to:g}) of one quasi-static run per D.", "",
             "| D - D_c | outcome | dip at eps | dip | A \\|D - D_c\\|^(2/3) | ratio |", "|---|---|---|---|---|---|"]
    for (off, outcome, eps, lm), xx in zip(rows, x):
        lines.append(f"| {off:+.1e} | {outcome} | {eps:.6g} | {lm:.3e} | {A * xx:.3e} | {lm / (A * xx):.3f} |")
    worst = float(np.max(np.abs(lam / (A * x) - 1.0)))
    lines += ["", f"A = {A:.4g}; every dip within {100 * worst:.1f}% of A |D - D_c|^(2/3); a free fit gives the exponent "
                  f"{free:.3f}. Below D_c the path goes on to the thick beam's snap, above it to the thin beam's."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines[-len(rows) - 3:]))


if __name__ == "__main__":
    main()
