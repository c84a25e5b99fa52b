#!/usr/bin/env python
"""Where an MD step's time goes: LAMMPS's own timing breakdown of the standalone input.

    python scripts/bench_step_profile.py [--case 62,0.04,0.06,0.1474,0.005 ...] [--steps 200000] \
        [--repeat 3] --out data/results/bench_step_profile

For each case (N, t, T, D, rate_factor) the standalone input that ``beadchain run --write-input``
writes is run with the ``lmp`` executable beside this Python: first to its first contact (as
written), then a fixed number of steps past it in contact.  LAMMPS's "MPI task timing breakdown"
of that stretch gives the seconds of each section (Pair: the Hertz contact; Bond: bonds and
angles; Modify: the fixes; Neigh, Comm, Output, Other) per MD step.  To attribute the Bond
section, the same stretch is run again with the bending's tabulated remainder left out (its two
angle types set to the cosine style with a zero constant) and with no bending at all: these
variants are *not* the model, they only split the measured cost.  Variants alternate within each
repeat; the table gives medians.

A fourth variant puts the whole bending into one ``fourier`` angle per joint, k_b (u + u^2/6) with
u = 1 + cos(theta) = 1 - cos(phi): singularity-free at the straight state like the cosine part, but
short of MODEL.md's k_b phi^2 / 2 by k_b phi^6 / 180 at leading order.  It is a candidate measured
for its cost, not the model.

Writes bench_step_profile.csv, .md and .png into --out.
"""
from __future__ import annotations

import argparse
import csv
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _report import pyplot, write_markdown

SECTIONS = ("Pair", "Bond", "Neigh", "Comm", "Output", "Modify", "Other")
VARIANTS = ("model", "cosine part only", "no bending", "fourier, one angle per joint")
# near D*, slow enough that the stretch stays in contact (the table shows it; the rate does not change
# the cost of a step)
DEFAULT_CASES = ("2,0.02,0.03,0.0603,0.001", "4,0.02,0.03,0.0599,0.001", "62,0.04,0.06,0.1474,0.005")


def lmp_binary() -> str:
    exe = Path(sys.executable).with_name("lmp")
    if not exe.exists():
        raise SystemExit("no lmp executable beside this Python (the lammps wheel installs one)")
    return str(exe)


def variant_text(text: str, variant: str) -> str:
    """The input with its bending altered for attribution only (see the module's note)."""
    if variant == "model":
        return text
    style = re.search(r"^angle_style\s+hybrid cosine table \S+ \d+$", text, re.M)
    if style is None:
        raise SystemExit("the input's bending is not the hybrid cosine + table this script splits")
    if variant == "cosine part only":  # the table's angle types get the zero style, which computes nothing
        text = text.replace(style.group(0), "angle_style     hybrid cosine zero")
        return re.sub(r"^angle_coeff\s+(\d+) table .*$", r"angle_coeff     \1 zero", text, flags=re.M)
    if variant == "fourier, one angle per joint":  # k_b (u + u^2/6), u = 1 + cos(theta): not MODEL.md's energy
        text = text.replace(style.group(0), "angle_style     hybrid fourier zero")
        text = re.sub(r"^angle_coeff\s+(\d+) cosine (\S+)$",
                      r"angle_coeff     \1 fourier \2 1.25 1.3333333333333333 0.083333333333333333", text, flags=re.M)
        return re.sub(r"^angle_coeff\s+(\d+) table .*$", r"angle_coeff     \1 zero", text, flags=re.M)
    text = text.replace(style.group(0), "angle_style     zero")
    text = re.sub(r"^angle_coeff\s+\d+ .*\n", "", text, flags=re.M)
    return text.replace("angle_style     zero", "angle_style     zero\nangle_coeff     *")


def stretch_input(text: str, steps: int) -> str:
    """Run to first contact as written, then ``steps`` steps in contact under a fresh timer."""
    head = text.split("# ==== run control")[0]
    return head + (
        "run             100000000 upto\n"
        "variable        eps_contact equal ${eps}\n"
        "unfix           push_thin\nunfix           push_thick\nunfix           touch\n"
        f"run             {steps}\n"
        'print           "beadchain-profile: eps ${eps_contact} ${eps} contact ${contact} state ${state}"\n')


def breakdown(log: str) -> dict:
    """The last run's seconds per section and its step count, from a LAMMPS log."""
    last = log.rsplit("Loop time of", 1)[1]
    steps = int(re.match(r"\s*\S+ on \d+ procs for (\d+) steps", last).group(1))
    out = {"steps": steps, "loop_s": float(last.split()[0])}
    m = re.search(r"^beadchain-profile: eps (\S+) (\S+) contact (\S+) state (\S+)", log, re.M)
    out.update(eps_from=float(m.group(1)), eps_to=float(m.group(2)), contact_at_end=int(float(m.group(3))),
               state_at_end=int(float(m.group(4))))
    for sec in SECTIONS:  # the avg time column (Other has no min column)
        m = re.search(rf"^{sec}\s+\|[^|]*\|\s*([0-9.eE+-]+)", last, re.M)
        out[sec] = float(m.group(1)) if m else 0.0
    return out


