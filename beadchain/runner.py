"""Running a scene in LAMMPS through its Python module.

:class:`LammpsRunner` is the one engine object (in the manner of an ASE
calculator): it writes the scene's inputs with :mod:`beadchain.inputs`, loads
them into a LAMMPS instance and advances the run in chunks, so that it can
report progress, remove the push at first contact, stop as soon as the outcome
is certain and turn LAMMPS failures into :class:`SimulationError` messages that
name the likely cause.
"""
from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ._lammps import new_instance
from .errors import BudgetExceededError, SimulationError
from .inputs import after_contact, write_inputs
from .numerics import Numerics, resolve
from .result import STATE_CODES, RunResult, check_contact_regime, snap_strain
from .scene import Scene

ProgressFn = Callable[[dict], None]

_HINTS = (
    ("Bond atoms", "a bond stretched past the neighbour cut-off: the timestep is too large for the stiffest mode or the contact stiffness Ec is too high for it; lower --dt-factor"),
    ("Angle atoms", "an angle's atoms flew apart: the timestep is too large; lower --dt-factor"),
    ("Lost atoms", "beads left the box: the run blew up (timestep too large for the contact stiffness Ec, or far too fast a strain rate); lower --dt-factor or --rate"),
    ("Out of range atoms", "beads left the box: the run blew up; lower --dt-factor"),
    ("Fix halt condition", "kinetic energy ran away or a deflection became NaN: numerical blow-up; lower --dt-factor (the contact stiffness Ec sets the limit on stiff contacts)"),
    ("Illegal angle in angle style table", "an angle became NaN: the positions blew up (timestep too large for the stiffest mode, usually stiff contact at high Ec); lower --dt-factor"),
    ("Neighbor list overflow", "too many contacts per bead: beads overlap far too much; lower --dt-factor or Ec"),
)


def _explain(exc: Exception, scene: Scene, num: Numerics) -> SimulationError:
    msg = str(exc).strip()
    hint = next((h for key, h in _HINTS if key in msg), "see the LAMMPS message")
    return SimulationError(
        f"LAMMPS failed for {scene.t=}, {scene.T=}, N={scene.N}, D={scene.D}, Ec={scene.Ec} "
        f"(dt = {num.dt:.4g}, limited by {num.dt_limit}): {msg} -- likely cause: {hint}"
    )


DUMP_NAME = "traj.lammpstrj"


def check_output_path(path, name: str) -> Path:
    """A file the user wants written: its folder must exist and be writable, checked before any run."""
    from .errors import ParameterError

    target = Path(path).expanduser().absolute()
    if target.is_dir():
        raise ParameterError(name, str(path), "is a folder; give a file name")
    if not target.parent.is_dir():
        raise ParameterError(name, str(path), f"its folder {target.parent} does not exist")
    if not os.access(target.parent, os.W_OK):
        raise ParameterError(name, str(path), f"its folder {target.parent} is not writable")
    return target


def publish_dump(written: Path, target: Path, scene: Scene, num: Numerics, every: int, segments: Optional[list],
                 frame_eps: Optional[list] = None):
    """Move a finished trajectory to ``target`` and write its sidecar ``target.json``: the scene,
    the numerics, and what the dump must hold (atoms, frames, last step), which
    :class:`beadchain.inspect.Trajectory` checks before it trusts either file."""
    import json
    import shutil

    from .dumpfile import scan_dump

    info = scan_dump(written)
    strain = dict(strain=segments) if frame_eps is None else dict(frame_eps=frame_eps)
    meta = dict(scene=scene.to_dict(), numerics=num.to_dict(), eps0=(segments or [[0, frame_eps[0]]])[0][1], every=every,
                **strain,
                columns="id mol type x y z diameter", n_atoms=info["n_atoms"], n_frames=info["n_frames"],
                last_step=info["last_step"], box=info["box"],
                note="dynamic runs: strain of a frame at step s: eps = e0 + k (s - s0) with [s0, e0, k] the last "
                     "entry of `strain` with s0 <= s (the rate changes at first contact where the approach rate "
                     "differs); quasi-static runs: `frame_eps` lists every frame's strain")
    tmp_meta = written.with_name(written.name + ".json")
    tmp_meta.write_text(json.dumps(meta, indent=1))
    shutil.move(str(written), str(target))
    shutil.move(str(tmp_meta), str(target) + ".json")


def read_series(path: Path) -> np.ndarray:
    if not path.exists():
        return np.zeros((0, 5))
    rows = []
    for line in path.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        rows.append([float(v) for v in line.split()])
    return np.asarray(rows, dtype=float).reshape(-1, 5)


