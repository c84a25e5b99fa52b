"""D* searches of protocol variants side by side: alternating, fresh caches, rows appended as they finish."""
from __future__ import annotations

import json
import os
import statistics
from pathlib import Path
from typing import Callable, Sequence, Tuple

from _csvrows import append_rows, case_key, read_rows, regime_pairs
from _fresh import fresh_search

FIELDS = ["N", "t", "T", "ratio", "variant", "dstar", "err", "lo", "hi", "status", "runs", "levels", "wall_s", "walls",
          "ref_dstar", "diff_ref", "cores"]
RECORD = ("dstar", "lo", "hi", "err", "status", "protocol", "wall_s", "levels", "checks", "runs")


def side_by_side(csv_path: Path, jsonl_path: Path, variants: Sequence[Tuple[str, object]], pairs, Ns, repeat: int,
                 workers: int, tol: float, regimes: Path, fields: Sequence[str] = FIELDS,
                 extra: Callable[[str, object], dict] = lambda name, p: {}):
    """For every N and (t, T): each variant's search (name, Protocol), ``repeat`` times, alternating
    so that all see the same machine; one CSV row per variant (median wall time, the converged
    reference of ``regimes`` beside it, ``extra(name, protocol)`` as further columns) and its last
    search's record in ``jsonl_path``.  A case whose variants are all in the CSV is not run again."""
    done = {(case_key(r), r["variant"]) for r in read_rows(csv_path)}
    refs = regime_pairs(Path(regimes), Ns)
    for N in Ns:
        for t, T in pairs:
            if all(((N, t, T), name) in done for name, _ in variants):
                continue
            walls = {name: [] for name, _ in variants}
            last = {}
            for _ in range(repeat):
                for name, p in variants:
                    res = fresh_search(t, T, N, p, tol, workers)
                    walls[name].append(res.wall_s)
                    last[name] = res
                    print(f"N={N} ({t}, {T}) {name}: D* {res.dstar:.6f} +- {res.err:.1e} [{res.lo:.6f}, {res.hi:.6f}] "
                          f"{res.status}, {len(res.runs)} runs, {res.wall_s:.1f} s", flush=True)
            ref = refs.get((N, t, T))
            rows = []
            for name, p in variants:
                res = last[name]
                rows.append(dict(N=N, t=t, T=T, ratio=round(T / t, 4), variant=name, **extra(name, p), dstar=res.dstar,
                                 err=res.err, lo=res.lo, hi=res.hi, status=res.status, runs=len(res.runs),
                                 levels=len(res.levels), wall_s=statistics.median(walls[name]),
                                 walls=" ".join(f"{w:.1f}" for w in walls[name]), ref_dstar=ref,
                                 diff_ref=None if ref is None else res.dstar - ref, cores=os.cpu_count()))
                with open(jsonl_path, "a") as fh:
                    fh.write(json.dumps(dict(N=N, t=t, T=T, variant=name,
                                             **{k: v for k, v in res.to_dict().items() if k in RECORD})) + "\n")
            append_rows(csv_path, fields, rows)


def add_options(ap):
    """The command-line options of a side-by-side benchmark (besides its --out)."""
    ap.add_argument("--N", type=int, action="append", default=None, help="[default: 62]")
    ap.add_argument("--pair", action="append", default=None, help="t,T (repeatable) [default: 0.015,0.09 and 0.02,0.1]")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--regimes", default="data/results/regimes.csv", help="where the converged references are")


def run_and_report(args, stem: Path, variants, what: str, base: str, title: str, fields: Sequence[str] = FIELDS,
                   extra: Callable[[str, object], dict] = lambda name, p: {},
                   columns: Sequence[Tuple[str, Callable[[dict], str]]] = ()):
    """The searches of :func:`side_by_side` for the options of :func:`add_options` into
    ``stem``.csv / .jsonl, then their :func:`report`."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    pairs = [tuple(float(v) for v in p.split(",")) for p in (args.pair or ["0.015,0.09", "0.02,0.1"])]
    csv_path = Path(f"{stem}.csv")
    side_by_side(csv_path, Path(f"{stem}.jsonl"), variants, pairs, args.N or [62], args.repeat, args.workers,
                 args.tol, Path(args.regimes), fields=fields, extra=extra)
    report(csv_path, stem, f"{what}, alternating, fresh caches, tol {args.tol:g}, {args.workers} workers, "
                           f"{os.cpu_count()} cores. `ref`: the converged reference of regimes.csv.",
           base=base, title=title, columns=columns)


def report(csv_path: Path, stem: Path, intro: str, base: str, title: str,
           columns: Sequence[Tuple[str, Callable[[dict], str]]] = ()):
    """``stem``.md (the table: each case's variants, their D*, bracket, runs and wall times, the
    ratio to the variant ``base``, ``columns`` as (header, cell of a row) after the variant's name)
    and ``stem``.png (bars of the wall times, ``base`` first)."""
    from _report import pyplot, write_markdown

    by = {}
    for r in read_rows(csv_path):
        by.setdefault(case_key(r), {})[r["variant"]] = r
    heads = "".join(f" {h} |" for h, _ in columns)
    lines = [intro, "",
             f"| N | t | T | T/t | search |{heads} D* | err | bracket | status | runs | wall s | wall / {base} | D* - ref |",
             "|---|---|---|---|---|" + "---|" * len(columns) + "---|---|---|---|---|---|---|---|"]
    for (N, t, T), vs in sorted(by.items()):
        ref_wall = float(vs[base]["wall_s"]) if base in vs else None
        for name, r in vs.items():
            diff = f"{float(r['diff_ref']):+.1e}" if r.get("diff_ref") else "-"
            ratio = f"{float(r['wall_s']) / ref_wall:.2f}" if ref_wall else "-"
            cells = "".join(f" {cell(r)} |" for _, cell in columns)
            lines.append(f"| {N} | {t:g} | {T:g} | {T / t:.3g} | {name} |{cells} "
                         f"{float(r['dstar']):.6f} | {float(r['err']):.1e} | [{float(r['lo']):.6f}, {float(r['hi']):.6f}] | "
                         f"{r['status']} | {r['runs']} | {r['walls']} | {ratio} | {diff} |")
    write_markdown(Path(f"{stem}.md"), lines)
    plt = pyplot()

    keys = sorted(by)
    fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(keys) + 2), 3.5))
    names = sorted({n for vs in by.values() for n in vs}, key=lambda n: n != base)
    w = 0.8 / len(names)
    for j, name in enumerate(names):
        ax.bar([i + (j - (len(names) - 1) / 2) * w for i in range(len(keys))],
               [float(by[k][name]["wall_s"]) if name in by[k] else 0 for k in keys], width=w, label=name)
    ax.set_xticks(range(len(keys)), [f"N={N}\n({t:g}, {T:g})" for N, t, T in keys], fontsize=8)
    ax.set_ylabel("wall time of one D* search [s]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{stem}.png", dpi=120)
