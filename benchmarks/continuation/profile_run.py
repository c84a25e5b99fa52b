#!/usr/bin/env python
"""Where one quasi-static run's time goes: force calls, Hessians, factorisations and eigenvalues,
the snaps' LAMMPS dynamics, the rest.

    python benchmarks/continuation/profile_run.py [--t 0.02 --T 0.03 --N 62 --D 0.0735644] [--repeat 3]

Each part is timed inclusively in one process, the approach path (and the force engine's copies of
the pair) made before the clock starts; median of --repeat runs. Writes profile.md.
"""
import argparse
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent


def one(scene, num):
    from beadchain.engine import continuation as C

    folder = tempfile.TemporaryDirectory(prefix="bc-profile-")  # removed as the run closes
    run = C.ContinuationRun(scene, Path(folder.name), num)
    run.path.extend(scene.D * 1.5)
    parts = defaultdict(float)
    ff = run.ff

    def timed(name, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                parts[name] += time.perf_counter() - t0
        return wrapper

    eigen = "eigenvalues (events, saddle-free steps)"
    wrapped = [(ff, "forces", "force calls (LAMMPS run 1 on the scene, positions in and forces out)"),
               (ff, "hessian", "Hessians (coloured central differences, their states batched in copies of the pair)"),
               (C.Stiffness, "__init__", "factorisations (Cholesky or LU)"), (C.Stiffness, "solve", "solves"),
               (C.scipy.linalg, "eigh", eigen), (C.scipy.linalg, "eigvalsh", eigen),
               (C.band.Band, "eigenpairs", eigen), (C.band.Band, "lowest", eigen),
               (run, "snap", "snaps (all of them: dynamics, implicit steps, settling checks)"),
               (run, "glide", "the snaps' implicit steps (TR-BDF2, their Hessians and solves included)")]
    originals = [(obj, attr, getattr(obj, attr)) for obj, attr, _ in wrapped]
    for obj, attr, name in wrapped:
        setattr(obj, attr, timed(name, getattr(obj, attr)))
    lmp = ff.lmp
    command = lmp.command
    md = timed("the snaps' damped dynamics (LAMMPS runs of 10 MD steps or more)", command)

    def dispatch(cmd):  # (the force calls are runs of 1 step and set-ups of 0)
        words = cmd.split()
        return md(cmd) if len(words) > 1 and words[0] == "run" and int(words[1]) >= 10 else command(cmd)

    lmp.command = dispatch
    originals.append((lmp, "command", command))
    try:
        t0 = time.perf_counter()
        outcome, _ = run.run()
        total = time.perf_counter() - t0
    finally:
        for obj, attr, fn in originals:  # (the modules and classes are shared with the next repeat)
            setattr(obj, attr, fn)
    diag = run.diagnostics()
    run.close()
    folder.cleanup()
    return outcome, total, dict(parts), diag


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t", type=float, default=0.02)
    ap.add_argument("--T", type=float, default=0.03)
    ap.add_argument("--N", type=int, default=62)
    ap.add_argument("--D", type=float, default=0.0735644)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(HERE / "profile.md"))
    args = ap.parse_args()
    import os

    import beadchain as bc
    from beadchain.engine.numerics import resolve

    scene = bc.Scene(args.t, args.T, args.N, args.D, protocol=bc.Protocol(protocol="quasistatic"))
    num = resolve(scene)
    results = []
    for _ in range(args.repeat):
        results.append(one(scene, num))
    outcome, _, _, diag = results[-1]
    totals = [r[1] for r in results]
    names = sorted({k for r in results for k in r[2]}, key=lambda k: -statistics.median(r[2].get(k, 0.0) for r in results))
    lines = [f"N = {args.N} ({args.t:g}, {args.T:g}), D = {args.D:g}: outcome {outcome}; median of {args.repeat} runs, "
             f"{os.cpu_count()} cores, one process. {diag['strain_steps']} strain steps, {diag['force_calls']} states "
             f"evaluated (those of the Hessians in {diag['copies_calls']} LAMMPS calls), "
             f"{diag['hessians']} Hessians, {diag['newton_iterations']} Newton iterations, {len(diag['events'])} losses of "
             f"stability ({sum(e['kind'] == 'snap' for e in diag['events'])} snaps, {diag['snap_md_steps']} MD steps).", "",
             "| part (inclusive) | seconds | share of the run |", "|---|---|---|",
             f"| the whole run | {statistics.median(totals):.3f} | 100% |"]
    for k in names:
        v = statistics.median(r[2].get(k, 0.0) for r in results)
        lines.append(f"| {k} | {v:.3f} | {100 * v / statistics.median(totals):.0f}% |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
