#!/usr/bin/env python
"""Everything of the issue "lambda by regime" from one command: the sweep over T/t for
N = 2, 4 and 62, lambda per N and per T/t band, the snap shapes at every bracket end,
convergence in N, and the figures.

    python scripts/reproduce_paper.py [--out results/paper] [--workers 2] [--report-only]

Stages (each resumes: the sweep's SQLite database and the shape records in --out are kept):
  1. sweep   D* (verified defaults, tol 1e-4) for data/pairs/paper_n2_n4.csv at N = 2, 4 and
             data/pairs/paper_n62.csv at N = 62, and for data/pairs/nconv.csv at N = 8, 16,
             32, 62, 128 (--nconv-N); one `beadchain sweep` database, results.sqlite.
  2. fit     paper_sweep.csv (N,t,T,dstar,err, ...), lambda.md / lambda.json (lambda per N,
             overall and per T/t band, weighted by err, beside the paper), the figures
             dstar_vs_sum, lambda_collapse, dstar_plane (PNG and PDF).
  3. shapes  both bracket ends of every N = 2, 4 and 62 D* run again in full with a trajectory:
             each beam's shape just before its snap (symmetric / asymmetric) and eps_s over
             Pandey's 6.73 tau^2 -> shapes.csv, shapes.md, shapes.jsonl, snap_shapes_n62 / _n4 figures.
             A record is run again when its row's bracket or its shape runs' rate changed.
  4. nconv   lambda_N at the pairs of data/pairs/nconv.csv -> lambda_vs_N.csv, its
             extrapolation to N -> infinity (lambda_vs_N.json) and the figure lambda_vs_N.
Wall times per stage go to reproduce.md.  --report-only skips the computing of stages 1 and 3
and reports what the database and the shape records hold; --stage sweep / --stage shapes
computes only that one.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
PAIRS = HERE / "data" / "pairs"
PAPER_N = (2, 4, 62)
NCONV_N = (8, 16, 32, 62, 128)


def _pairs(name):
    from beadchain.study.sweep import read_pairs

    return read_pairs(PAIRS / name)


def stage_sweep(out: Path, workers: int, tol: float, nconv_N, search_workers: int = 1):
    import beadchain as bc
    from beadchain.study.sweep import make_tasks, run_sweep

    protocol = bc.Protocol(protocol="quasistatic")  # the default of `beadchain dstar` and `sweep`
    cache = str(out / "runs.jsonl")
    tasks = (make_tasks(_pairs("paper_n2_n4.csv"), [2, 4], tol, protocol, 1e4, cache, first_rate_by_regime=True)
             + make_tasks(_pairs("paper_n62.csv"), [62], tol, protocol, 1e4, cache, first_rate_by_regime=True)
             + make_tasks(_pairs("nconv.csv"), list(nconv_N), tol, protocol, 1e4, cache, first_rate_by_regime=True))
    seen, unique = set(), []
    for task in tasks:
        if task["key"] not in seen:
            seen.add(task["key"])
            unique.append(task)
    return run_sweep(unique, out / "results.sqlite", workers=workers, search_workers=search_workers)


def _write_seeded(out: Path, tol: float, nconv_N, seeds) -> list:
    """Write finished searches of the sweep's tasks into the database as those tasks' rows:
    ``seeds`` gives (t, T, N, fields) with the row's own fields (message, dstar, lo, hi, err,
    ...); only (t, T, N) that the sweep holds (the paper pairs at N = 2, 4 and 62, the
    N-convergence pairs at ``nconv_N``) are taken; the (t, T, N) of the rows added are returned."""
    from dataclasses import asdict

    import beadchain as bc
    from beadchain.study.sweep import connect, task_key, write_row

    wanted = ({(t, T, N) for t, T in _pairs("paper_n2_n4.csv") for N in (2, 4)}
              | {(t, T, 62) for t, T in _pairs("paper_n62.csv")}
              | {(t, T, N) for t, T in _pairs("nconv.csv") for N in nconv_N})
    p0 = bc.Protocol(protocol="quasistatic")  # the sweep's tasks' (stage_sweep)
    conn = connect(out / "results.sqlite")
    added = []
    try:
        for t, T, N, fields in seeds:
            if (t, T, N) not in wanted:
                continue
            row = dict(task_key=task_key(t, T, N, 1e4, tol, p0), t=t, T=T, N=N, Ec=1e4, tol=tol,
                       protocol=json.dumps(asdict(p0), sort_keys=True), status="ok",
                       outcome_lo="thick", outcome_hi="thin", **fields)
            if write_row(conn, row):
                added.append((t, T, N))
    finally:
        conn.close()
    return added


def seed_from_searches(out: Path, tol: float, nconv_N, files) -> list:
    """Put the D* of finished default searches (a bench_dstar.jsonl of scripts/bench_dstar.py, or
    a `beadchain dstar --json` file) into the database for the sweep's tasks they hold, so the
    sweep does not search them again.  Converged quasi-static records only; that they were
    searched at the default settings and this tol is the caller's word.  The rows say where they
    came from in their message."""
    import beadchain as bc
    from beadchain.search.dstar import is_clean

    def seeds():
        for f in files:
            path = Path(f)
            text = path.read_text()
            recs = [json.loads(text)] if path.suffix == ".json" else [json.loads(x) for x in text.splitlines() if x.strip()]
            for rec in recs:
                t, T, N = float(rec["t"]), float(rec["T"]), int(rec["N"])
                if (rec.get("status") != "converged" or rec.get("mode", "early") != "early"
                        or rec.get("protocol", {}).get("protocol") != "quasistatic"):
                    continue
                lo_run, hi_run = _end_runs(rec)
                eb = bc.theory.buckling_strain(T, N)
                ec = [lo_run.get("eps_contact"), hi_run.get("eps_contact")]
                yield t, T, N, dict(
                    message=f"seeded from {path.name} (a verified default search)",
                    dstar=float(rec["dstar"]), lo=float(rec["lo"]), hi=float(rec["hi"]), err=float(rec["err"]),
                    eps_contact_lo=ec[0], eps_contact_hi=ec[1],
                    eps_snap_lo=lo_run.get("eps_snap"), eps_snap_hi=hi_run.get("eps_snap"), eps_b_thick=eb,
                    clean=int(is_clean(ec, eb)), runs=len(rec.get("runs", [])), wall_s=float(rec["wall_s"]),
                    final_protocol=json.dumps(rec["protocol"], sort_keys=True))

    return _write_seeded(out, tol, nconv_N, seeds())


def _end_runs(rec: dict) -> tuple:
    """The runs at a search record's bracket ends at its final settings: (lo run, hi run)."""
    if "lo_run" in rec and "hi_run" in rec:
        return rec["lo_run"], rec["hi_run"]
    p = rec["protocol"]
    same = [r for r in rec.get("runs", []) if r.get("push") == p["push"] and r.get("rate_factor") == p["rate_factor"]
            and r.get("imperfection") == p["imperfection"] and r.get("rate") == p.get("rate")]
    pick = lambda D: next((r for r in same if r["D"] == D), {})  # noqa: E731
    return pick(rec["lo"]), pick(rec["hi"])


