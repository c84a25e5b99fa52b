"""Rows appended to a results CSV as they are made, so that an interrupted script keeps them."""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Iterable, Optional, Sequence


def append_rows(path: Path, fields: Sequence[str], rows: Iterable[dict]) -> None:
    """Append ``rows`` to the CSV at ``path``, writing the header first if the file is new."""
    path = Path(path)
    first = not path.exists()
    with open(path, "a", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(fields))
        if first:
            wr.writeheader()
        wr.writerows(rows)


def case_key(row: dict) -> tuple:
    """(N, t, T) of a results row or record, as numbers: the key a script resumes by."""
    return int(row["N"]), float(row["t"]), float(row["T"])


def regime_pairs(path: Path, Ns) -> dict:
    """(N, t, T) -> the converged reference D* (or None) of the rows of a regimes.csv for the N in
    ``Ns``, ordered by N, T/t and t + T."""
    out = {}
    for r in read_rows(path):
        if int(r["N"]) in Ns:
            out[case_key(r)] = float(r["ref_dstar"]) if r.get("ref_dstar") else None
    return dict(sorted(out.items(), key=lambda kv: (kv[0][0], kv[0][2] / kv[0][1], kv[0][1] + kv[0][2])))


def read_rows(path: Path) -> list:
    """The rows of the CSV at ``path`` (none if it does not exist yet)."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def final_brackets(paths: Iterable[Path], regimes: Optional[Path] = None) -> dict:
    """(N, t, T) -> the record of the last default ('early') search of that case in the
    bench_dstar.jsonl files ``paths`` (scripts/bench_dstar.py): its bracket, err and settings;
    with ``regimes``, also the rows of that regimes.csv that keep the default's final_protocol
    (scripts/regimes.py) and are not in the jsonl files: their D*, bracket and those settings."""
    out = {}
    for path in paths:
        for line in Path(path).read_text().splitlines():
            rec = json.loads(line)
            if rec.get("mode", "early") == "early":
                out[case_key(rec)] = rec
    for r in read_rows(Path(regimes)) if regimes else []:
        if r.get("final_protocol") and case_key(r) not in out:
            out[case_key(r)] = dict(dstar=float(r["dstar"]), lo=float(r["lo"]), hi=float(r["hi"]),
                                    protocol=json.loads(r["final_protocol"]))
    return out
