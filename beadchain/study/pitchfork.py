"""The pitchfork picture: runs just below and just above D*, and the mean position of the
two centre nodes against strain (tracking each other, then branching; the paper's Fig. 5c)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

from ..errors import ParameterError
from ..model.scene import Scene


@dataclass(frozen=True)
class Pitchfork:
    dstar: float
    distances: List[float]
    outcomes: List[str]
    trajectories: List[Path]
    figure: Path

    @property
    def labels(self) -> List[str]:
        return [f"D = {D:.5f} ({o})" for D, o in zip(self.distances, self.outcomes)]


def pitchfork(scene: Scene, out: Path, delta: float = 0.01, dstar: Optional[float] = None,
              tol: float = 1e-4, cache=None) -> Pitchfork:
    """Runs of ``scene``'s pair and protocol at D*(1 -+ delta), with trajectories, into ``out``;
    D* is found (verified, at ``tol``) when not given."""
    from ..analysis.plots import pitchfork_figure
    from ..analysis.trajectory import Trajectory
    from ..engine.runner import LammpsRunner
    from ..search.dstar import Pair, default_cache_path, find_dstar

    if not (isinstance(delta, (int, float)) and 0 < delta < 0.5):
        raise ParameterError("delta", delta, "must be in (0, 0.5)")
    if dstar is not None:
        import math

        if isinstance(dstar, bool) or not isinstance(dstar, (int, float)) or not math.isfinite(dstar):
            raise ParameterError("dstar", dstar, "must be a finite number (a distance D)")
        for sign in (-1, 1):  # both runs' D must be valid scenes, checked before any folder or run
            scene.replace(D=dstar * (1 + sign * delta))
    if dstar is None:
        dstar = find_dstar(Pair(scene.t, scene.T, scene.N, scene.Ec), tol=tol, protocol=scene.protocol,
                           cache=cache or default_cache_path()).dstar
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    distances, outcomes, paths = [], [], []
    for sign in (-1, 1):
        D = dstar * (1 + sign * delta)
        path = out / f"D{D:.6f}.lammpstrj"
        res = LammpsRunner().run(scene.replace(D=D), dump={"path": str(path)})
        distances.append(D)
        outcomes.append(res.outcome)
        paths.append(path)
    res = Pitchfork(dstar, distances, outcomes, paths, out / "pitchfork.png")
    pitchfork_figure([Trajectory(p) for p in paths], res.labels, res.figure)
    return res
