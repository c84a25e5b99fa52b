#!/usr/bin/env python
"""The snaps' shortcuts against the dynamics alone, run by run, across N and both sides of D*.

    python benchmarks/continuation/glide_check.py [--workers 2] [--only-N 62] [--out glide_check.md]

For each case (both ends of a committed quasi-static bracket, or D* -+ its err where only D* is
kept) one quasi-static run with the default snaps (the linear start crossed in closed form, slow
stretches by implicit steps) and one by the dynamics alone (``leaping`` and ``gliding`` off).
A run's course is its outcome and its list of events (kind and strain): the table says whether the
two runs' outcomes and events agree (all of them; with repeats at one strain merged; and with a snap
at the first strain step after a snap merged into it: the first came to rest on a barely stable
state that the next strain step left), and gives their MD steps, the steps crossed otherwise, and
their wall times (each run in a process of its own from a pool of ``--workers``: compare walls
within a row, not across rows). Writes glide_check.md.
"""
import argparse
import csv
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SWEEP = ROOT / "data" / "results" / "paper_sweep_qs"

# (N, t, T) from the committed quasi-static paper sweep (lo and hi) and its N-convergence (D* -+ err)
PAIRS = [(2, 0.02, 0.04), (2, 0.015, 0.105), (2, 0.06, 0.08),
         (4, 0.02, 0.025), (4, 0.015, 0.09), (4, 0.03, 0.06), (4, 0.0125, 0.1),
         (8, 0.02, 0.06), (16, 0.02, 0.06), (16, 0.03, 0.045), (32, 0.03, 0.045),
         (62, 0.02, 0.03), (62, 0.015, 0.09), (62, 0.0125, 0.1), (62, 0.02, 0.1), (62, 0.03, 0.045),
         (128, 0.02, 0.06), (128, 0.03, 0.045)]


def cases(only_N=None):
    rows = {}
    for r in csv.DictReader(open(SWEEP / "paper_sweep.csv")):
        rows[(int(r["N"]), float(r["t"]), float(r["T"]))] = (float(r["lo"]), float(r["hi"]))
    for r in csv.DictReader(open(SWEEP / "lambda_vs_N.csv")):
        key = (int(r["N"]), float(r["t"]), float(r["T"]))
        if key not in rows:
            d, e = float(r["dstar"]), float(r["err"])
            rows[key] = (d - e, d + e)
    out = []
    for N, t, T in PAIRS:
        if only_N and N not in only_N:
            continue
        lo, hi = rows[(N, t, T)]
        out += [(N, t, T, lo), (N, t, T, hi)]
    return out


def one(case, mode):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import beadchain as bc
    from beadchain.engine.continuation import ContinuationRun
    from beadchain.engine.numerics import resolve

    N, t, T, D = case
    scene = bc.Scene(t, T, N, D, protocol=bc.Protocol(protocol="quasistatic"))
    num = resolve(scene)
    with tempfile.TemporaryDirectory() as tmp:
        run = ContinuationRun(scene, Path(tmp), num)
        run.leaping = run.gliding = mode == "default"
        run.path.extend(1.5 * D)
        try:
            t0 = time.perf_counter()
            outcome, _ = run.run()
            wall = time.perf_counter() - t0
            d = run.diagnostics()
        finally:
            run.close()
    events = [(e["kind"], e["eps"]) for e in d["events"]]
    return dict(outcome=outcome, events=events, md=d["snap_md_steps"], leapt=d["snap_leapt_steps"],
                glided=d["snap_glided_steps"], wall=wall, check_strain=num.check_strain)


def same_events(a, b, rel=1e-6):
    """The same kinds at the same strains (to rel) in the same order."""
    return len(a) == len(b) and all(ka == kb and abs(ea - eb) <= rel * abs(eb) for (ka, ea), (kb, eb) in zip(a, b))


def distinct(events, rel=1e-6):
    """The events with repeats at one strain (steps-off taken again where a snap came to rest) merged."""
    out = []
    for k, e in events:
        if not out or out[-1][0] != k or abs(out[-1][1] - e) > rel * abs(e):
            out.append((k, e))
    return out


def resnap_window() -> float:
    """A snap at the first strain step after a snap, in check_strain: the snap starts STEP_OFF past
    its event and the step after it is FIRST_STEP long (the first came to rest on a barely stable state)."""
    from beadchain.engine.continuation import FIRST_STEP, STEP_OFF

    return float(STEP_OFF + FIRST_STEP)


def merged(events, window):
    """:func:`distinct`, with a snap that follows a snap within ``window`` in strain merged into it
    (the first snap came to rest on a barely stable state, which the next strain step left)."""
    out = []
    for k, e in distinct(events):
        if out and k == out[-1][0] == "snap" and e - out[-1][1] <= window:
            continue
        out.append((k, e))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only-N", type=int, action="append", default=None)
    ap.add_argument("--out", default=str(HERE / "glide_check.md"))
    args = ap.parse_args()
    todo = cases(args.only_N)
    jobs = [(c, m) for c in todo for m in ("default", "dynamics")]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {job: pool.submit(one, *job) for job in jobs}
        res = {job: f.result() for job, f in futures.items()}
    total = time.perf_counter() - t0
    lines = [f"{len(todo)} cases, each one quasi-static run with the snaps' shortcuts (default) and one by the "
             f"dynamics alone; {args.workers} workers, {os.cpu_count()} cores, {total:.0f} s in all.", "",
             "| N | t | T | D | outcome | same outcome | same events | same distinct events | same, re-snaps merged | events | "
             "MD steps (default) | leapt + implicit (MD steps) | MD steps (dynamics alone) | wall s default | "
             "wall s dynamics alone |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    agree = dict(outcome=0, events=0, distinct=0, merged=0)
    for c in todo:
        a, b = res[(c, "default")], res[(c, "dynamics")]
        so, se = a["outcome"] == b["outcome"], same_events(a["events"], b["events"])
        sd = same_events(distinct(a["events"]), distinct(b["events"]))
        window = resnap_window() * a["check_strain"]
        sm = same_events(merged(a["events"], window), merged(b["events"], window))
        agree["outcome"] += so
        agree["events"] += se
        agree["distinct"] += sd
        agree["merged"] += sm
        N, t, T, D = c
        lines.append(f"| {N} | {t:g} | {T:g} | {D:.7f} | {a['outcome']} | {'yes' if so else '**no**'} | "
                     f"{'yes' if se else 'no'} | {'yes' if sd else 'no'} | {'yes' if sm else '**no**'} | {len(a['events'])} / {len(b['events'])} | "
                     f"{a['md']} | {a['leapt'] + a['glided']} | {b['md']} | {a['wall']:.2f} | {b['wall']:.2f} |")
    lines += ["", f"Same outcome in {agree['outcome']} of {len(todo)}, the same events in {agree['events']}, "
                  f"the same distinct events (repeats at one strain merged) in {agree['distinct']}, the same with a snap "
                  f"at the first strain step after a snap ({resnap_window():g} check_strain) merged into it in {agree['merged']}."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
