"""Rows appended to a results CSV as they are made, so that an interrupted script keeps them."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Iterable, Sequence


def append_rows(path: Path, fields: Sequence[str], rows: Iterable[dict]) -> None:
    """Append ``rows`` to the CSV at ``path``, writing the header first if the file is new."""
    path = Path(path)
    first = not path.exists()
    with open(path, "a", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(fields))
        if first:
            wr.writeheader()
        wr.writerows(rows)
