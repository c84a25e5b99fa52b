"""The interface between the run loop and a protocol.

A :class:`Driver` holds one LAMMPS instance loaded with a scene's input and moves it
through strain the way the dynamic protocol does: damped dynamics in chunks of MD steps
(:class:`beadchain.engine.dynamic.DynamicDriver`).  The run loop (:mod:`beadchain.engine.runner`)
and the approach path (:mod:`beadchain.engine.approach`) talk to a driver through this interface
only.  The quasi-static protocol is a continuation (:mod:`beadchain.engine.continuation`), which
the runner calls directly; dumps, series and results are the same for both.
"""
from __future__ import annotations

import abc
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np

from ..errors import SimulationError
from ..model.scene import Scene
from .numerics import Numerics


@dataclass(frozen=True)
class SavedState:
    """A state of the approach path to start a run from: its strain, the positions relative
    to each beam's centre line and the velocities, both in atom-ID order, shape (2 (N+3), 2)."""

    eps: float
    rel: np.ndarray
    vel: np.ndarray


@dataclass(frozen=True)
class Observation:
    """What the loop looks at after each advance: the strain, whether the beams touch, and
    the outcome state code of :mod:`beadchain.model.outcome` (0 undecided)."""

    eps: float
    contact: bool
    state: int


@dataclass(frozen=True)
class DumpSpec:
    """A trajectory the driver writes inside its run folder (moved to the user's path later)."""

    path: Path
    every: Optional[int] = None  # MD steps between frames (dynamic); quasi-static: every accepted step


@dataclass(frozen=True)
class StrainRecord:
    """How a dump's frames map to strain (written to its sidecar)."""

    every: int
    segments: Optional[List[list]] = None  # dynamic: [step0, eps0, d(eps)/d(step)] pieces
    frame_eps: Optional[List[float]] = None  # quasi-static: the strain of every frame


class Driver(abc.ABC):
    """One protocol's way of moving a scene through strain in LAMMPS.

    ``start`` (from :mod:`beadchain.engine.approach`) starts the run from a saved state before
    contact instead of eps = 0; ``dump`` asks for a trajectory.
    """

    #: what RunResult.dt_limit says for this protocol (None: the mode that limits the timestep)
    dt_label: Optional[str] = None

    def __init__(self, scene: Scene, folder: Path, numerics: Numerics, start: Optional[SavedState] = None,
                 dump: Optional[DumpSpec] = None):
        self.scene = scene
        self.folder = Path(folder)
        self.num = numerics
        self.start = start

    # ---------------------------------------------------------------- the run loop's side
    @abc.abstractmethod
    def advance(self) -> Observation:
        """Move on to the next point at which the loop looks (a chunk of MD steps, or one
        accepted strain step), stopping early at contact or at a decided outcome."""

    @abc.abstractmethod
    def touched(self, obs: Observation) -> Observation:
        """First contact: remove the push and switch to the settings after contact; returns
        the state the loop goes on from."""

    @abc.abstractmethod
    def series(self) -> np.ndarray:
        """Samples so far, columns eps, dthin, dthick, contact, state."""

    @abc.abstractmethod
    def strain_record(self) -> StrainRecord:
        """How the frames of the requested dump map to strain."""

    def diagnostics(self) -> dict:
        """What the run should report besides its outcome about how well its numerics held
        (empty: nothing to report)."""
        return {}

    def finish_dump(self):
        """Make the requested dump end with the run's last state (the one the outcome was
        decided on); called once the loop has stopped, before the dump is published."""

    @property
    @abc.abstractmethod
    def steps(self) -> int:
        """MD steps (or minimisations) done."""

    #: the step budget (None: the protocol has only the wall-time budget)
    max_steps: Optional[int] = None

    def progress_steps(self) -> tuple:
        """(done, total) for a progress bar."""
        return self.steps, self.max_steps

    # ---------------------------------------------------------------- the approach's side
    @abc.abstractmethod
    def advance_far(self):
        """One interval of the approach path (beams far apart, no contact detection)."""

    @property
    @abc.abstractmethod
    def eps(self) -> float:
        """The current strain."""

    def on_plain_path(self) -> bool:
        """Is the current state of the approach path the one the approach rate alone gives
        (False inside the coast and while it settles: Protocol.coast_rate_factor)?"""
        return True

    def _atoms(self, name: str) -> np.ndarray:
        # LAMMPS may reorder its local atoms between runs: always map through the IDs
        ids = np.asarray(self.lmp.numpy.extract_atom("id")).astype(int)
        out = np.empty((len(ids), 2))
        out[ids - 1] = self.lmp.numpy.extract_atom(name)[:, :2]
        return out

    def positions(self) -> np.ndarray:
        """Positions in atom-ID order, shape (2 (N+3), 2)."""
        return self._atoms("x")

    def velocities(self) -> np.ndarray:
        return self._atoms("v")

    # ---------------------------------------------------------------- errors and cleanup
    @classmethod
    @abc.abstractmethod
    def explain(cls, exc: Exception, scene: Scene, num: Numerics) -> SimulationError:
        """A LAMMPS failure as a message that names the likely cause and the flag to change."""

    @classmethod
    def timestep(cls, num: Numerics) -> tuple:
        """(timestep, what limits it) as RunResult reports them."""
        return (0.0, cls.dt_label) if cls.dt_label else (num.dt, num.dt_limit)

    def close(self):
        try:
            self.lmp.close()
        except Exception:  # pragma: no cover
            pass
