"""Checking a LAMMPS text dump before anything trusts it.

:func:`scan_dump` walks the file once, frame by frame (``ITEM: TIMESTEP``, ``NUMBER OF
ATOMS``, ``BOX BOUNDS``, ``ATOMS``), and raises :class:`DumpError` for a file that is not
a dump, is empty, or ends inside a frame (a run killed mid-write).  It returns what the
sidecar records (atoms, frames, last step, box), so a reader can hold the two against each
other: a dump and a sidecar that do not belong together are refused, never read.
"""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

from ..errors import BeadchainError

SIDECAR_KEYS = ("scene", "n_atoms", "n_frames", "last_step", "box", "sha256")


class DumpError(BeadchainError, ValueError):
    """A trajectory file that is not a complete beadchain dump, or disagrees with its sidecar."""


def scan_dump(path) -> dict:
    path = Path(path)
    n_frames, n_atoms, last_step, box = 0, None, None, None
    try:
        fh = open(path, "r", encoding="utf-8", errors="strict")
    except OSError as exc:
        raise DumpError(f"cannot read the dump {path}: {exc.strerror}") from None
    with fh:
        try:
            while True:
                line = fh.readline()
                if not line:
                    break
                if not line.strip():
                    continue
                if line.strip() != "ITEM: TIMESTEP":
                    raise DumpError(f"{path} is not a LAMMPS dump: expected 'ITEM: TIMESTEP' at frame {n_frames + 1}, "
                                    f"found {line.strip()[:60]!r}")
                step = _int(fh.readline(), path, n_frames, "timestep")
                if fh.readline().strip() != "ITEM: NUMBER OF ATOMS":
                    raise DumpError(f"{path}: frame {n_frames + 1} is cut or malformed (no NUMBER OF ATOMS)")
                n = _int(fh.readline(), path, n_frames, "number of atoms")
                if n_atoms is not None and n != n_atoms:
                    raise DumpError(f"{path}: frame {n_frames + 1} has {n} atoms, the first frame {n_atoms}")
                if not fh.readline().startswith("ITEM: BOX BOUNDS"):
                    raise DumpError(f"{path}: frame {n_frames + 1} is cut or malformed (no BOX BOUNDS)")
                bounds = [fh.readline().split()[:2] for _ in range(3)]
                if any(len(b) < 2 for b in bounds):
                    raise DumpError(f"{path}: frame {n_frames + 1} is cut inside its box bounds")
                header = fh.readline()
                if not header.startswith("ITEM: ATOMS"):
                    raise DumpError(f"{path}: frame {n_frames + 1} is cut or malformed (no ATOMS)")
                width = len(header.split()) - 2
                for k in range(n):
                    row = fh.readline()
                    if not row.endswith("\n") or len(row.split()) != width:
                        raise DumpError(f"{path}: frame {n_frames + 1} is cut after {k} of {n} atoms "
                                        "(the run was stopped while writing it)")
                if box is None:
                    box = [[float(v) for v in b] for b in bounds]
                n_atoms, last_step = n, step
                n_frames += 1
        except UnicodeDecodeError:
            raise DumpError(f"{path} is not a LAMMPS text dump (binary content)") from None
        except ValueError as exc:
            if isinstance(exc, DumpError):
                raise
            raise DumpError(f"{path}: malformed numbers in frame {n_frames + 1}") from None
    if n_frames == 0:
        raise DumpError(f"{path} holds no frame (empty, or not a LAMMPS dump)")
    return dict(n_atoms=n_atoms, n_frames=n_frames, last_step=last_step, box=box)


def _int(line: str, path: Path, frame: int, what: str) -> int:
    try:
        return int(line.strip())
    except ValueError:
        raise DumpError(f"{path}: frame {frame + 1} is cut or malformed ({what} {line.strip()[:30]!r})") from None


def digest(path, meta: dict) -> str:
    """SHA-256 of a dump's bytes and of its sidecar's content (all but this digest): an edit of
    either (a scene's D or t, a frame) no longer matches."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    h.update(json.dumps({k: v for k, v in meta.items() if k != "sha256"}, sort_keys=True).encode())
    return h.hexdigest()


def check_sidecar(path, meta: dict, info: dict) -> None:
    """Raise DumpError unless the sidecar ``meta`` describes the dump whose scan is ``info``: every
    key it must hold present, atoms, frames, last step and box equal, and its digest that of both
    files as written (an edited scene, a frame rewritten)."""
    missing = [k for k in SIDECAR_KEYS if k not in meta]
    if missing:
        raise DumpError(f"{path}: its sidecar lacks {', '.join(missing)}: not a sidecar this version wrote "
                        "(rerun `beadchain run --dump`)")
    expected_atoms = 2 * (int(meta["scene"]["N"]) + 3)
    if info["n_atoms"] != expected_atoms:
        raise DumpError(f"{path}: {info['n_atoms']} atoms, but its sidecar's scene (N = {meta['scene']['N']}) has "
                        f"{expected_atoms}: the sidecar belongs to another run")
    for key in ("n_atoms", "n_frames", "last_step"):
        if meta[key] != info[key]:
            raise DumpError(f"{path}: {key} = {info[key]}, its sidecar says {meta[key]}: the two files do not belong "
                            "together (a stale sidecar, or a dump cut or rewritten after the run)")
    if meta["box"] is not None:
        if not all(math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
                   for ra, rb in zip(meta["box"], info["box"]) for a, b in zip(ra, rb)):
            raise DumpError(f"{path}: its box differs from the sidecar's: the two files do not belong together")
    if meta["sha256"] != digest(path, meta):
        raise DumpError(f"{path}: the dump or its sidecar was changed after the run (their digest differs): "
                        "the outcome would be derived from a scene the run did not have")
