#!/usr/bin/env python
"""How much of a check run could a restart from a nearby D's state skip?  Measured at a bracket.

The candidate: a run at D' starts from the saved state of a run at a nearby D (same settings)
just below where the two part, instead of from the shared approach path (moving the clamps by
(D' - D) / 2 and relaxing briefly).  Up to the instability the equilibrium path is unique and
smooth in D, so the two runs differ by a response linear in D' - D; from where they part, each
run's own dynamics decide it and must be simulated.

For one search's final bracket [lo, hi] (from a ``bench_dstar.py`` record) at its final
settings or at one check's settings (``--setting push|rate|imperfection``, moved as the search's
checks move it), this script runs both ends side by side as the search runs them (its rate window,
thin side decided early), records both runs' series (the mean deflection of each beam against strain), and
finds ``eps_part``: the sample from which on the two runs' mean deflections, thin or thick,
differ by more than PART of the thin beam's mean deflection to the end (:func:`parting`).  That is late: a restart at
eps_part would start from a state already off by as much, so the fraction of each run's MD
steps after eps_part is an optimistic bound on what a restarted run must still simulate.

    python scripts/restart_window.py --record data/results/bench_regimes/n62_t10/bench_dstar.jsonl \
        --N 62 --pair 0.01,0.1 --setting rate --out data/results/restart_window

Appends a row per case to restart_window.csv (one case is not run twice), keeps each pair of
series (series_<case>.csv), and writes restart_window.md and restart_window.png from all rows.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import time
from dataclasses import asdict
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from _csvrows import append_rows, read_rows
from _report import pyplot, write_markdown

PART = 0.01  # the runs have parted once a mean deflection differs by this much of the thin beam's
FIELDS = ["N", "t", "T", "setting", "rate_factor", "approach_rate_factor", "slow_from", "push", "imperfection",
          "lo", "hi", "width", "outcome_lo", "outcome_hi", "eps_contact_lo", "eps_contact_hi", "eps_snap_lo",
          "eps_part", "eps_end_lo", "eps_end_hi", "steps_lo", "steps_hi", "wall_lo_s", "wall_hi_s",
          "slow_lo", "slow_hi", "after_part_lo", "after_part_hi", "restart_saves_s", "cores"]


def _record(path: Path, N: int, t: float, T: float) -> dict:
    for line in Path(path).read_text().splitlines():
        r = json.loads(line)
        if (r["N"], r["t"], r["T"]) == (N, t, T):
            return r  # a benchmark's repeats: its first search
    raise SystemExit(f"--record {path}: no search of N = {N} ({t}, {T}) in it")


def run_end(args):
    """One run (t, T, N, D, protocol fields) from the shared approach path: outcome, eps_c, eps_s,
    steps, wall time, the fraction of its steps at the rate after contact, and its series."""
    from beadchain.engine.numerics import resolve
    from beadchain.engine.runner import LammpsRunner
    from beadchain.model.scene import Protocol, Scene

    t, T, N, D, proto = args
    scene = Scene(t=t, T=T, N=N, D=D, protocol=Protocol(**proto))
    start = time.perf_counter()
    res = LammpsRunner(reuse_approach=True).run(scene)
    wall = time.perf_counter() - start
    series = np.asarray(res.series).reshape(-1, 5)
    num = resolve(scene)
    end = float(series[-1, 0]) if len(series) else res.eps_contact
    slow_start = res.eps_contact if scene.protocol.slow_from is None else max(res.eps_contact, scene.protocol.slow_from)
    slow_steps = max(0.0, (end - slow_start) / (num.rate * num.dt))  # the steps at the rate after contact
    return dict(outcome=res.outcome, eps_contact=res.eps_contact, eps_snap=res.eps_snap, steps=res.steps, wall_s=wall,
                every=num.check_every_after, slow=min(1.0, slow_steps / res.steps), series=series.tolist())


def on_strains(a: np.ndarray, b: np.ndarray) -> tuple:
    """``a``'s samples within the strains both runs sampled, and ``b`` interpolated onto their
    strains (the two grids differ where the slow rate starts at each run's own contact)."""
    if len(a) == 0 or len(b) == 0:
        return a[:0], b[:0]
    keep = (a[:, 0] >= b[0, 0]) & (a[:, 0] <= b[-1, 0])
    a = a[keep]
    bi = np.column_stack([a[:, 0]] + [np.interp(a[:, 0], b[:, 0], b[:, j]) for j in range(1, b.shape[1])])
    return a, bi


def parting(s: np.ndarray):
    """Where two runs parted for good, from their stored difference series ``s`` (columns eps,
    thin lo - hi, thick lo - hi, thin lo, on common strains): the first sample from which on their
    mean deflections, thin or thick, differ by more than PART of the thin beam's at every sample to
    the end (a difference that comes and goes, as at first contact, where one run has touched and
    the other not yet, is passed over).  None: not apart at the last common sample."""
    if len(s) == 0:
        return None
    scale = PART * np.abs(s[:, 3])
    apart = (np.abs(s[:, 1]) > scale) | (np.abs(s[:, 2]) > scale)
    if not apart[-1]:
        return None
    close = np.nonzero(~apart)[0]
    return float(s[0 if len(close) == 0 else close[-1] + 1, 0])


def difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Two runs' series (columns eps, dthin, dthick, ...) as the difference series that
    :func:`parting` reads, on ``a``'s strains within both (:func:`on_strains`): columns eps,
    thin a - b, thick a - b, thin a."""
    ca, cb = on_strains(a, b)
    if len(ca) == 0:
        return np.zeros((0, 4))
    return np.column_stack([ca[:, 0], ca[:, 1] - cb[:, 1], ca[:, 2] - cb[:, 2], ca[:, 1]])


def derive(row: dict, s: np.ndarray) -> dict:
    """The columns measured from the stored series: eps_part, the fraction of each end's MD steps
    after it (at the rate after contact, one step per rate x dt of strain), and what a restart of
    the dearer end from the cheaper end's state at eps_part would save of its wall time."""
    from beadchain.engine.numerics import resolve
    from beadchain.model.scene import Protocol, Scene

    val = lambda k: None if row.get(k) in (None, "") else float(row[k])
    p = Protocol(rate_factor=val("rate_factor"), approach_rate_factor=val("approach_rate_factor"),
                 slow_from=val("slow_from"), push=val("push"), imperfection=val("imperfection"), decide_early=True)
    num = resolve(Scene(t=val("t"), T=val("T"), N=int(row["N"]), D=val("lo"), protocol=p))
    eps_part = parting(s)
    out = dict(eps_part=eps_part)
    for end in ("lo", "hi"):
        after = 0.0 if eps_part is None else (val(f"eps_end_{end}") - eps_part) / (num.rate * num.dt) / val(f"steps_{end}")
        out[f"after_part_{end}"] = min(1.0, max(0.0, after))
    second = "hi" if val("wall_lo_s") <= val("wall_hi_s") else "lo"
    out["restart_saves_s"] = (1.0 - out[f"after_part_{second}"]) * val(f"wall_{second}_s")
    return out


def measure(rec: dict, setting: str, cores: int) -> tuple:
    from beadchain.engine.numerics import resolve
    from beadchain.model.scene import Protocol, Scene
    from beadchain.search.convergence import _moved

    last = rec["levels"][-1]
    p = Protocol(**last["protocol"])
    if setting != "final":
        probe = Scene(t=rec["t"], T=rec["T"], N=rec["N"], D=last["lo"], protocol=p)
        p = _moved(p, setting, resolve(probe).check_strain)
    p = p.replace(decide_early=True)  # as the search runs them
    proto = asdict(p)
    jobs = [(rec["t"], rec["T"], rec["N"], D, proto) for D in (last["lo"], last["hi"])]
    with ProcessPoolExecutor(max_workers=min(2, cores), mp_context=get_context("spawn")) as ex:
        lo, hi = list(ex.map(run_end, jobs))
    a, b = np.asarray(lo["series"]).reshape(-1, 5), np.asarray(hi["series"]).reshape(-1, 5)
    diff = difference(a, b)
    row = dict(N=rec["N"], t=rec["t"], T=rec["T"], setting=setting, rate_factor=p.rate_factor,
               approach_rate_factor=p.approach_rate_factor, slow_from=p.slow_from, push=p.push,
               imperfection=p.imperfection, lo=last["lo"], hi=last["hi"], width=last["hi"] - last["lo"],
               outcome_lo=lo["outcome"], outcome_hi=hi["outcome"], eps_contact_lo=lo["eps_contact"],
               eps_contact_hi=hi["eps_contact"], eps_snap_lo=lo["eps_snap"],
               eps_end_lo=float(a[-1, 0]) if len(a) else None, eps_end_hi=float(b[-1, 0]) if len(b) else None,
               steps_lo=lo["steps"], steps_hi=hi["steps"], wall_lo_s=lo["wall_s"], wall_hi_s=hi["wall_s"],
               slow_lo=lo["slow"], slow_hi=hi["slow"], cores=cores)
    row.update(derive(row, diff))
    return row, diff


def report(out: Path):
    rows = read_rows(out / "restart_window.csv")
    if not rows:
        return
    for r in rows:  # the measured columns again from the stored series (the criterion may have changed)
        r.update(derive(r, _series(out, r)))
    with open(out / "restart_window.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows({k: r.get(k) for k in FIELDS} for r in rows)
    lines = ["# A restart from a nearby D's state: what it could skip (`scripts/restart_window.py`)", "",
             f"Both ends of a search's final bracket, at its final settings or at one check's, run side by side "
             f"(as the search runs them: its rate window, thin side decided early). eps_part: the sample "
             f"from which on the two runs' mean deflections differ by more than {PART:g} of the thin beam's, to the end "
             f"(a difference that comes and goes at first contact, where one has touched and the other not yet, is passed over). 'after part': "
             f"the fraction of the run's MD steps after eps_part, an optimistic bound on what a run restarted from "
             f"the other end's state must still simulate. 'at the slow rate': the fraction of its steps at the rate after contact (from the later of contact and the window's start); the rest, from the shared approach through the window, a rate check shares with the run at the search's own settings. Even a perfect restart leaves one end of each setting to "
             f"run in full (no run at those settings exists before it).", "",
             "| N | (t, T) | setting | rate_factor | bracket | outcomes | eps_c | eps_part | end of runs (lo, hi) "
             "| wall lo, hi s | at the slow rate lo, hi | after part lo, hi | a restart of the second saves s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = lambda k, s=".4g": "" if r[k] in (None, "") else format(float(r[k]), s)
        lines.append(f"| {r['N']} | ({float(r['t']):g}, {float(r['T']):g}) | {r['setting']} | {f('rate_factor')} | "
                     f"[{f('lo', '.7g')}, {f('hi', '.7g')}] | {r['outcome_lo']}, {r['outcome_hi']} | "
                     f"{f('eps_contact_lo', '.6f')} | {f('eps_part', '.6f')} | {f('eps_end_lo', '.6f')}, "
                     f"{f('eps_end_hi', '.6f')} | {f('wall_lo_s', '.1f')}, {f('wall_hi_s', '.1f')} | "
                     f"{f('slow_lo', '.2f')}, {f('slow_hi', '.2f')} | "
                     f"{f('after_part_lo', '.2f')}, {f('after_part_hi', '.2f')} | {f('restart_saves_s', '.1f')} |")
    write_markdown(out / "restart_window.md", lines)
    plt = pyplot()
    cols = min(4, len(rows))
    nrows = -(-len(rows) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False)
    for ax in axes.flat[len(rows):]:
        ax.set_visible(False)
    for ax, r in zip(axes.flat, rows):
        s = _series(out, r)
        if len(s) == 0:
            continue
        ax.semilogy(s[:, 0], np.abs(s[:, 1]) + 1e-18, label="|thin lo - thin hi|")
        ax.semilogy(s[:, 0], np.abs(s[:, 2]) + 1e-18, label="|thick lo - thick hi|")
        ax.semilogy(s[:, 0], PART * np.abs(s[:, 3]), "k--", lw=0.8, label=f"{PART:g} x thin deflection")
        if r["eps_part"] not in (None, ""):
            ax.axvline(float(r["eps_part"]), color="grey", lw=0.8)
        c = float(r["eps_contact_lo"])
        ax.set_xlim(c - 0.15 * (s[-1, 0] - c), s[-1, 0])  # from just before first contact (identical before it)
        ax.set_title(f"N = {r['N']} ({float(r['t']):g}, {float(r['T']):g}) {r['setting']}", fontsize=9)
        ax.set_xlabel("strain")
    for row in axes:
        row[0].set_ylabel("difference of mean deflection")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "restart_window.png", dpi=120)


def _series(out: Path, r) -> np.ndarray:
    path = out / f"series_{_case(r)}.csv"
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2) if path.exists() else np.zeros((0, 4))


def _case(r) -> str:
    return f"N{r['N']}_t{float(r['t']):g}_T{float(r['T']):g}_{r['setting']}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--record", action="append", default=[], help="a bench_dstar.py jsonl holding the search (repeat)")
    ap.add_argument("--N", type=int, default=62)
    ap.add_argument("--pair", action="append", default=[], help="t,T (repeat)")
    ap.add_argument("--setting", default="rate", choices=["final", "push", "rate", "imperfection"])
    ap.add_argument("--out", default="results/restart_window")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    done = {(int(r["N"]), float(r["t"]), float(r["T"]), r["setting"]) for r in read_rows(out / "restart_window.csv")}
    if not args.report_only:
        for pair in args.pair:
            t, T = (float(v) for v in pair.split(","))
            if (args.N, t, T, args.setting) in done:
                continue
            rec = None
            for path in reversed(args.record):  # a later file supersedes an earlier
                try:
                    rec = _record(Path(path), args.N, t, T)
                    break
                except SystemExit:
                    continue
            if rec is None:
                raise SystemExit(f"no search of N = {args.N} ({t}, {T}) in {args.record}")
            row, diff = measure(rec, args.setting, os.cpu_count() or 1)
            with open(out / f"series_{_case(row)}.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["eps", "dthin_lo_minus_hi", "dthick_lo_minus_hi", "dthin_lo"])
                w.writerows([repr(float(v)) for v in line] for line in diff)
            append_rows(out / "restart_window.csv", FIELDS, [row])
            print(json.dumps(row), flush=True)
    report(out)


if __name__ == "__main__":
    main()