def _rows(out: Path, Ns, pairs=None):
    from beadchain.study.sweep import read_rows

    rows = [r for r in read_rows(out / "results.sqlite") if r["N"] in Ns]
    if pairs is not None:
        rows = [r for r in rows if (r["t"], r["T"]) in pairs]
    return rows


def stage_fit(out: Path, max_sum: float):
    from beadchain.analysis.plots import lambda_figures
    from beadchain.study.sweep import fit_rows, paper_reference, write_csv

    sweep_pairs = {2: set(_pairs("paper_n2_n4.csv")), 4: set(_pairs("paper_n2_n4.csv")), 62: set(_pairs("paper_n62.csv"))}
    rows = [r for r in _rows(out, PAPER_N) if (r["t"], r["T"]) in sweep_pairs[r["N"]]]
    n = write_csv(rows, out / "paper_sweep.csv")
    ok = [r for r in rows if r["status"] == "ok"]
    fits = fit_rows(ok, max_sum)
    paper = paper_reference()
    figs = lambda_figures(ok, fits, paper, out, max_sum)
    lines = ["# lambda_N by N and by T/t band, beside the paper", "",
             f"{n} tasks ({len(ok)} with a converged D*); fit over t + T < {max_sum}, clean D* only, weighted by 1/err^2.",
             "", "| N | band T/t | n | lambda (this model) | se | chi2_red of one lambda | paper (bead chains) |",
             "|---|---|---|---|---|---|---|"]
    for N, f in fits.items():
        ref = paper["bead_chain"].get(str(N))
        refs = f"{ref['lambda']} +- {ref['err']}" if ref else "-"
        lines.append(f"| {N} | all | {f['n']} | {f['lambda']:.4f} | {f['se']:.4f} | {f.get('chi2_red', float('nan')):.3g} | {refs} |")
        for b in f["by_ratio"]:
            hi = "inf" if b["ratio_max"] is None else f"{b['ratio_max']:g}"
            lines.append(f"| {N} | [{b['ratio_min']:g}, {hi}) ({b['ratio_lo']:.3g}-{b['ratio_hi']:.3g}) | {b['n']} | "
                         f"{b['lambda']:.4f} | {b['se']:.4f} | | |")
    lines += ["", f"paper: FEM {paper['fem']['lambda']} +- {paper['fem']['err']}, experiment "
              f"{paper['experiment']['lambda']} +- {paper['experiment']['err']}"]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines.append("tasks without a converged D*:" + "".join(f"\n- N={r['N']} t={r['t']} T={r['T']}: {r['message']}" for r in failed))
    (out / "lambda.md").write_text("\n".join(lines) + "\n")
    (out / "lambda.json").write_text(json.dumps(dict(fits={str(k): v for k, v in fits.items()}, paper=paper), indent=1))
    return lines, figs


