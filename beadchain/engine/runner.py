"""The one run loop: a scene in LAMMPS, through the driver of its protocol.

:class:`LammpsRunner` is the one engine object (in the manner of an ASE calculator):
it picks the scene's :class:`~beadchain.engine.driver.Driver` (``DRIVERS``), which writes
the inputs with :mod:`beadchain.engine.inputs` and holds the LAMMPS instance, and runs
the loop that is the same for every protocol: advance, remove the push at first contact,
stop as soon as the outcome is certain, enforce the step and wall-time budgets, report
progress, start from the shared approach path, write the trajectory and turn LAMMPS
failures into :class:`SimulationError` messages that name the likely cause.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..errors import BeadchainError, BudgetExceededError, ParameterError, SimulationError
from ..model.scene import Scene
from .driver import Driver, DumpSpec, SavedState, StrainRecord
from .approach import approach_for
from .dynamic import DynamicDriver
from .inputs import DUMP_COLUMNS, write_inputs
from .lammps import new_instance
from .numerics import Numerics, resolve
from .protocols import DRIVERS, driver_for  # noqa: F401  (DRIVERS re-exported)
from .result import STATE_CODES, RunResult, check_contact_regime, snap_strain

ProgressFn = Callable[[dict], None]

DUMP_NAME = "traj.lammpstrj"


def _check_run_folder(folder: Path, name: str) -> None:
    """The folder a run's input files go to: its path is written into the LAMMPS input, which
    the lammps module reads as ASCII (another character fails inside LAMMPS, far from its cause)."""
    text = str(folder)
    if not text.isascii():
        raise ParameterError(name, text, "must be a plain ASCII path: it is written into the LAMMPS input, and the "
                             "lammps module fails on other characters" + ("; set TMPDIR to another folder"
                                                                          if name == "TMPDIR" else ""))


DUMP_KEYS = ("path", "every")


def check_dump_spec(dump) -> Optional[dict]:
    """A run's ``dump`` argument: None, or {"path": file, "every": MD steps between frames (an
    integer >= 1, dynamic runs; optional)}; anything else is refused, never written into an input."""
    if dump is None:
        return None
    if not isinstance(dump, dict) or "path" not in dump:
        raise ParameterError("dump", dump, 'must be None or a dict {"path": FILE, "every": STEPS (optional)}')
    extra = [k for k in dump if k not in DUMP_KEYS]
    if extra:
        raise ParameterError("dump", dump, f"unknown key(s) {', '.join(map(repr, extra))}; the keys are "
                             f"{', '.join(DUMP_KEYS)}")
    if not isinstance(dump["path"], (str, os.PathLike)) or not str(dump["path"]):
        raise ParameterError("dump", dump["path"], "its path must be a file path")
    every = dump.get("every")
    if every is not None and (isinstance(every, bool) or not isinstance(every, int) or not 1 <= every <= 10**9):
        raise ParameterError("dump", every, "its every must be an integer in [1, 1e9] (MD steps between frames)")
    return dict(dump)


def _is_dump(path: Path) -> bool:
    from ..files import begins_with

    return begins_with(path, b"ITEM: TIMESTEP")


def _is_sidecar(path: Path) -> bool:
    from ..files import read_text

    try:
        meta = json.loads(read_text(path, "dump", limit=1 << 26))
    except (ParameterError, ValueError):
        return False
    return isinstance(meta, dict) and "scene" in meta and "n_frames" in meta


def check_output_path(path, name: str) -> Path:
    """A file the user wants written, checked before any run (:func:`beadchain.files.output`):
    a dump's sidecar ``PATH.json`` is checked with it, and either, where it exists, must be ours."""
    from ..files import output

    if name != "dump":
        return output(path, name)
    target = output(path, name, ours=_is_dump, what="trajectory (LAMMPS dump)")
    output(str(target) + ".json", name, ours=_is_sidecar, what="trajectory sidecar (PATH.json)")
    return target


