"""The quasi-static protocol: strain steps, each followed by an energy minimisation in LAMMPS.

At each step the clamp pairs are displaced by -+d(eps)/2 (the free nodes are
scaled affinely along y as a starting guess) and LAMMPS ``minimize`` relaxes the
free nodes with the clamp pairs held.  A step across which contact starts or a
beam flips is undone and halved until it is no longer than ``check_strain``, so
eps_c and eps_s are located to that resolution and the minimiser never jumps
far past an instability on a stale branch.

The input is the same template as for dynamics, with every energy scaled by a
constant (see :func:`beadchain.inputs.energy_scale`): LAMMPS's line search
treats energy changes below 1e-8 as zero, and this model's energies are of
that order in MODEL.md units.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ._lammps import new_instance
from .errors import BudgetExceededError, SimulationError
from .inputs import QS_COARSE, energy_scale, write_inputs
from .numerics import Numerics, resolve
from .result import STATE_CODES, RunResult, check_contact_regime, snap_strain
from .scene import Scene


class QuasiStaticDriver:
    """A LAMMPS instance holding a scene, moved through strain by minimisation."""

    def __init__(self, scene: Scene, folder: Path, numerics: Optional[Numerics] = None,
                 start: Optional[dict] = None):
        if scene.protocol.protocol != "quasistatic":
            scene = scene.with_protocol(protocol="quasistatic")
        self.scene = scene
        self.num = numerics or resolve(scene)
        self.paths = write_inputs(scene, folder, standalone=False, numerics=self.num, start=start)
        self.lmp = new_instance()
        self.lmp.file(str(self.paths["input"]))
        self.eps = 0.0 if start is None else float(start["eps"])
        self.pushing = True
        # force tolerance (2-norm over all free nodes): force_tol (default 1e-7) of the push on
        # one thin node, in the scaled units of the input
        S = energy_scale(scene)
        self.ftol = scene.protocol.force_tol * S * self.num.push_thin
        self.iterations = 0
        self.dump_path: Optional[Path] = None
        self.frame_eps: list = []

    # -------------------------------------------------------------- state
    def _ids(self) -> np.ndarray:
        # LAMMPS may reorder its local atoms between runs: always map through the IDs
        return np.asarray(self.lmp.numpy.extract_atom("id")).astype(int)

    def positions(self) -> np.ndarray:
        """Positions in atom-ID order, shape (2 (N+3), 2)."""
        ids = self._ids()
        out = np.empty((len(ids), 2))
        out[ids - 1] = self.lmp.numpy.extract_atom("x")[:, :2]
        return out

    def set_positions(self, xy: np.ndarray):
        ids = self._ids()
        x = self.lmp.numpy.extract_atom("x")
        x[:, 0] = xy[ids - 1, 0]
        x[:, 1] = xy[ids - 1, 1]

    def set_strain(self, eps: float):
        """Move the clamp pairs to strain eps; scale the free nodes' y affinely."""
        ids = self._ids()
        j = (ids - 1) % (self.scene.N + 3) - 1  # bead index -1..N+1 within its beam
        lo, hi = j <= 0, j >= self.scene.N
        free = ~(lo | hi)
        x = self.lmp.numpy.extract_atom("x")
        d = eps - self.eps
        x[lo, 1] += 0.5 * d
        x[hi, 1] -= 0.5 * d
        x[free, 1] *= (1.0 - eps) / (1.0 - self.eps)
        self.eps = eps
        self.lmp.command(f"variable eps equal {float(eps):.17g}")

    def relax(self):
        n = 100000
        self.lmp.command(f"minimize 0.0 {self.ftol:.6g} {n} {4 * n}")
        fnorm = self.lmp.get_thermo("fnorm")
        if not np.isfinite(fnorm):
            raise SimulationError(f"minimisation produced a non-finite force norm at eps = {self.eps:.6g}")
        self.iterations += 1

    def remove_push(self):
        if self.pushing:
            self.lmp.command("unfix push_thin")
            self.lmp.command("unfix push_thick")
            self.pushing = False

    def observe(self):
        """(eps, dthin, dthick, contact, state) of the current state."""
        v = self.lmp.extract_variable
        return (self.eps, v("dthin"), v("dthick"), v("contact"), v("state"))

    def keep(self, obs):
        """An accepted state: with a dump, its frame is written.  Returns ``obs``."""
        if self.dump_path is not None:
            from .inputs import lammps_quote

            self.lmp.command(f"write_dump all custom {lammps_quote(self.dump_path)} id mol type x y z diameter "
                             f"modify format float %.17g sort id append {'yes' if self.frame_eps else 'no'}")
            self.frame_eps.append(float(obs[0]))
        return obs

    def dump_to(self, path: Path):
        """Write a trajectory frame at every observed (accepted) state from now on."""
        self.dump_path = Path(path)
        self.frame_eps = []

    def close(self):
        self.lmp.close()


