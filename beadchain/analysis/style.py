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
        path = out / f"{stem}.{ext}"
        fig.savefig(path, dpi=dpi)
        paths[path.name] = path
    return paths