def publish_dump(written: Path, target: Path, scene: Scene, num: Numerics, record: StrainRecord):
    """Put a finished trajectory at ``target`` and its sidecar at ``target.json``: the scene,
    the numerics, and what the dump must hold (atoms, frames, last step), which
    :class:`beadchain.analysis.trajectory.Trajectory` checks before it trusts either file.  Both
    are written through temporary files in the target's folder (:func:`beadchain.files.place`);
    the sidecar, last, also carries the dump's digest."""
    from ..files import place, write_text
    from .dumpfile import digest, scan_dump

    info = scan_dump(written)
    if record.frame_eps is None:
        strain, eps0 = dict(strain=record.segments), record.segments[0][1]
    else:
        strain, eps0 = dict(frame_eps=record.frame_eps), record.frame_eps[0]
    meta = dict(scene=scene.to_dict(), numerics=num.to_dict(), eps0=eps0, every=record.every, **strain,
                columns=DUMP_COLUMNS, n_atoms=info["n_atoms"], n_frames=info["n_frames"],
                last_step=info["last_step"], box=info["box"],
                note="dynamic runs: strain of a frame at step s: eps = e0 + k (s - s0) with [s0, e0, k] the last "
                     "entry of `strain` with s0 <= s (the rate changes at first contact where the approach rate "
                     "differs); quasi-static runs: `frame_eps` lists every frame's strain")
    meta["sha256"] = digest(written, meta)
    target = check_output_path(target, "dump")  # (again: the run took a while)
    place(written, target, "dump")
    write_text(Path(str(target) + ".json"), "dump", json.dumps(meta, indent=1))


