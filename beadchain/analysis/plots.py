"""Figures of a run (paper's Fig. 1a,b and 5b) and of the pitchfork (Fig. 5c)."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


COLORS = {"thin": "tab:blue", "thick": "tab:red"}


def trajectory_figures(traj, out: Path, animation: bool = True) -> dict:
    from . import style

    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    d = traj.derive()
    s = traj.series()
    eps = traj.eps
    paths = {}
    # ---- shapes at eps = 0, at contact, just before and just after the snap
    moments = [("eps = 0", 0)]
    if d["frame_contact"] is not None:
        moments.append(("contact", d["frame_contact"]))
    if d["eps_snap"] is not None:
        i = int(np.searchsorted(eps, d["eps_snap"]))
        moments += [("before snap", max(0, i - 1)), ("after snap", min(len(eps) - 1, d["frame_decided"]))]
    fig, axes = plt.subplots(1, len(moments), figsize=(2.6 * len(moments), 4.2), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, (label, k) in zip(axes, moments):
        for name in ("thin", "thick"):
            r = traj.beam(name)[k]
            tau = traj.scene.t if name == "thin" else traj.scene.T
            ax.plot(r[:, 0], r[:, 1], "-", color=COLORS[name], lw=0.8)
            for x, y in r:
                ax.add_patch(plt.Circle((x, y), tau / 2, color=COLORS[name], alpha=0.35, lw=0))
        ax.set_aspect("equal")
        ax.set_xlim(-0.5 * traj.scene.D - 0.15, 0.5 * traj.scene.D + 0.15)
        ax.set_title(f"{label}\neps = {eps[k]:.4f}", fontsize=9)
        ax.set_xlabel("x / L")
    axes[0].set_ylabel("y / L")
    fig.suptitle(f"t={traj.scene.t}, T={traj.scene.T}, N={traj.scene.N}, D={traj.scene.D}: {d['outcome']}", fontsize=10)
    fig.tight_layout()
    paths["shapes"] = style.savefig(fig, out / "shapes.png", dpi=130)
    plt.close(fig)
    # ---- centre nodes and mean deflections against strain
    xc_thin, xc_thick = traj.centre_x()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    a1.plot(eps, xc_thin, color=COLORS["thin"], label="thin, centre node")
    a1.plot(eps, xc_thick, color=COLORS["thick"], label="thick, centre node")
    a2.plot(eps, s[:, 1], color=COLORS["thin"], label="thin, mean deflection")
    a2.plot(eps, s[:, 2], color=COLORS["thick"], label="thick, mean deflection")
    for ax in (a1, a2):
        if d["eps_contact"] is not None:
            ax.axvline(d["eps_contact"], color="k", ls=":", lw=0.8, label="contact")
        if d["eps_snap"] is not None:
            ax.axvline(d["eps_snap"], color="k", ls="--", lw=0.8, label="snap")
        ax.set_xlabel("strain eps")
        ax.legend(fontsize=7)
    a1.set_ylabel("x / L")
    a2.set_ylabel("x - x_clamp / L")
    fig.tight_layout()
    paths["centre_nodes"] = style.savefig(fig, out / "centre_nodes.png", dpi=130)
    plt.close(fig)
    if animation:
        paths.update(animate(traj, out))
    return paths


def animate(traj, out: Path, max_frames: int = 120) -> dict:
    """The run as a GIF (and MP4 where ffmpeg exists): labelled axes, limits that hold every
    bead of every frame, clamps included."""
    from matplotlib import animation

    from . import style

    plt = style.pyplot()
    idx = np.unique(np.linspace(0, len(traj.eps) - 1, min(max_frames, len(traj.eps))).astype(int))
    fig, ax = plt.subplots(figsize=(3.4, 4.6))
    lines = {n: ax.plot([], [], "o-", color=COLORS[n], ms=2, lw=1, label=f"{n} beam")[0] for n in ("thin", "thick")}
    # limits from every bead of every shown frame, the clamp pairs included, plus a bead radius
    allpos = np.concatenate([traj.beam(n)[idx].reshape(-1, 2) for n in lines])
    pad = 0.5 * traj.scene.T + 0.02
    ax.set_xlim(allpos[:, 0].min() - pad, allpos[:, 0].max() + pad)
    ax.set_ylim(allpos[:, 1].min() - pad, allpos[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x\,/\,L$")
    ax.set_ylabel(r"$y\,/\,L$")
    ax.legend(loc="upper right")
    title = ax.set_title("")

    def frame(k):
        for n in lines:
            r = traj.beam(n)[k]
            lines[n].set_data(r[:, 0], r[:, 1])
        title.set_text(rf"$\varepsilon$ = {traj.eps[k]:.4f}")
        return list(lines.values()) + [title]

    from ..files import output, staged

    anim = animation.FuncAnimation(fig, frame, frames=idx, blit=False)
    paths = {"gif": output(out / "animation.gif", "out", ours=style._is_figure, what="animation")}
    with staged(paths["gif"], "out") as tmp:
        anim.save(tmp, writer=animation.PillowWriter(fps=15))
    if shutil.which("ffmpeg"):
        paths["mp4"] = output(out / "animation.mp4", "out", ours=_is_mp4, what="animation")
        with staged(paths["mp4"], "out") as tmp:
            anim.save(tmp, writer=animation.FFMpegWriter(fps=15))
    plt.close(fig)
    return paths


def _is_mp4(path: Path) -> bool:
    with open(path, "rb") as fh:
        head = fh.read(12)
    return head == b"" or head[4:8] == b"ftyp"


def pitchfork_figure(trajs, labels, out: Path) -> Path:
    """Mean position <x> = (x_1 + x_2)/2 of the two centre nodes against strain, per run."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3.8))
    for traj, label in zip(trajs, labels):
        x1, x2 = traj.centre_x()
        ax.plot(traj.eps, 0.5 * (x1 + x2), label=label)
    ax.set_xlabel("strain eps")
    ax.set_ylabel("<x> = (x_1 + x_2)/2")
    ax.legend(fontsize=8)
    fig.tight_layout()
    from . import style

    out.parent.mkdir(parents=True, exist_ok=True)
    style.savefig(fig, out, dpi=130)
    plt.close(fig)
    return out


