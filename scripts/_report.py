"""The outputs every benchmark script writes: its markdown table (also printed) and a figure."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence


def write_markdown(path: Path, lines: Sequence[str]) -> None:
    """Write ``lines`` to ``path`` as one markdown file and print them."""
    text = "\n".join(lines)
    Path(path).write_text(text + "\n")
    print(text)


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (figures go to files only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