class LammpsRunner:
    """Runs scenes with the ``lammps`` Python module, whatever their protocol.

    runner = LammpsRunner(progress=print); result = runner.run(scene)
    ``dump`` = {"path": ..., "every": steps} writes a trajectory (see beadchain.analysis).
    ``workdir`` keeps the input files (default: a temporary folder).
    ``reuse_approach`` starts runs from the shared approach path (beadchain.engine.approach).
    ``resume`` (quasi-static, the D* search's own use): the record of the events of a run of the
    same scene but for the step-off (kick) and the snap's damping; the run starts at its first
    event (see ContinuationRun._resumed).  After a quasi-static run, ``checkpoint`` holds that
    run's own record (None where it had no event).
    """

    def __init__(self, progress: Optional[ProgressFn] = None, workdir=None, reuse_approach: bool = False,
                 resume: Optional[dict] = None):
        self.progress = progress
        self.workdir = workdir
        self.reuse_approach = reuse_approach
        self.resume = resume
        self.checkpoint: Optional[dict] = None

    def run(self, scene: Scene, dump: Optional[dict] = None) -> RunResult:
        if not isinstance(scene, Scene):
            raise ParameterError("scene", scene, "must be a beadchain.Scene")
        dump = check_dump_spec(dump)
        if self.progress is not None and not callable(self.progress):
            raise ParameterError("progress", self.progress, "must be a callable taking one dict, or None")
        if self.workdir is not None:
            folder = Path(os.path.expanduser(str(self.workdir)))
            if folder.exists() and not folder.is_dir():
                raise ParameterError("workdir", str(self.workdir), "is a file; give a folder (it is created if missing)")
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ParameterError("workdir", str(self.workdir), f"cannot be created ({exc.strerror})") from None
            _check_run_folder(folder, "workdir")
            return self._run_in(scene, folder, dump)
        _check_run_folder(Path(tempfile.gettempdir()), "TMPDIR")
        with tempfile.TemporaryDirectory(prefix="beadchain-") as tmp:
            return self._run_in(scene, Path(tmp), dump)

    def _report(self, info: dict):
        """The user's progress callback; what it raises is its own failure, not LAMMPS's."""
        try:
            self.progress(info)
        except Exception as exc:
            raise ParameterError("progress", self.progress, f"the progress callback raised {type(exc).__name__}: "
                                 f"{exc}") from exc

    def _run_in(self, scene: Scene, folder: Path, dump: Optional[dict]) -> RunResult:
        num = resolve(scene)
        if scene.protocol.protocol == "quasistatic":
            return self._continuation(scene, folder, num, dump)
        Drv = driver_for(scene)
        start = time.perf_counter()
        begin: Optional[SavedState] = None
        target, spec = None, None
        if dump is not None:
            # LAMMPS writes the trajectory under a fixed name inside the run folder; it is moved to
            # the user's path only after the run succeeded (with its sidecar), so a user's path
            # never passes through the LAMMPS parser and a failed run leaves no stale pair behind
            target = check_output_path(dump["path"], "dump")
            if scene.protocol.decide_early:
                raise ParameterError("decide_early", True, "a trajectory shows the whole run: give decide_early=False "
                                                           "with a dump (an early-decided run stops before the snap)")
            spec = DumpSpec(folder / DUMP_NAME, dump.get("every"))
        elif self.reuse_approach:
            path = approach_for(scene)
            begin = path.state_before(scene.D)
            if path.never_touches(scene.D):
                dt, limit = Drv.timestep(num)
                return RunResult(scene=scene, outcome="no-contact", eps_contact=None, eps_snap=None,
                                 eps_decided=None, steps=0, dt=dt, dt_limit=limit,
                                 wall_s=time.perf_counter() - start, numerics=num.to_dict(), series=None)
        drv = None
        try:
            drv = Drv(scene, folder, num, start=begin, dump=spec)
            outcome, eps_c = self._loop(drv, num, start)
            series = drv.series()
            if target is not None:
                drv.finish_dump()
                publish_dump(spec.path, target, scene, num, drv.strain_record())
        except BeadchainError:  # a refused path or an explained failure (BudgetExceededError included)
            raise
        except Exception as exc:  # LAMMPS raises plain Exceptions with its ERROR text
            raise Drv.explain(exc, scene, num) from None
        finally:
            if drv is not None:
                drv.close()
        steps, (dt, limit) = drv.steps, Drv.timestep(num)
        if series.size and not np.all(np.isfinite(series)):
            raise SimulationError(f"non-finite deflections in the run of {scene}: numerical blow-up; lower --dt-factor")
        check_contact_regime(scene, eps_c, num.eb_thin)
        return RunResult(
            scene=scene,
            outcome=outcome,
            eps_contact=eps_c,
            eps_snap=snap_strain(series, outcome, eps_c),
            eps_decided=float(series[-1, 0]) if outcome in STATE_CODES.values() and len(series) else None,
            steps=steps,
            dt=dt,
            dt_limit=limit,
            wall_s=time.perf_counter() - start,
            numerics=num.to_dict(),
            series=series,
            diagnostics=drv.diagnostics(),
        )

    def _continuation(self, scene: Scene, folder: Path, num: Numerics, dump: Optional[dict]) -> RunResult:
        """A quasi-static run: the continuation of :mod:`beadchain.engine.continuation`."""
        from .continuation import ContinuationRun

        start = time.perf_counter()
        target = None if dump is None else check_output_path(dump["path"], "dump")
        written = folder / DUMP_NAME
        run = None
        try:
            run = ContinuationRun(scene, folder, num, dump_path=None if target is None else written,
                                  progress=None if self.progress is None else self._report, resume=self.resume)
            outcome, eps_c = run.run()
            self.checkpoint = run.checkpoint
            series = run.series()
            if target is not None:
                publish_dump(written, target, scene, num, StrainRecord(every=1, frame_eps=list(run.frame_eps)))
        except BeadchainError:
            raise
        except Exception as exc:  # LAMMPS raises plain Exceptions with its ERROR text
            raise SimulationError(f"LAMMPS failed in the quasi-static run of {scene}: {str(exc).strip()}") from None
        finally:
            if run is not None:
                run.close()
        if series.size and not np.all(np.isfinite(series)):
            raise SimulationError(f"non-finite deflections in the run of {scene}: numerical blow-up")
        check_contact_regime(scene, eps_c, num.eb_thin)
        decided = outcome in STATE_CODES.values()
        return RunResult(
            scene=scene, outcome=outcome, eps_contact=eps_c,
            eps_snap=snap_strain(series, outcome, eps_c) if decided else None,
            eps_decided=float(series[-1, 0]) if decided and len(series) else None,
            steps=run.accepted, dt=num.dt, dt_limit=f"{num.dt_limit}; the timestep of the snaps' dynamics (the rest is strain steps)",
            wall_s=time.perf_counter() - start, numerics=num.to_dict(), series=series, diagnostics=run.diagnostics(),
        )

    def _loop(self, drv: Driver, num: Numerics, start: float):
        eps_c = None
        while True:
            obs = drv.advance()
            if eps_c is None and obs.contact:
                eps_c = obs.eps
                obs = drv.touched(obs)
            if eps_c is not None and obs.state in STATE_CODES:
                return STATE_CODES[obs.state], eps_c
            if obs.eps >= num.eps_max:
                return ("no-contact" if eps_c is None else "unresolved"), eps_c
            if drv.max_steps is not None and drv.steps >= drv.max_steps:
                raise BudgetExceededError(
                    f"run used its step budget of {drv.max_steps} steps (--max-steps) at eps = {obs.eps:.5g}, before "
                    f"eps_max = {num.eps_max:.5g} and before the outcome was decided; raise --max-steps"
                )
            wall = time.perf_counter() - start
            if wall > num.wall_limit:
                raise BudgetExceededError(
                    f"run exceeded its wall-time budget of {num.wall_limit:g} s (--wall-limit) at eps = {obs.eps:.5g}; "
                    "raise --wall-limit or the rate"
                )
            if self.progress is not None:
                done, total = drv.progress_steps()
                self._report(dict(step=done, max_steps=total, eps=obs.eps,
                                   phase="approach" if eps_c is None else "contact", wall_s=wall))


