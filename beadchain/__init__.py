"""beadchain: pairs of compressed elastic beams as bead chains in LAMMPS.

Entry points:
    Scene, Protocol    the plain-data description of one run (beadchain.scene)
    run(scene)         run it in LAMMPS -> RunResult (beadchain.runner)
    theory             xi_N, frequencies, Bellini-truss predictions
"""
__version__ = "0.1.0"

from .errors import BeadchainError, ParameterError, SimulationError  # noqa: E402
from .scene import Protocol, Scene  # noqa: E402
from .runner import LammpsRunner, run  # noqa: E402
from .result import RunResult  # noqa: E402
from . import theory  # noqa: E402

__all__ = [
    "__version__", "Scene", "Protocol", "run", "LammpsRunner", "RunResult", "theory",
    "BeadchainError", "ParameterError", "SimulationError",
]
