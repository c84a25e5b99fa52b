"""The quasi-static protocol: strain steps, each followed by an energy minimisation in LAMMPS.

At each step the clamp pairs are displaced by -+d(eps)/2 (the free nodes are
scaled affinely along y as a starting guess) and LAMMPS ``minimize`` relaxes the
free nodes with the clamp pairs held.  A step across which contact starts or a
beam flips is undone and halved until it is no longer than ``check_strain``, so
eps_c and eps_s are located to that resolution and the minimiser never jumps
far past an instability on a stale branch.  Away from events the step is
``QS_COARSE`` x check_strain; the approach path takes exactly these coarse steps.

The input is the same template as for dynamics, with every energy scaled by a
constant (see :func:`beadchain.engine.inputs.energy_scale`): LAMMPS's line search
treats energy changes below 1e-8 as zero, and this model's energies are of
that order in MODEL.md units.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import SimulationError
from ..model.scene import Scene
from .driver import Driver, DumpSpec, Observation, SavedState, StrainRecord
from .inputs import (QS_COARSE, QS_MAX_ITERATIONS as MAX_ITERATIONS, after_contact, qs_force_tol, write_frame,
                     write_inputs)
from .lammps import new_instance
from .numerics import Numerics
from .result import STATE_CODES


class QuasiStaticDriver(Driver):
    """A LAMMPS instance holding a scene, moved through strain by minimisation."""

    dt_label = "quasi-static (no timestep)"

    def __init__(self, scene: Scene, folder: Path, numerics: Optional[Numerics] = None,
                 start: Optional[SavedState] = None, dump: Optional[DumpSpec] = None):
        from .numerics import resolve

        if scene.protocol.protocol != "quasistatic":
            scene = scene.with_protocol(protocol="quasistatic")
        numerics = numerics or resolve(scene)
        super().__init__(scene, folder, numerics, start, dump)
        self.paths = write_inputs(scene, self.folder, standalone=False, numerics=self.num, start=start)
        self.lmp = new_instance()
        self.lmp.file(str(self.paths["input"]))
        self._eps = 0.0 if start is None else start.eps
        self.pushing = True
        self.in_contact = False
        self.ftol = qs_force_tol(scene, self.num)
        self.iterations = 0
        # minimisations that ended above the force tolerance (at the iteration cap, or where the
        # minimiser could go no further), how many of them at the cap, and the largest force 2-norm /
        # tolerance they left: with FIRE at N = 62 every one stops at the cap about 20-60 x above the
        # default tolerance, where further iterations no longer change the state (README)
        self.above_tol = 0
        self.at_cap = 0
        self.worst = 0.0
        self.fine = self.num.check_strain
        self.coarse = QS_COARSE * self.num.check_strain
        self.de = self.coarse
        self.dump_path: Optional[Path] = None if dump is None else Path(dump.path)
        self.frame_eps: list = []
        self._series: list = []
        self.relax()
        self.keep(self.observe())

    # -------------------------------------------------------------- state
    @property
    def eps(self) -> float:
        return self._eps

    @property
    def steps(self) -> int:
        return self.iterations

    def progress_steps(self) -> tuple:
        return int(self._eps / self.num.eps_max * 1000), 1000

    def set_positions(self, xy: np.ndarray):
        ids = np.asarray(self.lmp.numpy.extract_atom("id")).astype(int)
        x = self.lmp.numpy.extract_atom("x")
        x[:, 0] = xy[ids - 1, 0]
        x[:, 1] = xy[ids - 1, 1]

    def _set_eps_variable(self, eps: float):
        self._eps = eps
        self.lmp.command(f"variable eps equal {float(eps):.17g}")

    def set_strain(self, eps: float):
        """Move the clamp pairs to strain eps; scale the free nodes' y affinely."""
        ids = np.asarray(self.lmp.numpy.extract_atom("id")).astype(int)
        j = (ids - 1) % (self.scene.N + 3) - 1  # bead index -1..N+1 within its beam
        lo, hi = j <= 0, j >= self.scene.N
        free = ~(lo | hi)
        x = self.lmp.numpy.extract_atom("x")
        d = eps - self._eps
        x[lo, 1] += 0.5 * d
        x[hi, 1] -= 0.5 * d
        x[free, 1] *= (1.0 - eps) / (1.0 - self._eps)
        self._set_eps_variable(eps)

    def relax(self):
        before = self.lmp.get_thermo("step")
        self.lmp.command(f"minimize 0.0 {self.ftol:.6g} {MAX_ITERATIONS} {4 * MAX_ITERATIONS}")
        fnorm = self.lmp.get_thermo("fnorm")
        if not np.isfinite(fnorm):
            raise SimulationError(f"minimisation produced a non-finite force norm at eps = {self._eps:.6g}")
        self.iterations += 1
        if fnorm > self.ftol:
            self.above_tol += 1
            self.at_cap += int(self.lmp.get_thermo("step") - before >= MAX_ITERATIONS)
            self.worst = max(self.worst, float(fnorm / self.ftol))

    def diagnostics(self) -> dict:
        return dict(minimisations=self.iterations, minimisations_above_tol=self.above_tol,
                    minimisations_at_cap=self.at_cap, largest_fnorm_over_tol=round(self.worst, 3))

    def remove_push(self):
        if self.pushing:
            self.lmp.command("unfix push_thin")
            self.lmp.command("unfix push_thick")
            self.pushing = False

    def observe(self) -> tuple:
        """(eps, dthin, dthick, contact, state) of the current state."""
        v = self.lmp.extract_variable
        return (self._eps, v("dthin"), v("dthick"), v("contact"), v("state"))

    def keep(self, row: tuple) -> Observation:
        """An accepted state: into the series and, with a dump, its frame is written."""
        self._series.append(row)
        if self.dump_path is not None:
            self.lmp.command(write_frame(self.dump_path, append=bool(self.frame_eps)))
            self.frame_eps.append(float(row[0]))
        return Observation(float(row[0]), row[3] > 0, int(round(row[4])))

    # -------------------------------------------------------------- the run loop's side
    def advance(self) -> Observation:
        while True:
            saved = self.positions()
            eps0 = self._eps
            self.set_strain(min(eps0 + self.de, self.num.eps_max))
            self.relax()
            row = self.observe()
            event = (not self.in_contact and row[3] > 0) or (self.in_contact and int(round(row[4])) in STATE_CODES)
            if event and self.de > self.fine * 1.0001:
                # undo and take a smaller step: locate the event to within `fine`
                self.set_positions(saved)
                self._set_eps_variable(eps0)
                self.de *= 0.5
                continue
            if not event:
                self.de = min(self.coarse, self.de * 2.0)
            return self.keep(row)

    def touched(self, obs: Observation) -> Observation:
        self.in_contact = True
        for cmd in after_contact(self.scene, self.num, str(self.paths["series"])):
            self.lmp.command(cmd)
        self.remove_push()
        self.relax()
        self.de = self.coarse
        return self.keep(self.observe())

    def velocities(self) -> np.ndarray:
        return np.zeros((2 * (self.scene.N + 3), 2))  # equilibria: at rest

    def advance_far(self):
        self.set_strain(min(self._eps + self.coarse, self.num.eps_max))
        self.relax()

    def series(self) -> np.ndarray:
        return np.asarray(self._series, dtype=float).reshape(-1, 5)

    def strain_record(self) -> StrainRecord:
        return StrainRecord(every=1, frame_eps=list(self.frame_eps))

    @classmethod
    def explain(cls, exc: Exception, scene: Scene, num: Numerics) -> SimulationError:
        return SimulationError(
            f"LAMMPS failed in the quasi-static run of {scene}: {str(exc).strip()} -- likely cause: the FIRE "
            "minimiser's timestep is too large for the stiffest mode (lower --dt-factor, which scales it)"
        )
