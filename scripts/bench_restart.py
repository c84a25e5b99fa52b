#!/usr/bin/env python
"""The restart candidate tried: a run at D' started from a run at a nearby D, against the plain run.

A D* search runs many D at one setting.  Up to where two nearby runs part (measured in
``scripts/restart_window.py``), the equilibrium path is unique and smooth in D, so a run at D'
might start from the state of a run at D at strain eps_r instead of from the shared approach
path: each beam moved rigidly by (D' - D) / 2 with its clamps (the state is kept relative to each
beam's centre line, as the approach path keeps it), its velocities kept.  The Hertz overlap then
changes by D' - D at once; the damping takes the kick.

For both ends of a case's final bracket and its mid-point (the D a bisection asks next), this
script makes the plain run (from the shared approach path, in full: no early decision) and runs
started at eps_r, a fraction f of the way from first contact to where the two plain end runs part
(``restart_window.py``'s criterion): from the other end's state moved rigidly ('rigid'), and, at
the mid-point, also from both ends' states interpolated linearly in D ('interpolated').  Each
source run is stopped at eps_r to one MD step.  It compares outcome and eps_s with the plain run's
and gives the steps each took after eps_r.  A restarted run reports its first contact at eps_r (it
starts touching); the push is on for its first MD step.

    python scripts/bench_restart.py --out data/results/bench_restart [--f 0.5 --f 0.8 ...]

Writes bench_restart.csv and bench_restart.md into --out.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from _csvrows import append_rows, read_rows
from _report import write_markdown
from restart_window import PART, difference, parting, run_end
# (N, t, T): the final bracket and settings of that pair's search in RECORDS (the first that holds it)
CASES = [(62, 0.02, 0.03), (62, 0.05, 0.1), (62, 0.015, 0.09), (4, 0.02, 0.025), (4, 0.01, 0.1), (2, 0.026, 0.072),
         (2, 0.015, 0.09)]
RECORDS = ["bench_dstar.jsonl", "n62_first_rate/bench_dstar.jsonl", "n62_new_pairs/bench_dstar.jsonl", "n62/bench_dstar.jsonl"]  # in bench_regimes/
FIELDS = ["N", "t", "T", "D", "end", "method", "f", "eps_part", "eps_r", "plain_outcome", "restart_outcome",
          "same_outcome", "plain_eps_snap", "restart_eps_snap", "d_eps_snap", "plain_steps_after_r", "plain_steps",
          "restart_steps", "plain_wall_s", "restart_wall_s"]


def _scene(N, t, T, D, proto):
    from beadchain.model.scene import Protocol, Scene
    return Scene(t=t, T=T, N=N, D=D, protocol=Protocol(**dict(proto, decide_early=False)))


def plain(args):
    """The plain run at D (from the shared approach path, in full): outcome, eps_c, eps_s, series."""
    N, t, T, D, proto = args
    return run_end((t, T, N, D, dict(proto, decide_early=False)))


def source_state(scene, eps_r: float):
    """The run at ``scene`` (from the shared approach path) stopped at eps_r, to one MD step:
    (eps, positions relative to each beam's centre line, velocities)."""
    from beadchain.engine.approach import approach_for
    from beadchain.engine.inputs import slow_window
    from beadchain.engine.numerics import resolve
    from beadchain.engine.protocols import driver_for

    num = resolve(scene)
    folder = Path(tempfile.mkdtemp(prefix="bench_restart_src_"))
    drv = driver_for(scene)(scene, folder, num, start=approach_for(scene).state_before(scene.D))
    try:
        touched = False
        while True:
            if touched:  # MD steps left to eps_r at the rate now driving the clamps
                slow = drv.switch_step is not None or not slow_window(scene, num)
                left = int((eps_r - drv.eps) / ((num.rate if slow else num.approach_rate) * num.dt))
                if left <= 0:
                    break
                drv.chunk = min(num.check_every_after, left)
            obs = drv.advance()
            if not touched and obs.contact:
                drv.touched(obs)
                touched = True
            if obs.state != 0:
                raise SystemExit(f"the source run at D = {scene.D} was decided before eps_r = {eps_r}")
        x, v = drv.positions(), drv.velocities()
        eps = drv.eps
    finally:
        drv.close()
        shutil.rmtree(folder, ignore_errors=True)
    per = scene.N + 3
    x = x.copy()
    x[:per, 0] += 0.5 * scene.D  # thin beam's centre line at -D/2, thick's at +D/2
    x[per:, 0] -= 0.5 * scene.D
    return eps, x, v


def interpolated_state(N, t, T, D, sources, eps_r, proto):
    """The state at D from the states of runs at the D in ``sources`` at eps_r: one source, moved
    rigidly (relative to the centre lines); two, interpolated linearly in D (relative positions
    and velocities, which are smooth in D before the runs part)."""
    states = [(Ds,) + source_state(_scene(N, t, T, Ds, proto), eps_r) for Ds in sources]
    if len(states) == 1:
        return states[0][1:]
    (Da, ea, ra, va), (Db, eb, rb, vb) = states
    w = (D - Da) / (Db - Da)
    return (ea + w * (eb - ea), ra + w * (rb - ra), va + w * (vb - va))


def restarted(args):
    """The run at D started from the source run's state at eps_r: outcome, eps_s, steps, wall."""
    from beadchain.engine.driver import SavedState
    from beadchain.engine.numerics import resolve
    from beadchain.engine.protocols import driver_for
    from beadchain.engine.result import snap_strain
    from beadchain.engine.runner import LammpsRunner

    N, t, T, D, D_src, eps_r, proto = args
    eps, rel, vel = interpolated_state(N, t, T, D, D_src if isinstance(D_src, tuple) else (D_src,), eps_r, proto)
    scene = _scene(N, t, T, D, proto)
    num = resolve(scene)
    folder = Path(tempfile.mkdtemp(prefix="bench_restart_run_"))
    drv = driver_for(scene)(scene, folder, num, start=SavedState(eps, rel, vel))
    try:
        start = time.perf_counter()
        outcome, eps_c = LammpsRunner()._loop(drv, num, start)
        wall = time.perf_counter() - start
        series = drv.series()
        steps = drv.steps
    finally:
        drv.close()
        shutil.rmtree(folder, ignore_errors=True)
    return dict(eps_r=eps, outcome=outcome, eps_snap=snap_strain(series, outcome, eps_c), steps=steps, wall_s=wall)


def eps_part(a: np.ndarray, b: np.ndarray) -> float:
    """Where two plain runs (their series) part for good: restart_window.py's criterion."""
    part = parting(difference(a, b))
    if part is None:
        raise SystemExit("the two end runs never part in the strains both sampled")
    return part


def _fill(cases):
    """Each case with its search's final bracket and settings (the first record that holds it)."""
    import json
    here = Path(__file__).resolve().parent.parent / "data" / "results" / "bench_regimes"
    recs = {}
    for name in RECORDS:
        for line in (here / name).read_text().splitlines():
            r = json.loads(line)
            recs.setdefault((r["N"], r["t"], r["T"]), r)
    out = []
    for N, t, T in cases:
        last = recs[(N, t, T)]["levels"][-1]
        proto = {k: last["protocol"][k] for k in ("rate_factor", "approach_rate_factor", "slow_from", "push", "imperfection")}
        out.append((N, t, T, last["lo"], last["hi"], proto))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/bench_restart")
    ap.add_argument("--f", type=float, action="append", default=None, help="[default: 0.5, 0.8, 0.95]")
    ap.add_argument("--N", type=int, action="append", default=None, help="only these N")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fs = args.f or [0.5, 0.8, 0.95]
    done = {(int(r["N"]), float(r["t"]), float(r["T"])) for r in read_rows(out / "bench_restart.csv")}
    from beadchain.engine.numerics import resolve

    ctx = get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1), mp_context=ctx) as ex:
        for N, t, T, lo, hi, proto in _fill(CASES):
            if (args.N and N not in args.N) or (N, t, T) in done:
                continue
            mid = 0.5 * (lo + hi)
            pl = dict(zip(("lo", "hi", "mid"), ex.map(plain, [(N, t, T, D, proto) for D in (lo, hi, mid)])))
            a, b = (np.asarray(pl[e]["series"]) for e in ("lo", "hi"))
            c = max(pl["lo"]["eps_contact"], pl["hi"]["eps_contact"])
            part = eps_part(a, b)
            jobs = []  # (end, method, f, restarted's arguments)
            for f in fs:
                eps_r = c + f * (part - c)
                jobs += [("lo", "rigid from hi", f, (N, t, T, lo, hi, eps_r, proto)),
                         ("hi", "rigid from lo", f, (N, t, T, hi, lo, eps_r, proto))]
                if f < 0.9:  # the mid-point, as a bisection asks for it: from either end, or from both
                    jobs += [("mid", "rigid from lo", f, (N, t, T, mid, lo, eps_r, proto)),
                             ("mid", "rigid from hi", f, (N, t, T, mid, hi, eps_r, proto)),
                             ("mid", "interpolated", f, (N, t, T, mid, (lo, hi), eps_r, proto))]
            results = list(ex.map(restarted, [j[3] for j in jobs]))
            rows = []
            for (end, method, f, job), r in zip(jobs, results):
                p = pl[end]
                s = np.asarray(p["series"])
                nm = resolve(_scene(N, t, T, job[3], proto))
                after = max(0, int(math.ceil((s[-1, 0] - r["eps_r"]) / (nm.rate * nm.dt))))
                rows.append(dict(N=N, t=t, T=T, D=job[3], end=end, method=method, f=f, eps_part=part, eps_r=r["eps_r"],
                                 plain_outcome=p["outcome"], restart_outcome=r["outcome"],
                                 same_outcome=p["outcome"] == r["outcome"], plain_eps_snap=p["eps_snap"],
                                 restart_eps_snap=r["eps_snap"],
                                 d_eps_snap=None if p["eps_snap"] is None or r["eps_snap"] is None
                                 else r["eps_snap"] - p["eps_snap"],
                                 plain_steps_after_r=after, plain_steps=p["steps"], restart_steps=r["steps"],
                                 plain_wall_s=p["wall_s"], restart_wall_s=r["wall_s"]))
                print(rows[-1], flush=True)
            append_rows(out / "bench_restart.csv", FIELDS, rows)
    report(out)


