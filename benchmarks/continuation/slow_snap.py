#!/usr/bin/env python
"""A slow snap with and without its shortcuts: the linear start crossed in closed form
(ContinuationRun.leap) and the creep crossed by implicit steps (ContinuationRun.glide).

    python benchmarks/continuation/slow_snap.py [--t 0.01 --T 0.1 --N 62] [--D 0.171954 --D 0.171996] [--repeat 1]
    python benchmarks/continuation/slow_snap.py --D 0.171996 --step-off 40 --out slow_snap_step_off.md

For each D three quasi-static runs, alternating, in one process (the approach path computed before
the clock starts): with both shortcuts (the default), with the implicit steps alone, and by the
dynamics alone: outcome, the strains of the continued losses of stability and of the deciding
snap, MD steps, time crossed in closed form and by implicit steps, and wall time. Writes slow_snap.md. ``--step-off`` sets how many check_strain past a located loss of
stability the snap starts (the engine's STEP_OFF, 10): an investigation, not a setting.
"""
import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


MODES = {"leap and implicit steps": (True, True), "implicit steps": (False, True), "dynamics alone": (False, False)}


def one(scene, num, mode):
    from beadchain.engine.continuation import ContinuationRun

    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), num)
        run.leaping, run.gliding = MODES[mode]
        run.path.extend(1.5 * scene.D)
        try:
            t0 = time.perf_counter()
            outcome, _ = run.run()
            return outcome, time.perf_counter() - t0, run.diagnostics()
        finally:
            run.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t", type=float, default=0.01)
    ap.add_argument("--T", type=float, default=0.1)
    ap.add_argument("--N", type=int, default=62)
    ap.add_argument("--D", type=float, action="append", default=None)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--step-off", type=int, default=None)
    ap.add_argument("--out", default=str(HERE / "slow_snap.md"))
    args = ap.parse_args()
    import beadchain as bc
    from beadchain.engine import continuation

    if args.step_off is not None:
        continuation.STEP_OFF = args.step_off
    from beadchain.engine.numerics import resolve

    lines = [f"N = {args.N} ({args.t:g}, {args.T:g}): one quasi-static run per row, the three kinds alternating, "
             f"median wall of {args.repeat}, {os.cpu_count()} cores, one process; snaps start "
             f"{continuation.STEP_OFF} check_strain past each located loss of stability.", "",
             "| D | snap by | outcome | continued at | deciding snap at | snap MD steps | leapt (MD steps) | "
             "implicit (MD steps) | wall s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for D in args.D or [0.171954, 0.171996]:
        scene = bc.Scene(args.t, args.T, args.N, D, protocol=bc.Protocol(protocol="quasistatic"))
        num = resolve(scene)
        res = {mode: [] for mode in MODES}
        for _ in range(args.repeat):
            for mode in MODES:
                res[mode].append(one(scene, num, mode))
        for mode in MODES:
            outcome, _, d = res[mode][-1]
            wall = statistics.median(r[1] for r in res[mode])
            cont = ", ".join(f"{e['eps']:.6f}" for e in d["events"] if e["kind"] == "continued")
            last = d["events"][-1]
            lines.append(f"| {D:g} | {mode} | {outcome} | {cont} | {last['eps']:.6f} ({last['kind']}) | "
                         f"{d['snap_md_steps']} | {d['snap_leapt_steps']} | {d['snap_glided_steps']} | {wall:.1f} |")
        print("\n".join(lines[-3:]), flush=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
