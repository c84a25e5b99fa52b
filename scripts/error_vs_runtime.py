#!/usr/bin/env python
"""Error of D* against run time, one numerical knob at a time.

    python scripts/error_vs_runtime.py [--N 2 --N 4 --N 62] [--out results/error] [--workers 2]

For each case (t, T) in {(0.026, 0.072), (0.01, 0.03)} and each N, D* is computed
with the default protocol and with one knob changed at a time:
  dynamic:      rate_factor, damping_ratio, dt_factor
  quasi-static: check_strain (the strain step near contact and snap), force_tol
  model:        the contact modulus Ec (MODEL.md's limit is hard contact, Ec -> inf)
Rows are appended to error_vs_runtime.csv as they finish (an interrupted study resumes
where it stopped; finished runs are also cached).  At the end the reference D*_ref of
each case is taken as described in error_vs_runtime.md, and the table, the CSV with
|D* - D*_ref| and a log-log PNG of error against wall time are written.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
from dataclasses import asdict
from pathlib import Path

CASES = [(0.026, 0.072), (0.01, 0.03)]
KNOBS = {
    ("dynamic", "rate_factor"): [0.01, 0.02, 0.04, 0.16, 0.32],
    ("dynamic", "damping_ratio"): [0.25, 1.0, 2.0],
    ("dynamic", "dt_factor"): [0.1, 0.5],
    ("quasistatic", "check_strain_factor"): [0.25, 0.5, 1.0, 2.0, 4.0],
    ("quasistatic", "force_tol"): [1e-4, 1e-5, 1e-7],
    ("dynamic", "Ec"): [1e3, 1e5, 1e6, 1e7],
}
FIELDS = ["t", "T", "N", "protocol", "knob", "value", "dstar", "lo", "hi", "runs", "wall_s", "eps_snap_lo", "eps_snap_hi",
          "Ec", "settings", "version", "workers"]


def settings(t, N):
    """(protocol, knob, value, Protocol kwargs, Ec) for every row of the study."""
    from beadchain.model import theory

    eb = theory.buckling_strain(t, N)
    yield ("dynamic", "default", 0, {}, 1e4)
    for (proto, knob), values in KNOBS.items():
        for v in values:
            if knob == "Ec":
                yield (proto, knob, v, {}, v)
            elif knob == "check_strain_factor":
                yield (proto, knob, v, {"protocol": "quasistatic", "check_strain": v * eb / 200.0}, 1e4)
            elif knob == "force_tol":
                yield (proto, knob, v, {"protocol": "quasistatic", "force_tol": v}, 1e4)
            else:
                yield (proto, knob, v, {knob: v}, 1e4)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--N", type=int, action="append", default=None)
    ap.add_argument("--out", default="results/error")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tol", type=float, default=2e-5)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--skip", action="append", default=[], help="knob to leave out (e.g. check_strain_factor)")
    ap.add_argument("--only", action="append", default=None, metavar="KNOB=VALUE",
                    help="run just these settings, in this order (e.g. --only check_strain_factor=2)")
    ap.add_argument("--case", action="append", default=None, help="t,T (default: both cases)")
    ap.add_argument("--push", type=float, default=None, help="push of every row (default: the package default)")
    ap.add_argument("--narrow", type=float, default=None, metavar="SPREAD",
                    help="start quasi-static searches at the case's dynamic D*_ref +- SPREAD (relative), "
                         "stepping out by SPREAD: fewer of the costly runs; the bracket is still found by runs")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "error_vs_runtime.csv"
    done = set()
    previous = []
    if csv_path.exists():
        with open(csv_path) as fh:
            previous = list(csv.DictReader(fh))
        for r in previous:
            done.add((float(r["t"]), float(r["T"]), int(r["N"]), r["protocol"], r["knob"], float(r["value"])))
    if not args.report_only:
        import beadchain as bc
        from beadchain.search.dstar import Pair, find_dstar
        from beadchain.errors import BeadchainError

        new = not csv_path.exists()
        with open(csv_path, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=FIELDS)
            if new:
                w.writeheader()
            cases = [tuple(float(x) for x in c.split(",")) for c in args.case] if args.case else CASES
            for N in args.N or [2, 4, 62]:
                for t, T in cases:
                    todo = list(settings(t, N))
                    if args.only:
                        wanted = [_only(o, ap) for o in args.only]
                        todo = [s for w in wanted for s in todo if (s[1], float(s[2])) == w]
                    for proto, knob, value, kw, Ec in todo:
                        if knob in args.skip:
                            continue
                        if (t, T, N, proto, knob, float(value)) in done:
                            continue
                        if args.push is not None:
                            kw = dict(kw, push=args.push)
                        prot = bc.Protocol(**kw)
                        start = {}
                        if args.narrow and proto == "quasistatic":
                            ref = reference([r for r in previous if (float(r["t"]), float(r["T"]), int(r["N"])) == (t, T, N)])
                            if ref is not None:
                                start = dict(guess=ref[0], spread=args.narrow)
                        try:
                            res = find_dstar(Pair(t, T, N, Ec), tol=args.tol, protocol=prot,
                                             workers=args.workers, cache=out / "runs.jsonl", **start)
                        except BeadchainError as exc:
                            print(f"t={t} T={T} N={N} {knob}={value}: {exc}", flush=True)
                            continue
                        row = dict(t=t, T=T, N=N, protocol=proto, knob=knob, value=value, dstar=res.dstar,
                                   lo=res.lo, hi=res.hi, runs=len(res.runs), wall_s=res.wall_s,
                                   eps_snap_lo=res.lo_run.get("eps_snap"), eps_snap_hi=res.hi_run.get("eps_snap"),
                                   Ec=Ec, settings=json.dumps(asdict(prot), sort_keys=True), version=bc.__version__,
                                   workers=args.workers)
                        w.writerow(row)
                        fh.flush()
                        previous.append({k: str(v) for k, v in row.items()})
                        print(f"t={t} T={T} N={N} {proto} {knob}={value}: D*={res.dstar:.6f} "
                              f"runs={len(res.runs)} wall={res.wall_s:.1f}s", flush=True)
    report(csv_path, out)


def _only(text: str, ap) -> tuple:
    """'knob=value' (or 'default') of --only as (knob, value)."""
    knob, _, value = text.partition("=")
    if knob == "default":
        return "default", 0.0
    try:
        return knob, float(value)
    except ValueError:
        ap.error(f"--only {text!r}: expected KNOB=VALUE (e.g. rate_factor=0.02) or 'default'")


def reference(sub):
    """(D*_ref, its uncertainty) of one case's rows: Richardson extrapolation of the two slowest
    rates r, 2r; None without rate rows."""
    rates = sorted((r for r in sub if r["knob"] == "rate_factor"), key=lambda r: float(r["value"]))
    if not rates:
        return None
    r1 = rates[0]
    d1, w1 = float(r1["dstar"]), float(r1["hi"]) - float(r1["lo"])
    r2 = [r for r in rates if abs(float(r["value"]) - 2 * float(r1["value"])) < 1e-12]
    ref = 2 * d1 - float(r2[0]["dstar"]) if r2 else d1
    return ref, max(w1 / 2, abs(d1 - ref))


def _push(row) -> str:
    try:
        return f"{json.loads(row.get('settings') or '')['push']:g}"
    except (ValueError, KeyError, TypeError):
        return "?"


def report(csv_path: Path, out: Path):
    import numpy as np

    rows = list(csv.DictReader(open(csv_path)))
    for r in rows:
        for k in ("t", "T", "dstar", "lo", "hi", "wall_s", "value"):
            r[k] = float(r[k])
        r["N"] = int(r["N"])
    lines = ["# Error of D* against run time", "",
             "Reference per case: D* is linear in the rate at small rates (measured), so D*_ref is the",
             "Richardson extrapolation 2 D*(r) - D*(2r) from the two slowest rates r, 2r (base damping);",
             "its uncertainty is the larger of the bracket half-width at r and |D*(r) - D*_ref|.  A wall time of 0 marks a setting equal to one run before (cached).",
             "Every search starts from the same first guess and bisects to the same tolerance, so a setting whose runs",
             "all gave the reference's outcomes ends on the same bracket: an error of 0 means below the bracket",
             "half-width (about 1e-5), not zero.  Wall times are of the whole search, one worker unless the",
             "workers column says otherwise, with the machine's other core busy with another search.",
             "Ec is a model error: D*(Ec) is extrapolated to Ec -> inf by a fit",
             "D* = D*_inf + a Ec^(-2/3) (overlaps scale as Ec^(-2/3)) over Ec >= 1e4.", ""]
    summary = []
    for key in sorted({(r["t"], r["T"], r["N"]) for r in rows}):
        sub = [r for r in rows if (r["t"], r["T"], r["N"]) == key]
        if reference(sub) is None:
            continue
        ref, ref_err = reference(sub)
        ec = sorted([(1e4 if r["knob"] == "default" else r["value"], r["dstar"]) for r in sub
                     if r["knob"] in ("Ec", "default") and (r["knob"] == "default" or r["value"] >= 1e4)])
        d_inf = None
        if len(ec) >= 3:
            X = np.array([e ** (-2 / 3) for e, _ in ec])
            A = np.column_stack([np.ones_like(X), X])
            d_inf = float(np.linalg.lstsq(A, np.array([d for _, d in ec]), rcond=None)[0][0])
        lines += [f"## t = {key[0]}, T = {key[1]}, N = {key[2]}", "",
                  f"D*_ref = {ref:.6f} +- {ref_err:.1e} (numerical knobs converged); "
                  + (f"hard-contact extrapolation D*(Ec -> inf) = {d_inf:.6f}" if d_inf is not None else "no Ec extrapolation yet"),
                  "", "| protocol | knob | value | D* | bracket | abs(D* - D*_ref) | runs | wall s | workers | push |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in sub:
            r["err"] = abs(r["dstar"] - ref)
            lines.append(f"| {r['protocol']} | {r['knob']} | {r['value']:g} | {r['dstar']:.6f} | "
                         f"[{r['lo']:.6f}, {r['hi']:.6f}] | {r['err']:.1e} | {r['runs']} | {r['wall_s']:.1f} | "
                         f"{r.get('workers') or '?'} | {_push(r)} |")
        lines.append("")
        summary.append((key, ref, ref_err, d_inf))
    (out / "error_vs_runtime.md").write_text("\n".join(lines) + "\n")
    with open(out / "error_vs_runtime_with_errors.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows([r for r in rows if "err" in r])

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted({(r["t"], r["T"], r["N"]) for r in rows if "err" in r})
    styles = {k: c for k, c in zip(sorted({(r["protocol"], r["knob"]) for r in rows}),
                                   ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:gray"])}
    cases = sorted({(k[0], k[1]) for k in keys}, reverse=True)
    Ns = sorted({k[2] for k in keys})
    fig, axes = plt.subplots(max(1, len(cases)), max(1, len(Ns)), figsize=(4.6 * max(1, len(Ns)), 3.6 * max(1, len(cases))),
                             squeeze=False)
    for ax in axes.flat:
        ax.set_visible(False)
    for key in keys:
        ax = axes[cases.index((key[0], key[1]))][Ns.index(key[2])]
        ax.set_visible(True)
        # rows with wall time 0 repeat an earlier setting (served from the cache): not plotted
        sub = [r for r in rows if (r["t"], r["T"], r["N"]) == key and "err" in r and r["wall_s"] > 0.05]
        for (proto, knob) in sorted({(r["protocol"], r["knob"]) for r in sub}):
            pts = sorted((r["wall_s"], max(r["err"], 1e-6), r["value"]) for r in sub if (r["protocol"], r["knob"]) == (proto, knob))
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", color=styles[(proto, knob)], label=f"{proto}: {knob}")
            for w, e, v in pts:
                ax.annotate(f"{v:g}", (w, e), fontsize=5, xytext=(2, 2), textcoords="offset points")
        ax.axhline(1e-4, color="k", lw=0.5, ls="--")
        ax.set_title(f"t={key[0]}, T={key[1]}, N={key[2]}", fontsize=9)
        ax.set_xlabel("wall time of the D* search [s]")
        ax.set_ylabel("|D* - D*_ref| (1e-6 floor)")
    handles = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=max(1, len(handles)), fontsize=7)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(out / "error_vs_runtime.png", dpi=120)
    print((out / "error_vs_runtime.md").read_text())


if __name__ == "__main__":
    main()
