#!/usr/bin/env python
"""The quasi-static protocol's minimiser at N = 62: outcome and cost of FIRE, CG and HFTN.

    python scripts/bench_qs_minimiser.py [--case 62,0.04,0.06] [--D 0.1472 --D 0.1474] \
        [--style fire --style cg --style hftn] --out data/results/bench_qs_minimiser

Each (minimiser, D) is one quasi-static run (``beadchain run --protocol quasistatic``, default
settings) in its own process, two at a time.  The template's minimiser is FIRE; for the others
the run's LAMMPS instance is given ``min_style <style>`` before its first minimisation (this
script's own driver subclass: the package has no such option).  Pick D on both sides of a
converged reference to see which minimisers follow the pair past its snap to the right side.

Writes bench_qs_minimiser.csv and .md into --out.
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _report import write_markdown

FIELDS = ["style", "N", "t", "T", "D", "outcome", "eps_c", "eps_s", "strain_steps", "iterations", "above_tol", "at_cap",
          "largest_fnorm_over_tol", "wall_s"]


def one(style: str, N: int, t: float, T: float, D: float) -> dict:
    import beadchain as bc
    from beadchain.engine import protocols
    from beadchain.engine.quasistatic import QuasiStaticDriver
    from beadchain.engine.runner import LammpsRunner

    counts = dict(iterations=0)

    class Driver(QuasiStaticDriver):
        def relax(self):
            if style != "fire" and not getattr(self, "_styled", False):
                self.lmp.command(f"min_style {style}")
                self._styled = True
            before = self.lmp.get_thermo("step")
            super().relax()
            counts["iterations"] += int(self.lmp.get_thermo("step") - before)

    protocols.DRIVERS["quasistatic"] = Driver
    scene = bc.Scene(t=t, T=T, N=N, D=D, protocol=bc.Protocol(protocol="quasistatic"))
    start = time.perf_counter()
    r = LammpsRunner().run(scene)
    return dict(style=style, N=N, t=t, T=T, D=D, outcome=r.outcome, eps_c=r.eps_contact, eps_s=r.eps_snap,
                strain_steps=r.steps, iterations=counts["iterations"],
                above_tol=r.diagnostics["minimisations_above_tol"], at_cap=r.diagnostics["minimisations_at_cap"],
                largest_fnorm_over_tol=r.diagnostics["largest_fnorm_over_tol"], wall_s=time.perf_counter() - start)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", default="62,0.04,0.06", metavar="N,t,T")
    ap.add_argument("--D", type=float, action="append", default=None)
    ap.add_argument("--style", action="append", default=None, choices=["fire", "cg", "hftn", "sd"])
    ap.add_argument("--ref", default="0.147308 +- 6.8e-5 (data/results/regimes.csv)",
                    help="the converged reference to state beside the table")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/bench_qs_minimiser")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    N, t, T = args.case.split(",")
    jobs = [(s, int(N), float(t), float(T), D) for s in (args.style or ["fire", "cg", "hftn"])
            for D in (args.D or [0.1472, 0.1474])]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, *zip(*jobs)))
    with open(out / "bench_qs_minimiser.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    lines = [f"# Quasi-static runs at N = {N} ({t}, {T}) by minimiser (`scripts/bench_qs_minimiser.py`)", "",
             f"Default settings (push 3e-4, imperfection 1e-4, force tolerance 1e-7 of the push on one thin node); "
             f"{args.workers} runs at a time on this machine. Converged reference D*: {args.ref}.", "",
             "above tol: minimisations that ended above the force tolerance (for any reason); at cap: those that "
             "stopped at the iteration cap (100,000); largest force / tol: the largest force 2-norm over the "
             "tolerance they left (RunResult.diagnostics).", "",
             "| minimiser | D | outcome | eps_c | eps_s | strain steps | minimiser iterations | above tol | at cap | "
             "largest force / tol | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = lambda v: "-" if v is None else f"{v:.6g}"  # noqa: E731
        lines.append(f"| {r['style']} | {r['D']:g} | {r['outcome']} | {f(r['eps_c'])} | {f(r['eps_s'])} | "
                     f"{r['strain_steps']} | {r['iterations']} | {r['above_tol']} | {r['at_cap']} | {r['largest_fnorm_over_tol']:.3g} | "
                     f"{r['wall_s']:.0f} |")
    write_markdown(out / "bench_qs_minimiser.md", lines)
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
