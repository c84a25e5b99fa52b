#!/usr/bin/env python
"""The floor on the MD steps between checks (``numerics.MIN_CHECK_STEPS``), old against new.

    python scripts/bench_check_interval.py data/results/bench_regimes/bench_dstar.jsonl [...] \
        --N 2 --N 4 --case 62,0.02,0.1 [...] --floor 100 --floor 400 --out data/results/bench_check_interval

A dynamic run evaluates its outcome variables and writes a sample every ``check_every`` MD
steps (``fix print``, ``fix halt``).  Each such check parses the input's nested outcome
variables, which costs far more than the MD step of a small chain; ``check_every`` is set from
the check strain but never below the floor.  The checks only look at the run: the dynamics,
and the first contact (looked for at every step), do not depend on them.  For each case (the
final bracket and settings of a bench_dstar.jsonl search) this script runs both ends of the
bracket in full from eps = 0 (``decide_early`` off, so each run that snaps shows its snap
strain) once per floor, one floor after the other in one process, and compares outcome, eps_c
and eps_s (to the coarser floor's sampling) and the wall time.

Writes bench_check_interval.csv, .md and .png into --out (a case already there is not run
again).
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from _csvrows import append_rows, case_key, final_brackets, read_rows

FIELDS = ["N", "t", "T", "end", "D", "floor", "check_every", "check_every_after", "outcome", "eps_c", "eps_s",
          "steps", "wall_s"]


def run_end(scene, floor: int) -> dict:
    import beadchain as bc
    from beadchain.engine import numerics

    old = numerics.MIN_CHECK_STEPS
    numerics.MIN_CHECK_STEPS = floor
    try:
        num = numerics.resolve(scene)
        t0 = time.perf_counter()
        res = bc.LammpsRunner().run(scene)
        wall = time.perf_counter() - t0
    finally:
        numerics.MIN_CHECK_STEPS = old
    return dict(floor=floor, check_every=num.check_every, check_every_after=num.check_every_after,
                outcome=res.outcome, eps_c=res.eps_contact, eps_s=res.eps_snap, steps=res.steps, wall_s=wall)


def summary(rows: list, floors: list) -> tuple:
    """Per case: same outcome and eps_c at every floor, eps_s within the coarser sampling, and
    the median ratio of wall times (new floor over old)."""
    import statistics

    by = {}
    for r in rows:
        by.setdefault((int(r["N"]), float(r["t"]), float(r["T"]), r["end"]), {})[int(r["floor"])] = r
    lines, ratios = [], {}
    for (N, t, T, end), runs in sorted(by.items()):
        if not all(f in runs for f in floors):
            continue
        a, b = runs[floors[0]], runs[floors[-1]]
        same_out = a["outcome"] == b["outcome"]
        # equal to round-off: the strain variable is eps0 + rate * time, and LAMMPS sums `time` run by run,
        # so runs cut into other chunks differ in its last digits (the clamps' motion does not)
        same_c = (a["eps_c"] == b["eps_c"]) or (a["eps_c"] and b["eps_c"]
                                                and abs(float(a["eps_c"]) - float(b["eps_c"])) <= 1e-12 * abs(float(a["eps_c"])))
        es = [r["eps_s"] for r in (a, b)]
        if all(es):
            d_s = abs(float(es[0]) - float(es[1]))
        else:
            d_s = None if es[0] == es[1] else float("nan")
        ratio = float(b["wall_s"]) / float(a["wall_s"])
        ratios.setdefault(N, []).append(ratio)
        lines.append(f"| {N} | {t:g} | {T:g} | {end} | {a['outcome']} | {b['outcome']} | {'yes' if same_c else 'NO'} | "
                     f"{'-' if d_s is None else f'{d_s:.2g}'} | {a['check_every_after']} -> {b['check_every_after']} | "
                     f"{float(a['wall_s']):.2f} | {float(b['wall_s']):.2f} | {ratio:.2f} |"
                     + ("" if same_out else " (outcome differs)"))
    med = {N: statistics.median(v) for N, v in ratios.items()}
    return lines, med


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("jsonl", nargs="+", help="bench_dstar.jsonl files (their last default search per case)")
    ap.add_argument("--N", type=int, action="append", default=[], help="every case of this N")
    ap.add_argument("--case", action="append", default=[], help="N,t,T (repeatable)")
    ap.add_argument("--floor", type=int, action="append", default=None, help="[default: 100 and 400]")
    ap.add_argument("--out", default="results/bench_check_interval")
    args = ap.parse_args()
    floors = sorted(args.floor or [100, 400])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import beadchain as bc

    brackets = final_brackets(args.jsonl)
    wanted = {tuple(float(x) if i else int(x) for i, x in enumerate(c.split(","))) for c in args.case}
    cases = [k for k in brackets if k[0] in args.N or k in wanted]
    csv_path = out / "bench_check_interval.csv"
    done = {case_key(r) for r in read_rows(csv_path)}
    for k in cases:
        if k in done:
            continue
        rec = brackets[k]
        N, t, T = k
        proto = bc.Protocol(**{**rec["protocol"], "decide_early": False})
        rows = []
        for end in ("lo", "hi"):
            scene = bc.Scene(t=t, T=T, N=N, D=rec[end], protocol=proto)
            for floor in floors:
                r = run_end(scene, floor)
                rows.append(dict(N=N, t=t, T=T, end=end, D=rec[end], **r))
                print(f"N={N} ({t}, {T}) {end} floor {floor}: {r['outcome']} eps_c={r['eps_c']} eps_s={r['eps_s']} "
                      f"{r['wall_s']:.2f} s", flush=True)
        append_rows(csv_path, FIELDS, rows)
    rows = read_rows(csv_path)
    lines, med = summary(rows, floors)
    head = (f"# Check interval: floor {floors[0]} against {floors[-1]} MD steps between checks\n\n"
            "Both ends of each final bracket, run in full from eps = 0 at the search's final settings, once per floor, "
            f"one after the other in one process ({os.cpu_count()} cores). eps_c must be equal to round-off (contact is looked for at "
            "every step; 'same eps_c' allows 1e-12 relative); |d eps_s| is the difference of the snap strains, which are read off the samples.\n\n"
            f"Median wall-time ratio (floor {floors[-1]} / floor {floors[0]}) by N: "
            + ", ".join(f"N = {N}: {v:.2f}" for N, v in sorted(med.items())) + "\n\n"
            f"| N | t | T | end | outcome ({floors[0]}) | outcome ({floors[-1]}) | same eps_c | abs d eps_s | check steps after contact | "
            f"wall s ({floors[0]}) | wall s ({floors[-1]}) | ratio |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    (out / "bench_check_interval.md").write_text(head + "\n".join(lines) + "\n")
    print(head + "\n".join(lines))
    _plot(rows, floors, out / "bench_check_interval.png")


def _plot(rows, floors, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {}
    for r in rows:
        by.setdefault((int(r["N"]), float(r["t"]), float(r["T"]), r["end"]), {})[int(r["floor"])] = float(r["wall_s"])
    fig, ax = plt.subplots(figsize=(5, 4))
    for N, marker in ((2, "o"), (4, "s"), (62, "^")):
        pts = [(v[floors[0]], v[floors[-1]]) for k, v in by.items() if k[0] == N and all(f in v for f in floors)]
        if pts:
            ax.scatter(*zip(*pts), marker=marker, label=f"N = {N}")
    lim = max(max(v.values()) for v in by.values()) * 1.2
    ax.plot([0.01, lim], [0.01, lim], "k:", lw=0.8, label="equal")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"run wall time, floor {floors[0]} steps (s)")
    ax.set_ylabel(f"run wall time, floor {floors[-1]} steps (s)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
