"""Where beadchain's shipped files and its cache live.

The runtime data (this model's measured lambda, the paper's reference values) are the package's
own folder ``beadchain/data/``.  Installed, the templates are the package data
``beadchain.lammps_templates`` (mapped from the repository's top-level ``lammps_templates/``); in a
source checkout that is not installed, or shadows the installed package, they are read from that
folder directly.
"""
from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from importlib import resources
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent
DATA_DIR = Path(__file__).resolve().parent / "data"  # the runtime data, inside the package


def package_dir(package: str, folder: str, marker: str) -> Path:
    """The folder of ``package``'s files (checked by the presence of ``marker``): the checkout's
    own folder where this code runs from a source checkout (so that a checkout on the path, in
    front of an installed copy, reads its own templates and data), else the installed data."""
    if (_REPO / folder / marker).is_file():
        return _REPO / folder
    try:
        found = Path(str(resources.files(package)))
        if (found / marker).is_file():
            return found
    except ModuleNotFoundError:
        pass
    return _REPO / folder


def data_json(name: str, default=None):
    """A JSON file of beadchain/data/; ``default`` when it is missing (None: raise)."""
    path = DATA_DIR / name
    if not path.is_file():
        if default is None:
            raise FileNotFoundError(f"{name} not found in beadchain's data")
        return default
    return json.loads(path.read_text())


def cache_dir() -> Path:
    """The folder of the run and approach caches: $BEADCHAIN_CACHE, else ~/.cache/beadchain.

    $BEADCHAIN_CACHE names a folder (runs.jsonl and the approach paths go in it): a path that is a
    file, or that ends in .jsonl, is refused with the reason (it would otherwise be made a folder
    of that name, holding a runs.jsonl of its own)."""
    raw = os.environ.get("BEADCHAIN_CACHE")
    path = Path(os.path.expanduser(raw or os.path.join("~", ".cache", "beadchain")))
    if raw and (path.suffix.lower() == ".jsonl" or (os.path.lexists(path) and not path.is_dir())):
        from .errors import ParameterError

        raise ParameterError("BEADCHAIN_CACHE", raw, "names the cache folder (runs.jsonl and the approach paths go "
                             "in it), not a file: give a folder, or pass a run-cache file as --cache")
    return path


# the modules that decide what a run gives: the model's constants, the numerics, the input
# writer, the engine drivers and the outcome rule (not the search, the CLI or the plots)
ENGINE_MODULES = ("model/energy.py", "model/theory.py", "model/scene.py", "model/outcome.py",
                  "engine/numerics.py", "engine/inputs.py", "engine/runner.py", "engine/driver.py",
                  "engine/protocols.py", "engine/dynamic.py",
                  "engine/continuation.py", "engine/forcefield.py", "engine/approach.py", "engine/result.py",
                  "engine/lammps.py")


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A hash of everything besides the scene that determines a run's result: the LAMMPS
    templates, the engine's source (ENGINE_MODULES: model constants, numerics, the input
    writer, the drivers and the outcome rule) and the LAMMPS version.  Cache keys carry it, so
    a change in any of them misses the cache instead of silently reusing old runs."""
    from .engine.lammps import lammps_version

    h = hashlib.sha256()
    templates = package_dir("beadchain.lammps_templates", "lammps_templates", "scene.in.j2")
    code = Path(__file__).resolve().parent
    files = sorted(templates.glob("*.j2")) + [code / name for name in ENGINE_MODULES]
    for path in files:
        h.update(str(path.relative_to(path.parent.parent) if path.suffix == ".py" else path.name).encode())
        h.update(path.read_bytes())
    h.update(lammps_version().encode())
    return h.hexdigest()[:20]