def run_quasistatic(scene: Scene, progress: Optional[Callable[[dict], None]] = None,
                    reuse_approach: bool = False, dump: Optional[dict] = None) -> RunResult:
    """Quasi-static run of a scene: outcome, eps_c and eps_s to within check_strain.

    With ``reuse_approach`` the run starts from the last saved equilibrium of the shared
    approach path (:func:`compute_approach`) before the strain at which the beams first
    touch; the strain steps after it are the ones a run from eps = 0 takes.

    ``dump`` = {"path": ...} writes a trajectory with one frame per accepted strain step (its
    strains go into the sidecar), moved to the path after the run as in dynamics.
    """
    from .runner import DUMP_NAME, check_output_path, publish_dump

    num = resolve(scene)
    start = time.perf_counter()
    begin = None
    target = check_output_path(dump["path"], "dump") if dump is not None else None
    if reuse_approach and dump is None:
        from .approach import start_for

        begin = start_for(scene)
        if begin == "no-contact":
            return RunResult(scene=scene, outcome="no-contact", eps_contact=None, eps_snap=None, eps_decided=None,
                             steps=0, dt=0.0, dt_limit="quasi-static (no timestep)",
                             wall_s=time.perf_counter() - start, numerics=num.to_dict(), series=None)
    with tempfile.TemporaryDirectory(prefix="beadchain-") as tmp:
        try:
            drv = QuasiStaticDriver(scene, Path(tmp), num, start=begin)
        except Exception as exc:
            raise SimulationError(f"could not set up the quasi-static run of {scene}: {exc}") from None
        if target is not None:
            drv.dump_to(Path(tmp) / DUMP_NAME)
        try:
            outcome, eps_c, series = _drive(drv, num, start, progress)
            if target is not None:
                publish_dump(drv.dump_path, target, scene, num, 1, None, frame_eps=drv.frame_eps)
        except SimulationError:  # already explained (BudgetExceededError included)
            raise
        except Exception as exc:
            raise SimulationError(
                f"LAMMPS failed in the quasi-static run of {scene}: {str(exc).strip()} -- likely cause: the FIRE "
                "minimiser's timestep is too large for the stiffest mode (lower --dt-factor, which scales it)"
            ) from None
        finally:
            steps = drv.iterations
            drv.close()
    series = np.asarray(series, dtype=float).reshape(-1, 5)
    check_contact_regime(scene, eps_c, num.eb_thin)
    return RunResult(
        scene=scene,
        outcome=outcome,
        eps_contact=eps_c,
        eps_snap=snap_strain(series, outcome, eps_c),
        eps_decided=float(series[-1, 0]) if outcome in STATE_CODES.values() else None,
        steps=steps,
        dt=0.0,
        dt_limit="quasi-static (no timestep)",
        wall_s=time.perf_counter() - start,
        numerics=num.to_dict(),
        series=series,
    )


def _coarse_step(num: Numerics) -> float:
    return QS_COARSE * num.check_strain


def compute_approach(scene: Scene, reach: Optional[float] = None):
    """The quasi-static path of both beams far apart, saved after every coarse step.

    Before contact the quasi-static run takes only coarse steps (it halves a step only
    across contact or a flip), so this path is the same equilibria, at the same strains,
    as the one every run at a finite D follows until it touches.
    """
    from .approach import PathRecorder

    rec = PathRecorder(scene, reach)
    num = rec.num
    start = time.perf_counter()
    de = _coarse_step(num)
    with tempfile.TemporaryDirectory(prefix="beadchain-") as tmp:
        drv = QuasiStaticDriver(rec.far, Path(tmp), num)
        try:
            drv.relax()
            while True:
                x = drv.positions()
                if not rec.add(drv.eps, x, np.zeros_like(x)):
                    break
                if time.perf_counter() - start > num.wall_limit:
                    raise BudgetExceededError(f"quasi-static approach run for {scene} exceeded its wall-time "
                                              f"budget of {num.wall_limit:g} s at eps = {drv.eps:.5g}")
                drv.set_strain(min(drv.eps + de, num.eps_max))
                drv.relax()
        except SimulationError:
            raise
        except Exception as exc:
            raise SimulationError(f"quasi-static approach run for {scene} failed: {str(exc).strip()}") from None
        finally:
            drv.close()
    return rec.approach()


def _drive(drv: QuasiStaticDriver, num: Numerics, start: float, progress):
    fine = num.check_strain
    coarse = _coarse_step(num)
    de = coarse
    drv.relax()
    series = [drv.keep(drv.observe())]
    eps_c = None
    while True:
        if drv.eps >= num.eps_max:
            return ("no-contact" if eps_c is None else "unresolved"), eps_c, series
        saved = drv.positions()
        eps0 = drv.eps
        drv.set_strain(min(eps0 + de, num.eps_max))
        drv.relax()
        obs = drv.observe()
        event = (eps_c is None and obs[3] > 0) or (eps_c is not None and int(round(obs[4])) in STATE_CODES)
        if event and de > fine * 1.0001:
            # undo and take a smaller step: locate the event to within `fine`
            drv.set_positions(saved)
            drv.eps = eps0
            drv.lmp.command(f"variable eps equal {float(eps0):.17g}")
            de *= 0.5
            continue
        series.append(drv.keep(obs))
        if eps_c is None and obs[3] > 0:
            eps_c = obs[0]
            drv.remove_push()
            drv.relax()
            series.append(drv.keep(drv.observe()))
            de = coarse
        state = int(round(series[-1][4]))
        if eps_c is not None and state in STATE_CODES:
            return STATE_CODES[state], eps_c, series
        if not event:
            de = min(coarse, de * 2.0)
        wall = time.perf_counter() - start
        if wall > num.wall_limit:
            raise BudgetExceededError(
                f"quasi-static run exceeded its wall-time budget of {num.wall_limit:g} s at eps = {drv.eps:.5g}"
            )
        if progress is not None:
            progress(dict(step=int(drv.eps / num.eps_max * 1000), max_steps=1000, eps=drv.eps,
                          phase="approach" if eps_c is None else "contact", wall_s=wall))