class LammpsRunner:
    """Runs scenes with the ``lammps`` Python module.

    runner = LammpsRunner(progress=print); result = runner.run(scene)
    ``dump`` = {"path": ..., "every": steps} writes a trajectory (see inspect).
    ``workdir`` keeps the input files (default: a temporary folder).
    """

    def __init__(self, progress: Optional[ProgressFn] = None, workdir=None, chunks: int = 50,
                 reuse_approach: bool = False):
        self.progress = progress
        self.workdir = workdir
        self.chunks = chunks
        self.reuse_approach = reuse_approach

    # ------------------------------------------------------------------
    def run(self, scene: Scene, dump: Optional[dict] = None) -> RunResult:
        if scene.protocol.protocol == "quasistatic":
            from .quasistatic import run_quasistatic

            return run_quasistatic(scene, progress=self.progress, reuse_approach=self.reuse_approach and dump is None,
                                   dump=dump)
        if self.workdir is not None:
            return self._run_in(scene, Path(self.workdir), dump)
        with tempfile.TemporaryDirectory(prefix="beadchain-") as tmp:
            return self._run_in(scene, Path(tmp), dump)

    def _run_in(self, scene: Scene, folder: Path, dump: Optional[dict]) -> RunResult:
        num = resolve(scene)
        start = time.perf_counter()
        begin = None
        target = None
        if dump is not None:
            # LAMMPS writes the trajectory under a fixed name inside the run folder; it is moved to
            # the user's path only after the run succeeded (with its sidecar), so a user's path
            # never passes through the LAMMPS parser and a failed run leaves no stale pair behind
            target = check_output_path(dump["path"], "dump")
            dump = dict(dump, path=str(folder / DUMP_NAME))
            dump.setdefault("every", num.check_every)
        elif self.reuse_approach:
            from .approach import start_for

            begin = start_for(scene)
            if begin == "no-contact":
                return RunResult(scene=scene, outcome="no-contact", eps_contact=None, eps_snap=None,
                                 eps_decided=None, steps=0, dt=num.dt, dt_limit=num.dt_limit,
                                 wall_s=time.perf_counter() - start, numerics=num.to_dict(), series=None)
        paths = write_inputs(scene, folder, standalone=False, dump=dump, numerics=num, start=begin)
        lmp = new_instance()
        try:
            outcome, eps_c, steps = self._drive(lmp, scene, num, paths, start)
        except SimulationError:  # already explained (BudgetExceededError included)
            raise
        except Exception as exc:  # LAMMPS raises plain Exceptions with its ERROR text
            raise _explain(exc, scene, num) from None
        finally:
            try:
                lmp.close()
            except Exception:  # pragma: no cover
                pass
        wall = time.perf_counter() - start
        series = read_series(paths["series"])
        if series.size and not np.all(np.isfinite(series)):
            raise SimulationError(f"non-finite deflections in the run of {scene}: numerical blow-up; lower --dt-factor")
        if target is not None:
            eps0 = 0.0 if begin is None else float(begin["eps"])
            segments = [[0, eps0, num.approach_rate * num.dt]]
            if self.contact_step is not None and num.rate != num.approach_rate:
                segments.append([self.contact_step, eps_c, num.rate * num.dt])
            publish_dump(Path(dump["path"]), target, scene, num, dump["every"], segments)
        if series.size and not np.all(np.isfinite(series)):
            raise SimulationError(f"non-finite deflections in the run of {scene}: numerical blow-up; lower --dt-factor")
        check_contact_regime(scene, eps_c, num.eb_thin)
        eps_s = snap_strain(series, outcome, eps_c)
        eps_decided = float(series[-1, 0]) if outcome in STATE_CODES.values() and len(series) else None
        return RunResult(
            scene=scene,
            outcome=outcome,
            eps_contact=eps_c,
            eps_snap=eps_s,
            eps_decided=eps_decided,
            steps=steps,
            dt=num.dt,
            dt_limit=num.dt_limit,
            wall_s=wall,
            numerics=num.to_dict(),
            series=series,
        )

    def _drive(self, lmp, scene: Scene, num: Numerics, paths: dict, start: float):
        lmp.file(str(paths["input"]))
        chunk = max(num.check_every, int(math.ceil(num.max_steps / self.chunks)))
        step, phase, eps_c = 0, "approach", None
        self.contact_step = None
        while True:
            target = min(step + chunk, num.max_steps)
            # "pre no" would skip the setup between chunks; measured here, that corrupts the run
            lmp.command(f"run {target} upto post no")
            step = int(lmp.get_thermo("step"))
            eps = lmp.extract_variable("eps")
            if phase == "approach" and lmp.extract_variable("contact") > 0:
                eps_c = float(eps)
                for cmd in ["unfix push_thin", "unfix push_thick", "unfix touch"] + after_contact(num, str(paths["series"])) \
                        + [f"fix snap all halt {num.check_every_after} v_state > 0 error continue message no"]:
                    lmp.command(cmd)
                phase = "contact"
                self.contact_step = step
            state = int(round(lmp.extract_variable("state")))
            if phase == "contact" and state in STATE_CODES:
                outcome = STATE_CODES[state]
                break
            if eps >= num.eps_max:
                outcome = "no-contact" if phase == "approach" else "unresolved"
                break
            if step >= num.max_steps:
                raise BudgetExceededError(
                    f"run used its step budget of {num.max_steps} steps (--max-steps) at eps = {eps:.5g}, before "
                    f"eps_max = {num.eps_max:.5g} and before the outcome was decided; raise --max-steps"
                )
            wall = time.perf_counter() - start
            if wall > num.wall_limit:
                raise BudgetExceededError(
                    f"run exceeded its wall-time budget of {num.wall_limit:g} s at eps = {eps:.5g} "
                    f"(step {step} of {num.max_steps}); raise --wall-limit or the rate"
                )
            if self.progress is not None:
                self.progress(dict(step=step, max_steps=num.max_steps, eps=eps, phase=phase, wall_s=wall))
        return outcome, eps_c, step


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
            imp = ("imperfect_thin", "imperfect_thick") if num.imp_thin and not imperfection else ()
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
            raise _explain(exc, scene, num) from None
        finally:
            lmp.close()
    return out[:per], out[per:], int(round(ncontact))


def run(scene: Scene, progress: Optional[ProgressFn] = None, dump: Optional[dict] = None, workdir=None) -> RunResult:
    """Run one scene and return its :class:`RunResult`."""
    return LammpsRunner(progress=progress, workdir=workdir).run(scene, dump=dump)
