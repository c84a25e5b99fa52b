"""Finished runs by scene, in an append-only JSON-lines file.

A run's key is its scene (with its protocol) and the code fingerprint (templates, engine
source, LAMMPS version: :func:`beadchain._resources.code_fingerprint`), so a change in a
template or a model constant misses the cache.  ``RunCache(None)`` keeps runs in memory only.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Dict, Optional

from .._resources import cache_dir, code_fingerprint
from ..errors import ParameterError
from ..model.scene import Scene


class RunCache:
    """Finished runs by scene, in an append-only JSON-lines file (safe to interrupt).

    Lines that are not a complete record (cut short by a kill, junk, binary) are skipped on
    reading; every record is written on a line of its own, so a cut line never swallows the
    next record.  A cache that cannot be written is refused up front, before any run.
    """

    def __init__(self, path: Optional[Path]):
        from ..files import output, read_bytes

        if path is not None and not isinstance(path, (str, os.PathLike)):
            raise ParameterError("cache", path, "must be a file path (or None: runs kept in memory only)")
        self.path = Path(os.path.expanduser(str(path))) if path else None
        self.data: Dict[str, dict] = {}
        self.skipped = 0
        self.failed: Optional[str] = None  # why the file stopped taking runs (a full disk)
        if self.path is None:
            return
        if self.path.is_dir():
            raise ParameterError("cache", str(self.path), "is a folder; give a file path (runs.jsonl)")
        if os.path.lexists(self.path):
            output(self.path, "cache", what="run cache")  # not a symlink, a device or a FIFO
            raw = read_bytes(self.path, "cache")
            if raw.startswith(b"SQLite format 3\x00"):
                raise ParameterError("cache", str(self.path), "is an SQLite database (a sweep's --db?), not a run "
                                     "cache; give a .jsonl file of its own")
            lines = raw.decode("utf-8", errors="replace").splitlines()
            for line in lines:
                try:
                    rec = json.loads(line)
                    key, result = rec["key"], rec["result"]
                    if not isinstance(key, str) or not isinstance(result, dict) or "outcome" not in result:
                        raise ValueError(line)
                    self.data[key] = result
                except (ValueError, KeyError, TypeError):
                    self.skipped += bool(line.strip())  # a line cut short by a kill, or junk: ignore it
            if not self.data and self.skipped and not any(line.startswith('{"key"') for line in lines):
                # nothing of ours in it: another program's file (a pairs CSV, a log), not to append to
                raise ParameterError("cache", str(self.path), f"holds {self.skipped} lines and no beadchain run: not "
                                     "a run cache; give a file of its own (it is created)")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "ab"):
                pass
        except OSError as exc:
            raise ParameterError("cache", str(self.path), f"cannot be written ({exc.strerror}); "
                                 "give another --cache or --no-cache") from None

    @staticmethod
    def key(scene: Scene) -> str:
        # templates, code and LAMMPS version are part of the key: a run made by others is not reused
        return json.dumps(dict(scene.equivalent().to_dict(), code=code_fingerprint()), sort_keys=True)

    def get(self, scene: Scene) -> Optional[dict]:
        return self.data.get(self.key(scene))

    def put(self, scene: Scene, result: dict):
        k = self.key(scene)
        self.data[k] = result
        if self.path and not self.failed:
            try:
                self._append(k, result)
            except OSError as exc:
                # the run is kept (in memory, for this search); only its reuse by a later one is lost
                import sys

                self.failed = str(exc.strerror or exc)
                why = "the disk is full" if exc.errno == 28 else f"it cannot be written ({self.failed})"
                print(f"warning: the run cache {self.path} stops here: {why}; runs from now on are kept in memory "
                      "only (a repeated search runs them again)", file=sys.stderr)

    def _append(self, k: str, result: dict):
        with open(self.path, "a+b") as fh:
            fh.seek(0, os.SEEK_END)
            lead = b""
            if fh.tell() > 0:  # a record cut without its newline: start this one on a new line
                fh.seek(-1, os.SEEK_END)
                lead = b"" if fh.read(1) == b"\n" else b"\n"
            fh.seek(0, os.SEEK_END)
            fh.write(lead + (json.dumps({"key": k, "result": result}) + "\n").encode())
            fh.flush()
            os.fsync(fh.fileno())


def default_cache_path() -> Path:
    return cache_dir() / "runs.jsonl"