def legacy_protocol(row: dict, cache: Path):
    """The settings a row's search ended on, for rows written before the database recorded them:
    read from the run cache.  The final level is the one whose antisymmetric-imperfection check
    (imperfection / 10) ran at the final lower bracket end; of several, the slowest rate and the
    smallest push (refinement only lowers them)."""
    import beadchain as bc

    levels = []
    with open(cache) as fh:
        for line in fh:
            key = json.loads(json.loads(line)["key"])
            if (key["N"], key["t"], key["T"]) != (row["N"], row["t"], row["T"]) or key["D"] != row["lo"]:
                continue
            p = key["protocol"]
            if p["decide_early"] and p["imperfection"] == bc.Protocol().imperfection / 10:
                levels.append(p)
    if not levels:
        return None
    p = dict(min(levels, key=lambda p: (p["rate_factor"], p["push"])), imperfection=bc.Protocol().imperfection)
    return json.dumps(p, sort_keys=True)


def shape_is_current(rec: dict, row: dict) -> bool:
    """Whether a shape record was made at the ends of the sweep row's bracket as it stands, at the
    rate its shape runs use now (beadchain.study.shapes.shape_protocol)."""
    from beadchain.study.shapes import shape_protocol

    if not all(rec.get(f"D_{end}") is not None and row.get(end) is not None
               and abs(float(rec[f"D_{end}"]) - float(row[end])) <= 1e-12 for end in ("lo", "hi")):
        return False
    if not row.get("final_protocol"):
        return True  # a legacy row: its settings come from the run cache (legacy_protocol)
    q = shape_protocol(row)
    if rec.get("rate_factor") != q.rate_factor:
        return False
    if "approach_rate_factor" not in rec:  # a record from before that column: made at the same bracket
        return True
    a, b = rec["approach_rate_factor"], q.approach_rate_factor
    return (a if a is not None else rec["rate_factor"]) == (b if b is not None else q.rate_factor)


def _shape_rate(row: dict) -> str:
    from beadchain.study.shapes import shape_protocol

    return f"{shape_protocol(row).rate_factor:g}" if row.get("final_protocol") else "as recorded"