def lammps_forces(scene: Scene, r_thin: np.ndarray, r_thick: np.ndarray, imperfection: bool = False):
    """Forces LAMMPS computes for the scene's input with the beads placed at r_thin, r_thick.

    Both arrays have shape (N+3, 2) and list beads j = -1..N+1.  The push and the
    imperfection are removed first, so the forces are those of MODEL.md's energy alone
    (``imperfection=True`` keeps the imperfection's force).
    Returns (f_thin, f_thick, n_contact) with n_contact the number of thin
    beads that LAMMPS counts in contact.
    """
    per = scene.N + 3
    with tempfile.TemporaryDirectory(prefix="beadchain-") as tmp:
        num = resolve(scene)
        paths = write_inputs(scene, Path(tmp), standalone=False, numerics=num)
        lmp = new_instance()
        try:
            lmp.file(str(paths["input"]))
            imp = ("imperfect",) if scene.imperfection_acts and not imperfection else ()
            for fix in ("push_thin", "push_thick") + imp:
                lmp.command(f"unfix {fix}")
            ids = np.asarray(lmp.numpy.extract_atom("id")).astype(int)
            x = lmp.numpy.extract_atom("x")
            target = np.vstack([r_thin, r_thick])
            x[:, 0] = target[ids - 1, 0]
            x[:, 1] = target[ids - 1, 1]
            lmp.command("run 0 post no")
            f = np.array(lmp.numpy.extract_atom("f"))[:, :2]
            ids = np.asarray(lmp.numpy.extract_atom("id")).astype(int)
            out = np.zeros((2 * per, 2))
            out[ids - 1] = f
            ncontact = lmp.extract_compute("ncontact", 0, 0)
        except Exception as exc:
            raise DynamicDriver.explain(exc, scene, num) from None
        finally:
            lmp.close()
    return out[:per], out[per:], int(round(ncontact))


def run(scene: Scene, progress: Optional[ProgressFn] = None, dump: Optional[dict] = None, workdir=None) -> RunResult:
    """Run one scene and return its :class:`RunResult`."""
    return LammpsRunner(progress=progress, workdir=workdir).run(scene, dump=dump)
