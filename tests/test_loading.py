"""The PyPI lammps wheel loads without LD_LIBRARY_PATH; a missing mpich gives a clear error."""
import importlib.metadata
import os
import subprocess
import sys

import pytest

from beadchain.engine import lammps as _lammps
from beadchain.errors import LammpsUnavailableError


def test_instance_in_fresh_process_without_ld_library_path():
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    code = "from beadchain.engine.lammps import new_instance; l = new_instance(); print(l.version()); l.close()"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.strip()) > 20200000


def test_libmpi_is_the_mpich_wheels():
    path = _lammps.find_libmpi()
    assert path.name == "libmpi.so.12" and path.is_file()


def test_missing_mpich_is_a_clear_error(monkeypatch):
    real = importlib.metadata.distribution

    def fake(name):
        if name == "mpich":
            raise importlib.metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(importlib.metadata, "distribution", fake)
    with pytest.raises(LammpsUnavailableError, match="pip install mpich"):
        _lammps.find_libmpi()