def measure(case: str, steps, repeat: int, lmp: str) -> list:
    import beadchain as bc
    from beadchain.engine.inputs import write_inputs

    N, t, T, D, rf = case.split(",")
    steps = steps or (1_000_000 if int(N) <= 4 else 200_000)
    scene = bc.Scene(t=float(t), T=float(T), N=int(N), D=float(D),
                     protocol=bc.Protocol(rate_factor=float(rf)))
    rows = []
    with tempfile.TemporaryDirectory(prefix="beadchain-profile-") as tmp:
        paths = write_inputs(scene, Path(tmp))
        text = paths["input"].read_text()
        for rep in range(repeat):
            for variant in VARIANTS:
                name = f"in.{VARIANTS.index(variant)}"
                (Path(tmp) / name).write_text(stretch_input(variant_text(text, variant), steps))
                subprocess.run([lmp, "-in", name, "-log", "log.txt", "-screen", "none"], cwd=tmp, check=True,
                               timeout=3600)
                b = breakdown((Path(tmp) / "log.txt").read_text())
                rows.append(dict(N=int(N), t=float(t), T=float(T), D=float(D), rate_factor=float(rf),
                                 variant=variant, repeat=rep, **b))
                print(f"N = {N} ({t}, {T}) {variant}: {1e6 * b['loop_s'] / b['steps']:.2f} us/step", flush=True)
    return rows


def report(rows: list, out: Path):
    cases = sorted({(r["N"], r["t"], r["T"], r["D"], r["rate_factor"]) for r in rows})

    def med(case, variant, key):
        sel = [r for r in rows if (r["N"], r["t"], r["T"], r["D"], r["rate_factor"]) == case and r["variant"] == variant]
        return statistics.median(1e6 * r[key] / r["steps"] for r in sel), len(sel)

    lines = ["# Where an MD step's time goes, in contact (`scripts/bench_step_profile.py`)", "",
             "LAMMPS's timing breakdown of a stretch of steps just after first contact, standalone input, `lmp` on one "
             "core, microseconds per MD step, median of the repeats. Bond = bonds + angles. The two variants below "
             "the model are not the model: the bending's tabulated remainder left out (its angle types given the "
             "zero style), or all bending left out; they only split the Bond section between stretching, the cosine "
             "part and the table (the contact, Pair, differs in them because the dynamics do). The fourth puts all "
             "bending into one `fourier` angle per joint, k_b (u + u²/6) with u = 1 - cos φ, short of MODEL.md's "
             "k_b φ²/2 by k_b φ⁶/180 at leading order: a candidate's cost, not the model.", "",
             "| N | (t, T) | D | rate_factor | variant | repeats | strain of the stretch | in contact at its end | "
             "total us/step | " + " | ".join(SECTIONS) + " |",
             "|---|---|---|---|---|---|---|---|---|" + "---|" * len(SECTIONS)]
    for case in cases:
        for variant in VARIANTS:
            total, n = med(case, variant, "loop_s")
            secs = [med(case, variant, s)[0] for s in SECTIONS]
            sel = [r for r in rows if (r["N"], r["t"], r["T"], r["D"], r["rate_factor"]) == case and r["variant"] == variant]
            span = f"{min(r['eps_from'] for r in sel):.5f} to {max(r['eps_to'] for r in sel):.5f}"
            touching = "yes" if all(r["contact_at_end"] for r in sel) else "no"
            lines.append(f"| {case[0]} | ({case[1]:g}, {case[2]:g}) | {case[3]:g} | {case[4]:g} | {variant} | {n} | {span} | "
                         f"{touching} | {total:.2f} | "
                         + " | ".join(f"{v:.2f}" for v in secs) + " |")
    lines += ["", "Share of the model's step (medians):", "",
              "| N | stretching (Bond, no bending) | bending, cosine part | bending, table remainder | contact (Pair) | fixes (Modify) | rest | model step / fourier step |",
              "|---|---|---|---|---|---|---|---|"]
    shares = {}
    for case in cases:
        total = med(case, "model", "loop_s")[0]
        b_model, b_cos, b_none = (med(case, v, "Bond")[0] for v in VARIANTS[:3])
        pair, modify = med(case, "model", "Pair")[0], med(case, "model", "Modify")[0]
        part = dict(stretching=b_none, cosine=b_cos - b_none, table=b_model - b_cos, contact=pair, fixes=modify)
        part["rest"] = total - sum(part.values())
        shares[case] = {k: v / total for k, v in part.items()}
        fourier = med(case, VARIANTS[3], "loop_s")[0]
        lines.append(f"| {case[0]} | " + " | ".join(f"{100 * shares[case][k]:.0f}%" for k in part)
                     + f" | {total / fourier:.2f} |")
    write_markdown(out / "bench_step_profile.md", lines)

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.2))
    keys = ("stretching", "cosine", "table", "contact", "fixes", "rest")
    labels = [f"N = {c[0]}" for c in cases]
    left = [0.0] * len(cases)
    for k in keys:
        vals = [100 * shares[c][k] for c in cases]
        ax.barh(labels, vals, left=left, label=k)
        left = [a + b for a, b in zip(left, vals)]
    ax.set_xlabel("share of an MD step in contact (%)")
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.25))
    fig.tight_layout()
    fig.savefig(out / "bench_step_profile.png", dpi=150)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", action="append", default=None, metavar="N,t,T,D,rate_factor")
    ap.add_argument("--steps", type=int, default=None,
                    help="MD steps of the stretch in contact [default: 1,000,000 for N <= 4, 200,000 above]")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default="results/bench_step_profile")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench_step_profile.csv"
    if not args.report_only:
        lmp = lmp_binary()
        rows = [r for case in (args.case or DEFAULT_CASES) for r in measure(case, args.steps, args.repeat, lmp)]
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    with open(path) as fh:
        rows = [{k: (v if k == "variant" else float(v)) for k, v in r.items()} for r in csv.DictReader(fh)]
    for r in rows:
        r["N"], r["contact_at_end"] = int(r["N"]), int(r["contact_at_end"])
    report(rows, out)


if __name__ == "__main__":
    main()
