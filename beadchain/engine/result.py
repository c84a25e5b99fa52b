"""The result of one run: outcome, contact and snapping strains, costs."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..model.scene import Scene

OUTCOMES = ("thick", "thin", "apart", "no-contact", "unresolved")
STATE_CODES = {1: "thick", 2: "thin", 3: "apart"}


@dataclass
class RunResult:
    """What one run of a scene gave.

    Attributes
    ----------
    outcome
        'thick', 'thin', 'apart', 'no-contact' or 'unresolved'
    eps_contact
        strain at first contact (None without contact); resolution check_strain
    eps_snap
        strain at which the snapping beam's mean deflection crossed zero
        (interpolated between samples), None when nothing snapped
    eps_decided
        strain at which the outcome became certain
    steps
        MD steps (or minimisation strain steps) simulated
    dt
        timestep; dt_limit names the mode that set it
    wall_s
        wall time of the run in seconds
    series
        samples every check_strain: columns eps, dthin, dthick, contact, state
    diagnostics
        the driver's report on its numerics; quasi-static: strain steps, force calls,
        Hessians, Newton iterations, the snaps' MD steps and every loss of stability
    """

    scene: Scene
    outcome: str
    eps_contact: Optional[float]
    eps_snap: Optional[float]
    eps_decided: Optional[float]
    steps: int
    dt: float
    dt_limit: str
    wall_s: float
    numerics: dict = field(default_factory=dict)
    series: Optional[np.ndarray] = field(default=None, repr=False)
    diagnostics: dict = field(default_factory=dict)  # the driver's report on its numerics (quasi-static: the continuation's)

    def to_dict(self, series: bool = False) -> dict:
        d = dict(
            outcome=self.outcome,
            eps_contact=self.eps_contact,
            eps_snap=self.eps_snap,
            eps_decided=self.eps_decided,
            steps=self.steps,
            dt=self.dt,
            dt_limit=self.dt_limit,
            wall_s=self.wall_s,
            scene=self.scene.to_dict(),
            numerics=self.numerics,
            diagnostics=self.diagnostics,
        )
        if series and self.series is not None:
            d["series"] = self.series.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "RunResult":
        series = d.get("series")
        return cls(
            scene=Scene.from_dict(d["scene"]),
            outcome=d["outcome"],
            eps_contact=d.get("eps_contact"),
            eps_snap=d.get("eps_snap"),
            eps_decided=d.get("eps_decided"),
            steps=d["steps"],
            dt=d["dt"],
            dt_limit=d["dt_limit"],
            wall_s=d["wall_s"],
            numerics=d.get("numerics", {}),
            series=None if series is None else np.asarray(series),
            diagnostics=d.get("diagnostics", {}),
        )


def check_contact_regime(scene, eps_contact, eb_thin: float):
    """Raise ContactRegimeError when contact came before the thin beam's buckling strain."""
    from ..errors import ContactRegimeError

    if eps_contact is not None and eps_contact < eb_thin:
        gap = scene.D - 0.5 * (scene.t + scene.T)
        raise ContactRegimeError(
            f"the beams touched at eps_c = {eps_contact:.3g}, before the thin beam buckled (eps_b = {eb_thin:.3g}): "
            f"D = {scene.D:.6g} is only {gap:.3g} above the overlap distance (t+T)/2 = {0.5 * (scene.t + scene.T):.6g}, "
            "so straight beams meet and the outcome is not defined by the model (it changes with the timestep); "
            "use a larger D"
        )


def snap_strain(series: np.ndarray, outcome: str, eps_contact: Optional[float] = None) -> Optional[float]:
    """Strain at the last zero crossing of the snapped beam's deflection.

    series columns: eps, dthin, dthick.  For 'thick' the thick beam's deflection
    goes from negative to positive, for 'thin' the thin beam's from positive to
    negative; for 'apart' the earlier of the two crossings.  Only the samples from
    the last one before contact on are searched, and the result is never below that
    sample's strain (a beam pushed across zero within the check interval in which
    contact began snaps at contact, to that resolution).
    """
    if series is None or len(series) < 2:
        return None
    if eps_contact is not None:
        first = int(np.searchsorted(series[:, 0], eps_contact))
        series = series[max(0, first - 1):]
        if len(series) < 2:
            return None
    eps = series[:, 0]

    def crossing(values: np.ndarray, upward: bool) -> Optional[float]:
        s = values if upward else -values
        idx = np.nonzero((s[:-1] <= 0) & (s[1:] > 0))[0]
        if len(idx) == 0:
            return None
        i = idx[-1]
        a, b = s[i], s[i + 1]
        return float(eps[i] + (eps[i + 1] - eps[i]) * (-a) / (b - a))

    def first_sign(values: np.ndarray, upward: bool) -> Optional[float]:
        # already across zero at the first searched sample: snapped at contact
        v = values[0] if upward else -values[0]
        return float(eps[0]) if v > 0 else None

    if outcome == "thick":
        c = crossing(series[:, 2], upward=True)
        return c if c is not None else first_sign(series[:, 2], True)
    if outcome == "thin":
        c = crossing(series[:, 1], upward=False)
        return c if c is not None else first_sign(series[:, 1], False)
    if outcome == "apart":
        c = [x for x in (crossing(series[:, 2], True), crossing(series[:, 1], False)) if x is not None]
        return min(c) if c else None
    return None
