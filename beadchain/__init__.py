"""beadchain: pairs of compressed elastic beams as bead chains in LAMMPS.

Entry points:
    Scene, Protocol    the plain-data description of one run (beadchain.model.scene)
    run(scene)         run it in LAMMPS -> RunResult (beadchain.engine.runner)
    theory             xi_N, frequencies, Bellini-truss predictions
"""
__version__ = "0.1.0"

from .errors import BeadchainError, ParameterError, SimulationError  # noqa: E402
from .model.scene import Protocol, Scene  # noqa: E402
from .engine.runner import LammpsRunner, run  # noqa: E402
from .engine.result import RunResult  # noqa: E402
from .model import theory  # noqa: E402

__all__ = [
    "__version__", "Scene", "Protocol", "run", "LammpsRunner", "RunResult", "theory",
    "BeadchainError", "ParameterError", "SimulationError",
]