def report(out: Path):
    rows = read_rows(out / "bench_restart.csv")
    lines = ["# A run restarted from a nearby D's state against the plain run (`scripts/bench_restart.py`)", "",
             "Both ends of a final bracket and its mid-point: the plain run (from the shared approach path, in full, "
             "no early decision), and the same D started at eps_r = eps_c + f (eps_part - eps_c) from another D's "
             "run: 'rigid': one run's state, each beam moved with its clamps by the difference of D / 2, velocities "
             "kept; 'interpolated': the two ends' states, linear in D (positions relative to the centre lines, and "
             f"velocities). eps_part: where the two plain end runs part for good (a mean deflection apart by more "
             f"than {PART:g} of the thin beam's to the end). Steps: the plain run's from eps_r to its end, the "
             "restarted run's (its own, from eps_r).", "",
             "| N | (t, T) | D | method | f | eps_r | plain | restarted | eps_s plain | restarted - plain | "
             "plain steps after eps_r | restarted steps |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        g = lambda k, s=".6g": "" if r[k] in ("", None) else format(float(r[k]), s)
        lines.append(f"| {r['N']} | ({float(r['t']):g}, {float(r['T']):g}) | {r['end']} {g('D', '.7g')} | "
                     f"{r['method']} | {g('f', 'g')} | {g('eps_r', '.6f')} | {r['plain_outcome']} | "
                     f"{r['restart_outcome']}{'' if r['same_outcome'] == 'True' else ' **(differs)**'} | "
                     f"{g('plain_eps_snap', '.7f')} | {g('d_eps_snap', '.2e')} | {r['plain_steps_after_r']} | "
                     f"{r['restart_steps']} |")
    write_markdown(out / "bench_restart.md", lines)


if __name__ == "__main__":
    main()
