"""The dynamic protocol: damped molecular dynamics with the clamps driven at a constant rate.

The input (:mod:`beadchain.engine.inputs`) drives the clamp pairs with ``fix move`` and
stops a ``run`` at first contact and at a decided outcome with ``fix halt``; the driver
advances the run in chunks of at most ``max_steps / CHUNKS`` steps, so the loop can report
progress and enforce its budgets between them.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import SimulationError
from ..model.scene import Scene
from .driver import Driver, DumpSpec, Observation, SavedState, StrainRecord
from .inputs import after_contact, drive_at, fast_steps, rate_switch, slow_window, write_frame, write_inputs
from .lammps import new_instance
from .numerics import Numerics

CHUNKS = 50  # a run is advanced in at least this many pieces (progress and budgets between them)
MAX_STATES = 400  # states saved on an approach path at most

_HINTS = (
    ("Bond atoms", "a bond stretched past the neighbour cut-off: the timestep is too large for the stiffest mode or the contact stiffness Ec is too high for it; lower --dt-factor"),
    ("Angle atoms", "an angle's atoms flew apart: the timestep is too large; lower --dt-factor"),
    ("Lost atoms", "beads left the box: the run blew up (timestep too large for the contact stiffness Ec, or far too fast a strain rate); lower --dt-factor or --rate"),
    ("Out of range atoms", "beads left the box: the run blew up; lower --dt-factor"),
    ("Fix halt condition", "kinetic energy ran away or a deflection became NaN: numerical blow-up; lower --dt-factor (the contact stiffness Ec sets the limit on stiff contacts)"),
    ("Illegal angle in angle style table", "an angle became NaN: the positions blew up (timestep too large for the stiffest mode, usually stiff contact at high Ec); lower --dt-factor"),
    ("Neighbor list overflow", "too many contacts per bead: beads overlap far too much; lower --dt-factor or Ec"),
)


def read_series(path: Path) -> np.ndarray:
    """The samples the input's ``fix print`` wrote (columns eps, dthin, dthick, contact, state)."""
    if not path.exists():
        return np.zeros((0, 5))
    rows = []
    for line in path.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        rows.append([float(v) for v in line.split()])
    return np.asarray(rows, dtype=float).reshape(-1, 5)


def coast_steps(num: Numerics, eps: float) -> int:
    """MD steps of the coast from strain ``eps`` (a saved state of the approach path, on its check
    grid) to coast_to or just past it: where the coast rate is a whole multiple q of the approach
    rate, a number of steps that ends the coast on the check grid of the approach rate (n q a
    multiple of check_every), so that the states after it, and the samples of the runs started
    from them, fall on the strains of the plain path's."""
    n = max(1, math.ceil((num.coast_to - eps) / (num.coast_rate * num.dt)))
    q = num.coast_rate / num.approach_rate
    if abs(q - round(q)) <= 1e-9 * q:
        step = num.check_every // math.gcd(num.check_every, int(round(q)))
        n = step * math.ceil(n / step)
    return n


