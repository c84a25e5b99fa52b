"""beadchain: pairs of compressed elastic beams as bead chains in LAMMPS.

Entry points:
    Scene, Protocol     the plain-data description of one run (beadchain.model.scene)
    run(scene)          run it in LAMMPS -> RunResult (beadchain.engine.runner)
    Pair, find_dstar    the verified critical distance D* of a pair (beadchain.search)
    find_dstar_direct   beside it, D* solved as the bifurcation point the loading path passes
    Trajectory          a run's dump, read with MDAnalysis (beadchain.analysis)
    theory              xi_N, frequencies, Bellini-truss predictions (beadchain.model.theory)

Layout: model/ (what is simulated), engine/ (how LAMMPS runs it), search/ (D* from runs),
study/ (sweeps and fits over many pairs), analysis/ (trajectories and figures).
"""
from ._version import __version__  # noqa: E402,F401

from .errors import BeadchainError, ParameterError, SimulationError  # noqa: E402
from .model.scene import Protocol, Scene  # noqa: E402
from .model import theory  # noqa: E402
from .engine.runner import LammpsRunner, run  # noqa: E402
from .engine.result import RunResult  # noqa: E402
from .search.dstar import DstarResult, Pair, find_dstar  # noqa: E402
from .search.direct import DirectResult, find_dstar_direct  # noqa: E402


def __getattr__(name):  # MDAnalysis is imported only when a trajectory is read
    if name == "Trajectory":
        from .analysis.trajectory import Trajectory

        return Trajectory
    raise AttributeError(f"module 'beadchain' has no attribute {name!r}")


__all__ = [
    "__version__", "Scene", "Protocol", "run", "LammpsRunner", "RunResult", "theory",
    "Pair", "find_dstar", "DstarResult", "find_dstar_direct", "DirectResult", "Trajectory",
    "BeadchainError", "ParameterError", "SimulationError",
]