def lambda_figures(rows, fits: dict, paper: dict, out: Path, max_sum: float) -> dict:
    """D* against t + T per N with the fit and the paper's line (Fig. 4b-d), the collapse
    D*/(t+T) against T/t for every N with error bars, the paper's lambda_N, the Bellini-truss
    value and FEM, and D* over the (t, T) plane (Fig. 4a); PNG and PDF each."""
    from ..model import theory
    from . import style

    plt = style.pyplot()
    Ns = sorted({r["N"] for r in rows})
    paths = {}
    fig, axes = plt.subplots(1, len(Ns), figsize=(3.4 * len(Ns), 3.0), squeeze=False)
    for ax, N in zip(axes[0], Ns):
        sel = [r for r in rows if r["N"] == N]
        s = np.array([r["t"] + r["T"] for r in sel])
        d = np.array([r["dstar"] for r in sel])
        e = np.array([r.get("err") or 0.0 for r in sel])
        clean = np.array([bool(r.get("clean", 1)) for r in sel])
        fitted = (s < max_sum) & clean
        c = style.color(N)
        ax.errorbar(s[fitted], d[fitted], yerr=e[fitted], fmt="o", color=c, label="this model (fitted)")
        if np.any(~clean):
            ax.errorbar(s[~clean], d[~clean], yerr=e[~clean], fmt="o", mfc="none", color="gray",
                        label="contact before thick buckles (not fitted)")
        if np.any(clean & (s >= max_sum)):
            ax.plot(s[clean & (s >= max_sum)], d[clean & (s >= max_sum)], "s", mfc="none", color=c,
                    label=rf"$t+T \geq {max_sum}$ (not fitted)")
        grid = np.linspace(0, max(s.max(), max_sum) * 1.05, 50)
        if N in fits:
            f = fits[N]
            ax.plot(grid, f["lambda"] * grid, "-", color=c, lw=1,
                    label=rf"fit $\lambda$ = {f['lambda']:.4f} $\pm$ {f['se']:.4f}")
        ref = paper.get("bead_chain", {}).get(str(N))
        if ref:
            ax.plot(grid, ref["lambda"] * grid, "--", color="k", lw=1, label=rf"paper $\lambda$ = {ref['lambda']}")
        ax.set_xlabel(style.SUM)
        ax.set_ylabel(style.DSTAR)
        ax.set_title(f"$N$ = {N}")
        ax.legend()
    fig.tight_layout()
    paths.update(style.save(fig, out, "dstar_vs_sum"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    for N in Ns:
        sel = [r for r in rows if r["N"] == N and bool(r.get("clean", 1))]
        ratio = np.array([r["T"] / r["t"] for r in sel])
        lam = np.array([r["dstar"] / (r["t"] + r["T"]) for r in sel])
        e = np.array([(r.get("err") or 0.0) / (r["t"] + r["T"]) for r in sel])
        c = style.color(N)
        ax.errorbar(ratio, lam, yerr=e, fmt="o", color=c, label=f"$N$ = {N}")
        ref = paper.get("bead_chain", {}).get(str(N))
        if ref:
            ax.axhline(ref["lambda"], ls="--", lw=0.8, color=c)
        ax.axhline(0.5 + (theory.xi(N) / 2) ** 0.5, ls=":", lw=0.8, color=c)
    fem = paper.get("fem")
    if fem:
        ax.axhline(fem["lambda"], ls="-.", lw=0.8, color="k", label=f"FEM {fem['lambda']}")
    ax.plot([], [], "k--", lw=0.8, label="paper, bead chains")
    ax.plot([], [], "k:", lw=0.8, label=r"Bellini truss $1/2 + \sqrt{\xi_N/2}$")
    ax.set_xlabel(style.RATIO)
    ax.set_ylabel(style.LAMBDA)
    ax.legend(ncol=2)
    fig.tight_layout()
    paths.update(style.save(fig, out, "lambda_collapse"))
    plt.close(fig)

    fig, axes = plt.subplots(1, len(Ns), figsize=(3.4 * len(Ns), 3.0), squeeze=False)
    for ax, N in zip(axes[0], Ns):
        sel = [r for r in rows if r["N"] == N]
        sc = ax.scatter([r["t"] for r in sel], [r["T"] for r in sel], c=[r["dstar"] for r in sel], cmap="viridis", s=40)
        fig.colorbar(sc, ax=ax, label=style.DSTAR)
        ax.set_xlabel(r"$t\,/\,L$")
        ax.set_ylabel(r"$T\,/\,L$")
        ax.set_title(f"$N$ = {N}")
    fig.tight_layout()
    paths.update(style.save(fig, out, "dstar_plane"))
    plt.close(fig)
    return paths


def shape_figures(rows, out: Path, N: int = 62) -> dict:
    """lambda_N against T/t coloured by the thick beam's shape at its snap (the lower bracket
    end: its largest antisymmetric amplitude through the snap over its buckled symmetric one,
    0 for a symmetric snap; open markers where that is under half, filled where over), and
    each beam's snap strain over Pandey's 6.73 tau^2 against T/t; PNG and PDF.

    ``rows`` are flat snap-shape rows (:meth:`beadchain.study.shapes.SnapShapes.row`) with err."""
    from . import style

    plt = style.pyplot()
    sel = sorted((r for r in rows if r["N"] == N and r.get("thick_anti_over_sym_lo") is not None),
                 key=lambda r: r["ratio"])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(7.6, 3.0))
    x = np.array([r["ratio"] for r in sel])
    y = np.array([r["lambda"] for r in sel])
    e = np.array([(r.get("err") or 0.0) / (r["t"] + r["T"]) for r in sel])
    a = np.array([r["thick_anti_over_sym_lo"] for r in sel])
    ax1.errorbar(x, y, yerr=e, fmt="none", ecolor="0.6", lw=0.8, zorder=1)
    asym = a > 0.5
    sc = None
    for mask, label, face in ((asym, "asymmetric (> 0.5)", True), (~asym, "symmetric (< 0.5)", False)):
        if np.any(mask):
            sc = ax1.scatter(x[mask], y[mask], c=a[mask], cmap="coolwarm", vmin=0.0, vmax=1.0, s=28, zorder=2,
                             edgecolors="k", linewidths=0.6, marker="o" if face else "s", label=f"thick beam {label}")
    if sc is not None:
        fig.colorbar(sc, ax=ax1, label="thick beam at its snap: antisym. / sym.")
    ax1.set_xlabel(style.RATIO)
    ax1.set_ylabel(style.LAMBDA)
    ax1.set_title(f"$N$ = {N}")
    ax1.legend()
    for key, marker, label in (("thick_eps_snap_over_pandey", "s", r"thick beam, $\varepsilon_s / 6.73\,T^2$"),
                               ("thin_eps_snap_over_pandey", "^", r"thin beam, $\varepsilon_s / 6.73\,t^2$")):
        pts = [r for r in sel if r.get(key) is not None]
        ax2.plot([r["ratio"] for r in pts], [r[key] for r in pts], marker, mfc="none", label=label)
    ax2.axhline(1.0, color="k", lw=0.8, ls="--", label="Pandey et al. threshold")
    ax2.set_yscale("log")
    ax2.set_xlabel(style.RATIO)
    ax2.set_ylabel(r"$\varepsilon_s\,/\,(6.73\,\tau^2)$")
    ax2.legend()
    fig.tight_layout()
    paths = style.save(fig, out, f"snap_shapes_n{N}")
    plt.close(fig)
    return paths


def lambda_vs_N_figure(rows, extrapolations: dict, out: Path, reference: dict) -> dict:
    """lambda_N against 1/N for each pair, with the two power-law extrapolations and their
    N -> infinity value, beside FEM and experiment; PNG and PDF."""
    from . import style

    plt = style.pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    pairs = sorted({(r["t"], r["T"]) for r in rows})
    for k, (t, T) in enumerate(pairs):
        sel = sorted((r for r in rows if (r["t"], r["T"]) == (t, T)), key=lambda r: r["N"])
        x = np.array([1.0 / r["N"] for r in sel])
        y = np.array([r["dstar"] / (t + T) for r in sel])
        e = np.array([r["err"] / (t + T) for r in sel])
        c = f"C{k}"
        ax.errorbar(x, y, yerr=e, fmt="o", color=c, label=f"$(t, T)$ = ({t:g}, {T:g})")
        ex = extrapolations.get((t, T))
        if ex:
            grid = np.linspace(0, x.max() * 1.05, 100)
            for f, ls in zip(ex["fits"], ("-", ":")):
                ax.plot(grid, f["lambda_inf"] + f["a"] * grid ** f["p"], ls, color=c, lw=0.8)
            ax.errorbar([0.0], [ex["lambda_inf"]], yerr=[ex["uncertainty"]], fmt="D", color=c, capsize=3,
                        label=rf"$N\to\infty$: {ex['lambda_inf']:.4f} $\pm$ {ex['uncertainty']:.4f}")
    for name, ls in (("fem", "-."), ("experiment", "--")):
        ref = reference.get(name)
        if ref:
            ax.axhspan(ref["lambda"] - ref["err"], ref["lambda"] + ref["err"], color="k", alpha=0.12)
            ax.axhline(ref["lambda"], color="k", ls=ls, lw=0.8, label=f"{name} {ref['lambda']} $\\pm$ {ref['err']}")
    ax.plot([], [], "k-", lw=0.8, label=r"fit $\lambda_\infty + a/N$")
    ax.plot([], [], "k:", lw=0.8, label=r"fit $\lambda_\infty + a/N^2$")
    ax.set_xlabel(r"$1/N$")
    ax.set_ylabel(r"$\lambda_N = D^*/(t + T)$")
    ax.set_xlim(left=-0.005)
    ax.legend(fontsize=6)
    fig.tight_layout()
    paths = style.save(fig, out, "lambda_vs_N")
    plt.close(fig)
    return paths
