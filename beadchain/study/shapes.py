"""How each beam snaps at the two ends of a D* bracket: symmetric or asymmetric, and where its
snap strain lies against Pandey et al.'s 6.73 tau^2.

For one finished D* search (a sweep row), the two bracket ends are run again in full (no early
decision) with the settings the search ended on, with a trajectory each; the trajectory gives
both beams' deflections from just before the snap until it is over, projected on the clamped chain's lowest
symmetric and antisymmetric modes (:meth:`beadchain.analysis.trajectory.Trajectory.snap_shape`).
At the lower end the thick beam snaps, at the upper end the thin one.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Dict, List, Optional

from ..errors import ParameterError
from ..model.scene import Protocol, Scene


@dataclass
class EndShape:
    """One bracket end: the run's outcome and snap strain, and each beam's shape there."""
    end: str  # 'lo' (thick side) or 'hi' (thin side)
    D: float
    outcome: str
    eps_snap: Optional[float]
    beams: Dict[str, dict] = field(default_factory=dict)  # thin/thick: symmetric, antisymmetric, shape, ...


@dataclass
class SnapShapes:
    t: float
    T: float
    N: int
    dstar: float
    ends: List[EndShape]
    protocol: dict
    wall_s: float

    def snapping(self, end: str) -> dict:
        """The snapping beam's entry at one end: the thick beam at 'lo', the thin one at 'hi';
        empty where that end's run did not end so (then no beam of that end is the one the
        column names)."""
        e = next(x for x in self.ends if x.end == end)
        beam = "thick" if end == "lo" else "thin"
        return e.beams.get(beam, {}) if e.outcome == beam else {}

    def row(self) -> dict:
        """One flat row for a CSV: both ends, both beams."""
        r = dict(N=self.N, t=self.t, T=self.T, ratio=self.T / self.t, dstar=self.dstar,
                 **{"lambda": self.dstar / (self.t + self.T)},
                 rate_factor=self.protocol.get("rate_factor"), push=self.protocol.get("push"), wall_s=self.wall_s,
                 approach_rate_factor=self.protocol.get("approach_rate_factor"))
        for e in self.ends:
            r[f"D_{e.end}"] = e.D
            r[f"outcome_{e.end}"] = e.outcome
            r[f"eps_snap_{e.end}"] = e.eps_snap
            for beam in ("thin", "thick"):
                b = e.beams.get(beam, {})
                r[f"{beam}_shape_{e.end}"] = b.get("shape")
                r[f"{beam}_anti_over_sym_{e.end}"] = b.get("anti_over_sym")
        thick, thin = self.snapping("lo"), self.snapping("hi")
        r["thick_eps_snap_over_pandey"] = thick.get("eps_over_pandey")
        r["thin_eps_snap_over_pandey"] = thin.get("eps_over_pandey")
        return r


def final_protocol(row: dict) -> Protocol:
    """The settings a sweep row's search ended on, for full runs (no early decision)."""
    text = row.get("final_protocol")
    if not text:
        raise ParameterError("final_protocol", None, "is missing from this sweep row (made before the column existed): "
                             "rerun the task, or give the protocol")
    p = json.loads(text) if isinstance(text, str) else dict(text)
    p["decide_early"] = False
    return Protocol(**p)


# The fastest rate_factor shape runs use by default: the search's first rate before the first rate by
# regime (beadchain/search/start.py).  That faster start is verified for D* (its rate check), not for
# the shapes: at N = 62 (0.015, 0.09) the thin beam's antisymmetric amplitude through its snap, over
# its symmetric one, is 0.090 at rate_factor 0.32 and 0.587 at 0.08 (data/results/shapes.md).
SHAPE_MAX_RATE_FACTOR = 0.08


def shape_protocol(row: dict) -> Protocol:
    """The settings of a row's shape runs: its final settings in full, with the rate after first
    contact no faster than SHAPE_MAX_RATE_FACTOR.  The approach before contact keeps the search's
    rate, so each run is the search's own up to contact (a rate the user fixed, ``rate``, is kept).

    A slower rate after contact can turn an end whose rate check moved D* by less than tol / 2 (a
    shift the search's err includes): at N = 4 (0.02, 0.09) the upper end D = 0.1426557 is thin at
    rate_factor 0.16 and thick at 0.08 and at the rate check's 0.04 after contact; it is the lower
    end of the bracket the search from 0.08 had found, [0.1426557, 0.1427092]."""
    p = final_protocol(row)
    if p.rate is None and p.rate_factor > SHAPE_MAX_RATE_FACTOR:
        approach = p.approach_rate_factor if p.approach_rate_factor is not None else p.rate_factor
        p = replace(p, rate_factor=SHAPE_MAX_RATE_FACTOR, approach_rate_factor=approach)
    return p


def snap_shapes(row: dict, out, protocol: Optional[Protocol] = None, every: Optional[int] = None) -> SnapShapes:
    """Run both ends of a sweep row's bracket in full with trajectories (into ``out``) and
    classify each beam's shape through the snap (by default with :func:`shape_protocol`)."""
    import time

    from ..analysis.trajectory import PANDEY, Trajectory
    from ..engine.runner import LammpsRunner

    if row.get("status", "ok") != "ok" or row.get("lo") is None or row.get("hi") is None:
        raise ParameterError("row", f"t={row.get('t')}, T={row.get('T')}, N={row.get('N')}",
                             "has no finished bracket (status is not 'ok')")
    protocol = protocol or shape_protocol(row)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t, T, N = float(row["t"]), float(row["T"]), int(row["N"])
    start = time.perf_counter()
    ends = []
    for end in ("lo", "hi"):
        D = float(row[end])
        scene = Scene(t=t, T=T, N=N, D=D, Ec=float(row.get("Ec", 1e4)), protocol=protocol)
        path = out / f"N{N}_t{t:g}_T{T:g}_{end}.lammpstrj"
        res = LammpsRunner().run(scene, dump={"path": str(path), "every": every})
        shape = Trajectory(path).snap_shape()
        beams = {}
        for beam, tau in (("thin", t), ("thick", T)):
            b = dict(shape.get(beam, {}))
            if b:
                b["anti_over_sym"] = (b["transit_antisymmetric"] / abs(b["symmetric"])
                                      if b.get("transit_antisymmetric") is not None and b["symmetric"] else None)
            if res.eps_snap is not None:
                b["eps_over_pandey"] = res.eps_snap / (PANDEY * tau ** 2)
            beams[beam] = b
        ends.append(EndShape(end=end, D=D, outcome=res.outcome, eps_snap=res.eps_snap, beams=beams))
    return SnapShapes(t=t, T=T, N=N, dstar=float(row["dstar"]), ends=ends, protocol=asdict(protocol),
                      wall_s=time.perf_counter() - start)
