#!/usr/bin/env python
"""Simulated N = 2 D*/(t + T) against t + T, beside the Bellini-truss constant 1/2 + sqrt(xi_2/2).

    python scripts/bellini_figure.py --db results/paper/results.sqlite [--out results/paper]

Reads the N = 2 rows of a sweep database (scripts/reproduce_paper.py writes one), and adds
the leading-order prediction of the discrete chain's own xi_2 (= 1 for MODEL.md's
constants, so 1.2071), computed by beadchain.model.theory both from the closed form and from the
discriminant of the pair's quartic energy; the paper's lambda_2 = 1.1542 is drawn for
comparison.  Writes bellini_n2.png and bellini_n2.md.
"""
from __future__ import annotations

import argparse
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    import numpy as np

    from beadchain.model import theory
    from beadchain.analysis.plots import _plt
    from beadchain.study.sweep import paper_reference, read_rows

    rows = sorted((r for r in read_rows(args.db) if r["N"] == 2 and r["status"] == "ok"), key=lambda r: r["t"] + r["T"])
    out = Path(args.out or Path(args.db).parent)
    s = np.array([r["t"] + r["T"] for r in rows])
    lam = np.array([r["dstar"] / (r["t"] + r["T"]) for r in rows])
    err = np.array([(r["err"] or 0) / (r["t"] + r["T"]) for r in rows])
    ratio = np.array([r["T"] / r["t"] for r in rows])
    clean = np.array([bool(r.get("clean", 1)) for r in rows])
    lam_theory = 0.5 + np.sqrt(theory.xi(2) / 2)
    lam_disc = theory.bellini_pitchfork(0.026, 0.072, theory.xi(2))[0] / 0.098
    paper = paper_reference()["bead_chain"]["2"]["lambda"]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    sc = ax.scatter(s[clean], lam[clean], c=ratio[clean], cmap="viridis", label="simulated, clean", zorder=3)
    ax.scatter(s[~clean], lam[~clean], facecolors="none", edgecolors="gray", label="simulated, contact before thick buckles")
    ax.errorbar(s, lam, yerr=err, fmt="none", ecolor="k", lw=0.5)
    fig.colorbar(sc, ax=ax, label="T / t")
    ax.axhline(lam_theory, color="tab:red", label=f"Bellini, xi_2 = {theory.xi(2):.3g}: {lam_theory:.4f}")
    ax.axhline(paper, color="k", ls="--", lw=0.8, label=f"paper's bead chains: {paper}")
    ax.set_xlabel("t + T")
    ax.set_ylabel("D* / (t + T)")
    ax.set_title("N = 2")
    ax.legend(fontsize=7)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "bellini_n2.png", dpi=130)
    lines = ["| t | T | t+T | T/t | D*/(t+T) | clean |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['t']} | {r['T']} | {a:.3f} | {q:.2f} | {b:.4f} | {bool(c)} |" for r, a, q, b, c in zip(rows, s, ratio, lam, clean)]
    lines += ["", f"Bellini truss, xi_2 = {theory.xi(2):.6g}: closed form {lam_theory:.5f}, discriminant route {lam_disc:.5f}; "
              f"paper's bead chains {paper}"]
    (out / "bellini_n2.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
