"""The approach phase, computed once and shared by every D.

Before the beams first touch they do not interact, so what each beam does up to
contact does not depend on D at all.  For a given (t, T, N, E_c, protocol) the
two beams are run once far apart, saving positions (relative to each beam's
centre line) and velocities every few checks.  A run at distance D then starts
from the last saved state before the strain at which beams D apart would first
overlap, which is found exactly from the saved shapes.  If they never would up
to eps_max, the outcome is ``no-contact`` without any further run.

The saved states fall on the run's check grid, so contact is detected at the
same steps as in a run from eps = 0: the shortcut changes nothing but the cost
(measured in tests/test_approach.py).  Quasi-static runs share their approach
the same way: the path is the sequence of equilibria at the coarse strain steps
(:func:`beadchain.quasistatic.compute_approach`), velocities zero.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from . import __version__
from ._resources import cache_dir
from .numerics import resolve
from .scene import Scene

FAR = 2.0  # centre-line distance of the approach run: the beams never meet
MAX_STATES = 400


@dataclass
class Approach:
    eps: np.ndarray  # (K,) strains of the saved states
    dc: np.ndarray  # (K,) largest D at which the beams would overlap in that state
    rel: np.ndarray  # (K, 2(N+3), 2) positions relative to the beam's centre line
    vel: np.ndarray  # (K, 2(N+3), 2)
    complete: bool  # ran to eps_max (False: stopped once dc passed STOP_FACTOR (t+T))

    def start_for(self, D: float):
        """The saved state to start a run at D from, or 'no-contact', or None (run from 0)."""
        touching = np.nonzero(self.dc >= D)[0]
        if len(touching) == 0:
            return "no-contact" if self.complete else None
        k = int(touching[0]) - 1
        if k < 1:
            return None
        return {"eps": float(self.eps[k]), "rel": self.rel[k], "vel": self.vel[k]}


STOP_FACTOR = 2.5


def key(scene: Scene) -> str:
    d = scene.to_dict()
    d.pop("D")
    d["version"] = __version__  # a saved approach of another version is not reused
    return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def overlap_distance(rel: np.ndarray, N: int, t: float, T: float) -> float:
    """Largest centre-line distance D at which beams in shape ``rel`` overlap anywhere."""
    per = N + 3
    thin, thick = rel[:per], rel[per:]
    rc = 0.5 * (t + T)
    dy = thick[None, :, 1] - thin[:, None, 1]
    reach = rc * rc - dy * dy
    ok = reach > 0
    if not ok.any():
        return -math.inf
    dx = thin[:, None, 0] - thick[None, :, 0] + np.sqrt(np.where(ok, reach, 0.0))
    return float(np.max(np.where(ok, dx, -math.inf)))


_memo: dict = {}


def get_approach(scene: Scene, use_disk: bool = True) -> Approach:
    k = key(scene)
    if k in _memo:
        return _memo[k]
    path = cache_dir() / f"approach-{k}.npz"
    if use_disk and path.exists():
        try:
            z = np.load(path)
            ap = Approach(z["eps"], z["dc"], z["rel"], z["vel"], bool(z["complete"]))
            _memo[k] = ap
            return ap
        except (OSError, ValueError, KeyError):
            pass  # unreadable: compute again
    if scene.protocol.protocol == "quasistatic":
        from .quasistatic import compute_approach as compute
    else:
        compute = compute_approach
    ap = compute(scene)
    _memo[k] = ap
    if use_disk:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
        os.close(fd)
        np.savez(tmp, eps=ap.eps, dc=ap.dc, rel=ap.rel, vel=ap.vel, complete=ap.complete)
        os.replace(tmp, path)  # atomic: a concurrent reader sees the old or the new file
    return ap


def compute_approach(scene: Scene) -> Approach:
    from ._lammps import new_instance
    from .inputs import write_inputs
    from .errors import SimulationError

    far = scene.replace(D=FAR)
    num = resolve(far)
    per = scene.N + 3
    x0 = np.concatenate([np.full(per, -0.5 * FAR), np.full(per, 0.5 * FAR)])
    n_checks = max(1, num.max_steps // num.check_every)
    every = num.check_every * max(1, math.ceil(n_checks / MAX_STATES))
    eps_l, dc_l, rel_l, vel_l = [], [], [], []
    stop_at = STOP_FACTOR * (scene.t + scene.T)
    complete = True
    with tempfile.TemporaryDirectory(prefix="beadchain-") as tmp:
        paths = write_inputs(far, Path(tmp), standalone=False, numerics=num)
        lmp = new_instance()
        try:
            lmp.file(str(paths["input"]))
            lmp.command("unfix touch")
            step = 0
            while True:
                ids = np.asarray(lmp.numpy.extract_atom("id")).astype(int)
                x = np.empty((2 * per, 2))
                v = np.empty((2 * per, 2))
                x[ids - 1] = lmp.numpy.extract_atom("x")[:, :2]
                v[ids - 1] = lmp.numpy.extract_atom("v")[:, :2]
                x[:, 0] -= x0
                eps = float(lmp.extract_variable("eps"))
                eps_l.append(eps)
                rel_l.append(x)
                vel_l.append(v)
                dc_l.append(overlap_distance(x, scene.N, scene.t, scene.T))
                if eps >= num.eps_max or step >= num.max_steps:
                    break
                if dc_l[-1] > stop_at:
                    complete = False
                    break
                lmp.command(f"run {every} post no")
                step += every
        except Exception as exc:
            raise SimulationError(f"approach run for {scene} failed: {str(exc).strip()}") from None
        finally:
            lmp.close()
    return Approach(np.asarray(eps_l), np.asarray(dc_l), np.asarray(rel_l), np.asarray(vel_l), complete)


def start_for(scene: Scene, use_disk: bool = True) -> Optional[object]:
    return get_approach(scene, use_disk=use_disk).start_for(scene.D)
