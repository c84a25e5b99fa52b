"""One look for every beadchain figure: sizes, fonts, mathtext labels with units, and saving
as PNG and PDF."""
from __future__ import annotations

from pathlib import Path

RC = {
    "font.size": 9, "axes.labelsize": 9, "axes.titlesize": 9, "legend.fontsize": 7, "xtick.labelsize": 8,
    "ytick.labelsize": 8, "mathtext.fontset": "dejavusans", "axes.grid": False, "savefig.bbox": "tight",
    "figure.dpi": 100, "lines.markersize": 4,
}
N_COLORS = {2: "tab:green", 4: "tab:orange", 62: "tab:blue"}

# axis labels: lengths in beam lengths L, strain dimensionless
SUM = r"$(t + T)\,/\,L$"
DSTAR = r"$D^*\,/\,L$"
LAMBDA = r"$\lambda = D^*/(t + T)$"
RATIO = r"$T/t$"
EPS = r"strain $\varepsilon$"


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(RC)
    return plt


def color(N: int) -> str:
    return N_COLORS.get(N, "tab:gray")


def save(fig, out: Path, stem: str, dpi: int = 150) -> dict:
    """``fig`` as out/stem.png and out/stem.pdf; returns {file name: path}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for ext in ("png", "pdf"):
        path = savefig(fig, out / f"{stem}.{ext}", dpi=dpi)
        paths[path.name] = path
    return paths


def savefig(fig, path, name: str = "out", **kw) -> Path:
    """``fig`` written to ``path`` through :mod:`beadchain.files` (never through a symlink, never
    over a file that is not a figure, nothing partial left); returns the path."""
    from ..files import atomic, output

    target = output(path, name, ours=_is_figure, what="figure")
    fmt = target.suffix.lstrip(".").lower() or "png"
    with atomic(target, name, "wb") as fh:
        fig.savefig(fh, format=fmt, **kw)
    return target


def _is_figure(path: Path) -> bool:
    """A PNG, PDF or GIF file (or an empty one): a figure to replace, not someone's other file."""
    from ..files import begins_with

    return begins_with(path, b"\x89PNG", b"%PDF", b"GIF8")