class DynamicDriver(Driver):
    def __init__(self, scene: Scene, folder: Path, numerics: Numerics, start: Optional[SavedState] = None,
                 dump: Optional[DumpSpec] = None):
        super().__init__(scene, folder, numerics, start, dump)
        num = numerics
        self.dump_every = None
        self.dump_path = None if dump is None else dump.path
        spec = None
        if dump is not None:
            self.dump_every = dump.every or num.frame_every
            spec = {"path": str(dump.path), "every": self.dump_every}
        self.paths = write_inputs(scene, self.folder, standalone=False, dump=spec, numerics=num, start=start)
        self.max_steps = num.max_steps
        self.chunk = max(num.check_every, int(math.ceil(num.max_steps / CHUNKS)))
        self._step = 0
        self.contact_step: Optional[int] = None
        self.contact_eps: Optional[float] = None
        self.switch_at: Optional[int] = None  # step of the deferred rate switch (Protocol.slow_from)
        self.switch_step: Optional[int] = None  # where the rate after contact began, and its strain
        self.switch_eps: Optional[float] = None
        self._far = False
        self._coast = None if num.coast_rate is None else "before"  # the approach path's coast (advance_far)
        self.lmp = new_instance()
        self.lmp.file(str(self.paths["input"]))

    @property
    def steps(self) -> int:
        return self._step

    @property
    def eps(self) -> float:
        return float(self.lmp.extract_variable("eps"))

    def _observe(self) -> Observation:
        v = self.lmp.extract_variable
        return Observation(float(v("eps")), v("contact") > 0, int(round(v("state"))))

    def advance(self) -> Observation:
        target = min(self._step + self.chunk, self.num.max_steps)
        if self.switch_at is not None:
            target = min(target, self.switch_at)
        # "pre no" would skip the setup between chunks; measured here, that corrupts the run
        self.lmp.command(f"run {target} upto post no")
        self._step = int(self.lmp.get_thermo("step"))
        obs = self._observe()
        if self.switch_at is not None and self._step >= self.switch_at and obs.state == 0:
            self._switch(obs.eps)
        return obs

    def _switch(self, eps: float):
        for cmd in rate_switch(self.num, str(self.paths["series"])):
            self.lmp.command(cmd)
        self.switch_at, self.switch_step, self.switch_eps = None, self._step, eps

    def touched(self, obs: Observation) -> Observation:
        dump = None if self.dump_every is None else {"path": str(self.dump_path), "every": self.dump_every}
        cmds = ["unfix push_thin", "unfix push_thick", "unfix touch"] + after_contact(self.scene, self.num, str(self.paths["series"]), dump)
        cmds.append(f"fix snap all halt {self.num.check_every_after} v_state > 0 error continue message no")
        for cmd in cmds:
            self.lmp.command(cmd)
        self.contact_step, self.contact_eps = self._step, obs.eps
        if slow_window(self.scene, self.num):  # the approach rate goes on up to slow_from
            self.switch_at = self._step + fast_steps(self.scene, self.num, obs.eps)
            if self.switch_at == self._step:
                self._switch(obs.eps)
        elif self.num.rate != self.num.approach_rate:
            self.switch_step, self.switch_eps = self._step, obs.eps
        return obs

    def advance_far(self):
        num = self.num
        if not self._far:  # beams far apart: no contact detection
            self.lmp.command("unfix touch")
            n_checks = max(1, num.max_steps // num.check_every)
            self._far_every = num.check_every * max(1, math.ceil(n_checks / MAX_STATES))
            self._far = True
        steps = self._far_every
        if self._coast == "before" and self.eps >= num.coast_from:
            self._drive(num.coast_rate, "coasting")
            self._coast_left = coast_steps(num, self.eps)
        if self._coast == "coasting":  # up to coast_to, then back to the approach rate
            if self._coast_left <= 0:
                self._drive(num.approach_rate, "settling")
                self._coast_end = self.eps
            else:
                steps = min(steps, self._coast_left)
                self._coast_left -= steps
        self.lmp.command(f"run {steps} post no")
        self._step += steps

    def _drive(self, rate: float, phase: str):
        for cmd in drive_at(rate):
            self.lmp.command(cmd)
        self._coast = phase

    def on_plain_path(self) -> bool:
        return self._coast in (None, "before") or (
            self._coast == "settling" and self.eps >= self._coast_end + self.num.coast_settled - self.num.coast_to)

    def series(self) -> np.ndarray:
        return read_series(self.paths["series"])

    def finish_dump(self):
        # frames are written every dump_every steps; the run halts on a check after contact
        # (every check_every_after steps), which need not be a frame: append the last state
        if self.dump_every is None or self._step % self.dump_every == 0:
            return
        self.lmp.command("undump traj")
        self.lmp.command(write_frame(self.dump_path))

    def strain_record(self) -> StrainRecord:
        num = self.num
        eps0 = 0.0 if self.start is None else self.start.eps
        segments = [[0, eps0, num.approach_rate * num.dt]]
        if self.switch_step is not None:
            segments.append([self.switch_step, self.switch_eps, num.rate * num.dt])
        return StrainRecord(every=self.dump_every or num.check_every, segments=segments)

    @classmethod
    def explain(cls, exc: Exception, scene: Scene, num: Numerics) -> SimulationError:
        msg = str(exc).strip()
        hint = next((h for key, h in _HINTS if key in msg), "see the LAMMPS message")
        return SimulationError(
            f"LAMMPS failed for {scene.t=}, {scene.T=}, N={scene.N}, D={scene.D}, Ec={scene.Ec} "
            f"(dt = {num.dt:.4g}, limited by {num.dt_limit}): {msg} -- likely cause: {hint}"
        )