def stage_shapes(out: Path, compute: bool, Ns=PAPER_N):
    from beadchain.analysis.plots import shape_figures
    from beadchain.errors import BeadchainError
    from beadchain.study.shapes import SHAPE_MAX_RATE_FACTOR, snap_shapes

    rec_path = out / "shapes.jsonl"
    done = {}  # (N, t, T) -> the latest record (a later line replaces an earlier one)
    if rec_path.exists():
        for line in rec_path.read_text().splitlines():
            r = json.loads(line)
            done[(r["N"], r["t"], r["T"])] = r
    rows = [r for r in _rows(out, Ns) if r["status"] == "ok"]
    by_pair = {(r["N"], r["t"], r["T"]): r for r in rows}
    wall = 0.0
    def rate(r):  # the cheap ones first: a D* refined to a slow rate has slow shape runs
        return json.loads(r["final_protocol"])["rate_factor"] if r.get("final_protocol") else 1.0

    for r in sorted(rows, key=lambda r: (r["N"], -rate(r), r["t"] + r["T"])):
        key = (r["N"], r["t"], r["T"])
        if (key in done and shape_is_current(done[key], r)) or not compute:
            continue
        if not r.get("final_protocol"):
            r = dict(r, final_protocol=legacy_protocol(r, out / "runs.jsonl"))
            if not r["final_protocol"]:
                print(f"shapes: N={r['N']} ({r['t']}, {r['T']}): the final settings are not recorded; skipped")
                continue
        try:
            s = snap_shapes(r, out / "shape_runs")
        except BeadchainError as exc:
            print(f"shapes: N={r['N']} ({r['t']}, {r['T']}): {exc}")
            continue
        flat = dict(s.row(), err=r["err"], expected_lo=r["outcome_lo"], expected_hi=r["outcome_hi"])
        wall += s.wall_s
        with open(rec_path, "a") as fh:  # appended at once: an interrupted stage keeps what it measured
            fh.write(json.dumps(flat) + "\n")
        done[key] = flat
        for f in (out / "shape_runs").glob("*.lammpstrj*"):
            f.unlink()  # the records keep what was measured; trajectories are large
        print(f"shapes: N={flat['N']} ({flat['t']}, {flat['T']}) thick at lo: {flat['thick_shape_lo']}, "
              f"thin at hi: {flat['thin_shape_hi']} ({s.wall_s:.0f} s)")
    # a record whose sweep row has moved to another bracket since is kept, and named in the report
    stale = [k for k, rec in done.items() if k in by_pair and not shape_is_current(rec, by_pair[k])]
    recs = sorted((rec for k, rec in done.items() if k in by_pair), key=lambda r: (r["N"], r["ratio"]))
    # an end whose shape run did not end as the search's: its snapping beam's columns stay empty
    # (a slower rate after contact may put D* beyond that end, inside the search's err)
    turned = []
    for r in recs:
        if r["outcome_lo"] != "thick" or r["outcome_hi"] != "thin":
            turned.append(r)
            for end, beam, key in (("lo", "thick", "thick_eps_snap_over_pandey"), ("hi", "thin", "thin_eps_snap_over_pandey")):
                if r[f"outcome_{end}"] != beam:
                    r.update({key: None, f"{beam}_shape_{end}": None, f"{beam}_anti_over_sym_{end}": None})
    if recs:
        cols = list(dict.fromkeys(k for r in recs for k in r))  # records gain columns over time
        with open(out / "shapes.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
            w.writeheader()
            w.writerows(recs)

    def f(v, fmt=".3f"):
        return "-" if v is None else format(v, fmt)

    lines = ["# Snap shapes at both bracket ends", "",
             "anti/sym: the beam's largest antisymmetric amplitude through the snap over its buckled symmetric "
             "amplitude (label: asymmetric above 0.5); eps_s / 6.73 tau^2: the snap strain over Pandey et al.'s "
             "threshold. Lower end (D < D*): the thick beam snaps; upper end: the thin one. N = 2 has no "
             "antisymmetric mode. The runs use the settings each search ended on, in full, with the rate after "
             f"first contact no faster than rate_factor {SHAPE_MAX_RATE_FACTOR:g} and the approach before it at the "
             "search's own rate (`beadchain.study.shapes.shape_protocol`: a faster first rate is verified for D*, "
             "not for the shapes; the column rate_factor is the shape runs' rate after contact).", "",
             "| N | t | T | T/t | lambda | rate_factor | thick at lo: anti/sym | shape | thick eps_s / 6.73 T^2 | "
             "thin at hi: anti/sym | shape | thin eps_s / 6.73 t^2 | outcomes lo, hi |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    if stale:
        lines[4:4] = ["Not yet run again at the current bracket and rate (the sweep row or the shape runs' settings "
                      "changed since these shapes were made; `--stage shapes` runs them): " + "; ".join(
                          f"N = {N} ({t:g}, {T:g}): D* {done[(N, t, T)]['dstar']:.6f}, rate_factor "
                          f"{done[(N, t, T)]['rate_factor']:g} -> {by_pair[(N, t, T)]['dstar']:.6f}, "
                          f"{_shape_rate(by_pair[(N, t, T)])}"
                          for N, t, T in sorted(stale)) + ".", ""]
    if turned:
        lines[4:4] = ["At the shape runs' rate an end's outcome differs from the search's (its snapping beam's columns "
                      "are left empty; the search's own err allows it, the D* at that rate lying beyond the end): "
                      + "; ".join(f"N = {r['N']} ({r['t']:g}, {r['T']:g}): lo {r['outcome_lo']}, hi {r['outcome_hi']} "
                                  f"at rate_factor {r['rate_factor']:g} (D* {r['dstar']:.6f} +- {r['err']:.1e})"
                                  for r in turned) + ".", ""]
    for r in recs:
        lines.append(f"| {r['N']} | {r['t']:g} | {r['T']:g} | {r['ratio']:.3g} | {r['lambda']:.4f} | {r['rate_factor']:g} | "
                     f"{f(r['thick_anti_over_sym_lo'])} | {r['thick_shape_lo'] or '-'} | {f(r['thick_eps_snap_over_pandey'])} | "
                     f"{f(r['thin_anti_over_sym_hi'])} | {r['thin_shape_hi'] or '-'} | {f(r['thin_eps_snap_over_pandey'])} | "
                     f"{r['outcome_lo']}, {r['outcome_hi']} |")
    (out / "shapes.md").write_text("\n".join(lines) + "\n")
    figs = {}
    for N in Ns:
        if N > 2 and any(r["N"] == N for r in recs):  # N = 2 has no antisymmetric mode
            figs.update(shape_figures(recs, out, N=N))
    return recs, figs, wall


def stage_nconv(out: Path, nconv_N):
    from beadchain.analysis.plots import lambda_vs_N_figure
    from beadchain.study.nconv import extrapolate
    from beadchain.study.sweep import paper_reference

    pairs = _pairs("nconv.csv")
    rows = [r for r in _rows(out, nconv_N, set(pairs)) if r["status"] == "ok"]
    rows.sort(key=lambda r: (r["t"], r["T"], r["N"]))
    with open(out / "lambda_vs_N.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["N", "t", "T", "dstar", "err", "lambda", "runs", "wall_s"])
        for r in rows:
            w.writerow([r["N"], r["t"], r["T"], r["dstar"], r["err"], r["dstar"] / (r["t"] + r["T"]), r["runs"], r["wall_s"]])
    ex = {}
    for pair in pairs:
        sel = [r for r in rows if (r["t"], r["T"]) == pair]
        # the largest N, where the lowest power of 1/N dominates: N >= 32 with three or more of
        # them, else N >= 16
        n_min = 32 if sum(1 for r in sel if r["N"] >= 32) >= 3 else 16
        if sum(1 for r in sel if r["N"] >= n_min) >= 2:
            s = sum(pair)
            ex[pair] = extrapolate([r["N"] for r in sel], [r["dstar"] / s for r in sel], [r["err"] / s for r in sel],
                                   n_min=n_min)
    figs = lambda_vs_N_figure(rows, ex, out, paper_reference()) if rows else {}
    (out / "lambda_vs_N.json").write_text(json.dumps({f"{t:g},{T:g}": v for (t, T), v in ex.items()}, indent=1))
    return rows, ex, figs


def main():
    from beadchain.errors import BeadchainError

    try:
        _main()
    except BeadchainError as exc:  # nothing to report yet, a bad option: one line, exit 2
        print(f"Error: {exc}", file=sys.stderr)
        sys.exit(2)


def _main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/paper")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--max-sum", type=float, default=0.15)
    ap.add_argument("--nconv-N", type=int, action="append", default=None,
                    help=f"N of the convergence study (repeat). [default: {', '.join(map(str, NCONV_N))}]")
    ap.add_argument("--search-workers", type=int, default=1,
                    help="Run the unfinished sweep tasks one after another, each search with this many workers "
                         "(for a few long tasks, fewer than the cores). [default: 1, tasks in parallel on dask]")
    ap.add_argument("--report-only", action="store_true", help="Compute nothing; report what --out holds.")
    ap.add_argument("--seed-search", action="append", default=[], metavar="FILE",
                    help="Take the D* of finished default (quasi-static) searches (a bench_dstar.jsonl, or a "
                         "`beadchain dstar --json` file) for the sweep's tasks instead of searching them again "
                         "(repeat): a long N-convergence search run with more workers, say.")
    ap.add_argument("--stage", action="append", choices=["sweep", "shapes"], default=None,
                    help="Compute only these stages (repeat); the reports are always written. [default: both]")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    nconv_N = tuple(args.nconv_N or NCONV_N)
    walls = {}
    if args.seed_search:
        print("seeded from searches:", seed_from_searches(out, args.tol, nconv_N, args.seed_search))
    t0 = time.perf_counter()
    stages = set() if args.report_only else set(args.stage or ["sweep", "shapes"])
    if "sweep" in stages:
        summary = stage_sweep(out, args.workers, args.tol, nconv_N, args.search_workers)
        print("sweep:", summary)
    walls["sweep"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    lines, figs = stage_fit(out, args.max_sum)
    walls["fit"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    recs, sfigs, _ = stage_shapes(out, compute="shapes" in stages)
    walls["shapes"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    nrows, ex, nfigs = stage_nconv(out, nconv_N)
    walls["nconv"] = time.perf_counter() - t0
    from beadchain.study.sweep import read_rows

    all_rows = read_rows(out / "results.sqlite")
    task_wall = sum(r["wall_s"] or 0.0 for r in all_rows)
    shape_wall = sum(r.get("wall_s") or 0.0 for r in recs)
    rep = ["# reproduce_paper.py: wall times", "",
           "What the results cost: each D* search's own wall time (one worker per search unless noted) and each shape run's, "
           "summed from the database and the shape records, whatever invocation made them.", "",
           "| part | tasks | wall s |", "|---|---|---|"]
    for N in sorted({r["N"] for r in all_rows}):
        sel = [r for r in all_rows if r["N"] == N]
        seeded = [r for r in sel if (r.get("message") or "").startswith("seeded")]
        multi = [r for r in sel if (r.get("message") or "").startswith("searched with")]
        sources = sorted({r["message"].split(" (")[0][len("seeded from "):] for r in seeded})
        notes = ([f"{len(seeded)} seeded from {', '.join(sources)}, 2 workers each, {sum(r['wall_s'] for r in seeded):.0f} s"]
                 if seeded else []) + [f"{r['t']:g}, {r['T']:g}: {r['message']}, {r['wall_s']:.0f} s" for r in multi]
        note = f" ({'; '.join(notes)})" if notes else ""
        rep.append(f"| D* searches, N = {N} | {len(sel)}{note} | {sum(r['wall_s'] or 0.0 for r in sel):.0f} |")
    rep += [f"| D* searches, all | {len(all_rows)} | {task_wall:.0f} |",
            f"| shape runs (both bracket ends) | {len(recs)} | {shape_wall:.0f} |", "",
            "This invocation" + (" computed nothing (--report-only)" if args.report_only else "") + ": "
            + ", ".join(f"{k} {v:.0f} s" for k, v in walls.items()) + f"; cores: {os.cpu_count()}"]
    (out / "reproduce.md").write_text("\n".join(rep) + "\n")
    print("\n".join(lines))
    for pair, e in ex.items():
        print(f"N -> infinity at {pair}: lambda = {e['lambda_inf']:.4f} +- {e['uncertainty']:.4f}")
    print("\n".join(rep))
    print("figures:", ", ".join(str(p) for d in (figs, sfigs, nfigs) for p in d.values()))


if __name__ == "__main__":
    main()
