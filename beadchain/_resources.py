"""Where beadchain's shipped files and its cache live.

Installed, the templates and data are the package data ``beadchain.lammps_templates`` and
``beadchain.data`` (mapped from the repository's top-level ``lammps_templates/`` and
``data/``); in a source checkout that is not installed, or shadows the installed package,
they are read from those folders directly.
"""
from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent


def package_dir(package: str, folder: str, marker: str) -> Path:
    """The folder of ``package``'s files (checked by the presence of ``marker``)."""
    try:
        found = Path(str(resources.files(package)))
        if (found / marker).is_file():
            return found
    except ModuleNotFoundError:
        pass
    return _REPO / folder


def data_json(name: str, default=None):
    """A JSON file of beadchain.data; ``default`` when it is missing (None: raise)."""
    path = package_dir("beadchain.data", "data", name) / name
    if not path.is_file():
        if default is None:
            raise FileNotFoundError(f"{name} not found in beadchain's data")
        return default
    return json.loads(path.read_text())


def cache_dir() -> Path:
    """The run and approach cache: $BEADCHAIN_CACHE, else ~/.cache/beadchain."""
    return Path(os.environ.get("BEADCHAIN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "beadchain"))
