"""Loading the ``lammps`` Python module from the PyPI wheel.

The PyPI ``lammps`` wheel links against ``libmpi.so.12``.  The ``mpich`` wheel
puts that library in the environment's ``lib/`` folder, where a running
Python's dynamic loader does not look.  Before the first LAMMPS instance is
created we therefore locate the mpich wheel's libmpi through
``importlib.metadata`` and load it with ``RTLD_GLOBAL``, so that the later
``dlopen`` of ``liblammps.so`` finds the symbol provider already in the
process.  No ``LD_LIBRARY_PATH`` is needed.
"""
from __future__ import annotations

import ctypes
import importlib.metadata
import os
import sys
from pathlib import Path

from ..errors import LammpsUnavailableError

_LIBMPI = "libmpi.so.12"
_loaded_libmpi: str | None = None


def find_libmpi() -> Path:
    """Return the path of the mpich wheel's ``libmpi.so.12``.

    Raises LammpsUnavailableError with an install hint when mpich is missing.
    """
    try:
        dist = importlib.metadata.distribution("mpich")
    except importlib.metadata.PackageNotFoundError:
        raise LammpsUnavailableError(
            "the 'mpich' package is not installed; the PyPI lammps wheel needs its "
            f"{_LIBMPI}. Install it with: pip install mpich"
        ) from None
    for f in dist.files or ():
        if f.name == _LIBMPI:
            path = Path(os.path.realpath(dist.locate_file(f)))
            if path.is_file():
                return path
    # fall back to the conventional place: <prefix>/lib/libmpi.so.12
    candidate = Path(sys.prefix) / "lib" / _LIBMPI
    if candidate.is_file():
        return candidate
    raise LammpsUnavailableError(
        f"the 'mpich' package is installed but its {_LIBMPI} was not found; "
        "reinstall it with: pip install --force-reinstall mpich"
    )


def preload_libmpi() -> str:
    """Load libmpi into the process with RTLD_GLOBAL (idempotent)."""
    global _loaded_libmpi
    if _loaded_libmpi is None:
        path = find_libmpi()
        try:
            ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
        except OSError as exc:  # pragma: no cover - broken installation
            raise LammpsUnavailableError(f"could not load {path}: {exc}") from exc
        _loaded_libmpi = str(path)
    return _loaded_libmpi


def lammps_module():
    """Import and return the ``lammps`` module, with libmpi preloaded."""
    preload_libmpi()
    try:
        import lammps  # noqa: WPS433
    except ImportError as exc:
        raise LammpsUnavailableError(
            f"the 'lammps' Python module is not importable ({exc}); install it with: pip install lammps"
        ) from exc
    return lammps


def new_instance(logfile: str | None = None):
    """Create a quiet LAMMPS instance (no screen output, log to ``logfile`` or none)."""
    lammps = lammps_module()
    args = ["-nocite", "-screen", "none", "-log", logfile or "none"]
    try:
        return lammps.lammps(cmdargs=args)
    except OSError as exc:
        raise LammpsUnavailableError(f"could not create a LAMMPS instance: {exc}") from exc


def lammps_version() -> str:
    """The LAMMPS version string of the installed wheel (e.g. '2025.7.22.4.0')."""
    try:
        return importlib.metadata.version("lammps")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"
