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
(measured in tests/test_approach.py).

Paths that differ only in the antisymmetric imperfection are not run twice.  The model is
mirror-symmetric (y -> -y) and the imperfection's force is odd in y; before contact the
antisymmetric part of a path is the linear response to that force (its amplitude is of the
order of the imperfection, far from any antisymmetric instability of a lone beam), and the
symmetric part does not feel it to first order.  So the path at imperfection b is the path at
a with its antisymmetric part scaled by b / a (:func:`rescaled`), exact up to terms of order
a^2 (a <= DERIVE_MAX, measured against the run at b in tests/test_approach.py and
``scripts/bench_imperfection_path.py`` in the history, docs/methods.md).  The path is run by
the dynamic protocol's driver
(:meth:`beadchain.engine.driver.Driver.advance_far`).

A dynamic path coasts (``Protocol.coast_rate_factor``, :func:`beadchain.engine.numerics.coast_window`):
between a few buckling strains of the thin beam and well below the thick beam's, neither beam
is near a bifurcation, and the path crosses that stretch faster, then settles back at the
approach rate.  Its states from the coast's start until settled are marked (``Approach.plain``
False) and never started from: a run whose contact falls there starts from the last state
before the coast.  Runs from the settled states are the runs at the approach rate throughout, to
rounding (tests/test_approach.py; ``scripts/bench_coast.py`` in the history, docs/methods.md).
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from .._resources import cache_dir, code_fingerprint
from .numerics import resolve
from ..model.scene import Scene
from ..errors import BeadchainError, BudgetExceededError, SimulationError
from .driver import SavedState
from .protocols import driver_for

FAR = 2.0  # centre-line distance of the approach run: the beams never meet


@dataclass
class Approach:
    eps: np.ndarray  # (K,) strains of the saved states
    dc: np.ndarray  # (K,) largest D at which the beams would overlap in that state
    rel: np.ndarray  # (K, 2(N+3), 2) positions relative to the beam's centre line
    vel: np.ndarray  # (K, 2(N+3), 2)
    complete: bool  # ran to eps_max (False: stopped once dc passed its reach)
    plain: Optional[np.ndarray] = None  # (K,) the state is on the approach rate's own path (not coasting or settling)

    def never_touches(self, D: float) -> bool:
        """Beams D apart do not touch up to eps_max (known only from a complete path)."""
        return self.complete and not bool(np.any(self.dc >= D))

    def state_before(self, D: float) -> Optional[SavedState]:
        """The last saved state before beams D apart would touch (None: run from eps = 0)."""
        touching = np.nonzero(self.dc >= D)[0]
        if len(touching) == 0:
            return None
        k = int(touching[0]) - 1
        if self.plain is not None:  # the last state on the plain path before it (not coasting or settling)
            usable = np.nonzero(self.plain[:k + 1])[0]
            k = int(usable[-1]) if len(usable) else 0
        if k < 1:
            return None
        return SavedState(float(self.eps[k]), self.rel[k], self.vel[k])


STOP_FACTOR = 1.8  # reach of an approach run asked for no D: beams this many (t + T) apart would touch
# an approach run for a distance D goes on until beams EXTEND x D apart would touch: the D a
# search asks later mostly lie within that (its first guess is within 0.3-3% of D*), and a
# path run further than that costs steps no run uses (N = 2 (0.015, 0.045): to 1.8 (t + T) the
# path ran to eps = 0.0043, while D* = 0.0724 needs 0.0023); one that falls short is run again
EXTEND = 1.05


def key(scene: Scene) -> str:
    """What the approach depends on: the scene but D, and of the rates only the one before
    contact (runs that differ only in the rate after contact share their approach), with the
    settings that cannot change the run set to one value (:meth:`Scene.equivalent`)."""
    d = scene.equivalent().to_dict()
    d.pop("D")
    proto = d["protocol"]
    for name in ("rate", "rate_factor", "approach_rate_factor", "slow_from", "decide_early"):  # all after contact
        proto.pop(name)
    proto["approach_rate"] = resolve(scene).approach_rate
    d["code"] = code_fingerprint()  # a saved approach of other templates, code or LAMMPS is not reused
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
NO_DISK = "BEADCHAIN_NO_DISK_CACHE"  # set (to 1) by disk_cache(False); inherited by worker processes


def no_disk() -> bool:
    """BEADCHAIN_NO_DISK_CACHE set to a true value (1, yes, true, on); 0, no, false, off and empty are not."""
    return os.environ.get(NO_DISK, "").strip().lower() not in ("", "0", "no", "false", "off")


@contextlib.contextmanager
def disk_cache(enabled: bool = True):
    """Within this block, with enabled=False, approach paths are neither read from nor written
    to the disk cache (``--no-cache``); the setting reaches the search's worker processes."""
    old = os.environ.get(NO_DISK)
    if not enabled:
        os.environ[NO_DISK] = "1"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(NO_DISK, None)
        else:
            os.environ[NO_DISK] = old


# a path is rescaled only between imperfections of at most this: the antisymmetric part is then
# linear to 1e-6 relative, and the symmetric part that the rescaled path keeps of the saved one
# differs from the run's by a second-order shift, at most 12% of the check's antisymmetric seed,
# which left outcome, eps_c and eps_s unchanged (eps_s to 2e-12 relative) at N = 4 and 62
# (tests/test_approach.py; bench_imperfection_path in the history, docs/methods.md)
DERIVE_MAX = 1.0e-4


def mirror(a: np.ndarray, N: int) -> np.ndarray:
    """Positions or velocities (..., 2(N+3), 2), in atom-ID order (j = -1..N+1 per beam), of
    the mirror image y -> -y: node j takes node N - j's x and minus its y."""
    per = N + 3
    order = np.concatenate([np.arange(per)[::-1], per + np.arange(per)[::-1]])
    out = a[..., order, :].copy()
    out[..., 1] *= -1.0
    return out


def parts(a: np.ndarray, N: int) -> tuple:
    """(symmetric, antisymmetric) parts of positions or velocities under y -> -y (:func:`mirror`)."""
    m = mirror(a, N)
    return 0.5 * (a + m), 0.5 * (a - m)


def rescaled(ap: Approach, scene: Scene, a: float, b: float) -> Approach:
    """The approach path at imperfection ``b`` from ``ap``, the path at imperfection ``a`` > 0
    of the same scene otherwise: symmetric part kept, antisymmetric part times b / a."""
    N, f = scene.N, b / a
    (rs, ra), (vs, va) = parts(ap.rel, N), parts(ap.vel, N)
    rel, vel = rs + f * ra, vs + f * va
    dc = np.array([overlap_distance(r, N, scene.t, scene.T) for r in rel])
    return Approach(np.array(ap.eps), dc, rel, vel, ap.complete, None if ap.plain is None else np.array(ap.plain))


def _sources(scene: Scene) -> list:
    """Scenes whose saved path gives ``scene``'s by :func:`rescaled`: the same but for an
    imperfection a in (0, DERIVE_MAX], the default one or ten times ``scene``'s (whose own
    must be at most DERIVE_MAX too: the symmetric part keeps a's second-order shift)."""
    from ..model.scene import DEFAULT_IMPERFECTION

    b = scene.protocol.imperfection
    if scene.N <= 2 or b > DERIVE_MAX:  # N = 2: the imperfection puts no force on any node (one path)
        return []
    out = []
    for a in (DEFAULT_IMPERFECTION, 10.0 * b):
        if 0.0 < a <= DERIVE_MAX and a != b and all(a != s.protocol.imperfection for s in out):
            out.append(scene.with_protocol(imperfection=a))
    return out


def rescales_from(scene: Scene, other: Scene) -> bool:
    """Is ``scene``'s path the rescaled path of ``other``'s (so that it need not be run)?"""
    k = key(other)
    return any(key(src) == k for src in _sources(scene))


def _load(path: Path) -> Optional[Approach]:
    try:
        with np.load(path) as z:
            return Approach(z["eps"], z["dc"], z["rel"], z["vel"], bool(z["complete"]), z["plain"].astype(bool))
    except Exception:  # unreadable (cut, junk, another format): computed again and replaced
        return None


def _fits(ap: Approach, scene: Scene) -> bool:
    """Are a loaded path's arrays those of ``scene``'s beams (K states of 2(N+3) atoms)?  A
    file that does not fit (cut, or written by hand) is run again and replaced."""
    K, atoms = len(ap.eps), 2 * (scene.N + 3)
    return (ap.eps.ndim == 1 and ap.dc.shape == (K,) and ap.rel.shape == (K, atoms, 2)
            and ap.vel.shape == (K, atoms, 2) and ap.plain.shape == (K,) and bool(np.all(np.isfinite(ap.rel))) and bool(np.all(np.isfinite(ap.vel))))


def _saved(scene: Scene, use_disk: bool, need: Optional[float]) -> Optional[Approach]:
    """``scene``'s path from memory or the disk cache, if it is there and reaches ``need``."""
    k = key(scene)
    if k in _memo and _reaches(_memo[k], need):
        return _memo[k]
    path = cache_dir() / f"approach-{k}.npz"
    if use_disk and path.exists():
        ap = _load(path)
        if ap is not None and _fits(ap, scene) and _reaches(ap, need):
            _memo[k] = ap
            return ap
    return None


def _reaches(ap: Approach, need: Optional[float]) -> bool:
    return ap.complete or need is None or bool(len(ap.dc)) and float(np.max(ap.dc)) >= need


def get_approach(scene: Scene, use_disk: bool = True, need: Optional[float] = None) -> Approach:
    """The approach path of ``scene``'s beams, from memory, the disk cache or a run.  A run goes
    until beams EXTEND x ``need`` apart would touch (STOP_FACTOR x (t + T) without ``need``);
    a saved path that stopped short of ``need`` is run again that far."""
    use_disk = use_disk and not no_disk()
    ap = _saved(scene, use_disk, need)
    if ap is not None:
        return ap
    k = key(scene)
    path = cache_dir() / f"approach-{k}.npz"
    for src in _sources(scene):
        base = _saved(src, use_disk, need)
        if base is not None:
            ap = rescaled(base, scene, src.protocol.imperfection, scene.protocol.imperfection)
            break
    else:
        reach = STOP_FACTOR * (scene.t + scene.T) if need is None else EXTEND * need
        ap = compute_approach(scene, reach)
    _memo[k] = ap
    if use_disk:
        tmp = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
            os.close(fd)
            np.savez(tmp, eps=ap.eps, dc=ap.dc, rel=ap.rel, vel=ap.vel, complete=ap.complete, plain=ap.plain)
            os.replace(tmp, path)  # atomic: a concurrent reader sees the old or the new file
        except OSError:
            pass  # a cache that cannot be written only costs the next search this run again
        finally:
            if tmp is not None and os.path.lexists(tmp):
                os.unlink(tmp)  # (a full disk: no partial file left behind)
    return ap


class PathRecorder:
    """The states of an approach run of ``scene``'s beams FAR apart, saved one by one.

    ``far`` and ``num`` are the scene and numerics to run; ``add`` saves a state (absolute
    positions in atom-ID order, velocities) and says whether the run should go on: not
    past eps_max or the run's own budget (``last``), and not once beams ``reach`` apart would
    already touch (the path is then incomplete).
    """

    def __init__(self, scene: Scene, reach: Optional[float] = None):
        self.scene = scene
        self.far = scene.replace(D=FAR)
        self.num = resolve(self.far)
        per = scene.N + 3
        self._x0 = np.concatenate([np.full(per, -0.5 * FAR), np.full(per, 0.5 * FAR)])
        self._stop_at = reach if reach is not None else STOP_FACTOR * (scene.t + scene.T)
        self._eps, self._dc, self._rel, self._vel, self._plain = [], [], [], [], []
        self.complete = True

    def add(self, eps: float, x: np.ndarray, v: np.ndarray, last: bool = False, plain: bool = True) -> bool:
        rel = np.array(x, dtype=float)
        rel[:, 0] -= self._x0
        self._eps.append(float(eps))
        self._rel.append(rel)
        self._vel.append(np.asarray(v, dtype=float))
        self._plain.append(bool(plain))
        self._dc.append(overlap_distance(rel, self.scene.N, self.scene.t, self.scene.T))
        if eps >= self.num.eps_max:
            return False
        if last:  # the run's own budget ran out before eps_max: the path is not complete
            self.complete = False
            return False
        if self._dc[-1] > self._stop_at:
            self.complete = False
            return False
        return True

    def approach(self) -> Approach:
        return Approach(np.asarray(self._eps), np.asarray(self._dc), np.asarray(self._rel), np.asarray(self._vel),
                        self.complete, np.asarray(self._plain, dtype=bool))


def compute_approach(scene: Scene, reach: Optional[float] = None) -> Approach:
    """The approach path of ``scene``'s beams, run FAR apart through the driver of its protocol."""
    rec = PathRecorder(scene, reach)
    num = rec.num
    Drv = driver_for(scene)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="beadchain-") as tmp:
        drv = None
        try:
            drv = Drv(rec.far, Path(tmp), num)
            while rec.add(drv.eps, drv.positions(), drv.velocities(),
                          last=drv.max_steps is not None and drv.steps >= drv.max_steps, plain=drv.on_plain_path()):
                if time.perf_counter() - start > num.wall_limit:
                    raise BudgetExceededError(f"approach run for {scene} exceeded its wall-time budget of "
                                              f"{num.wall_limit:g} s (--wall-limit) at eps = {drv.eps:.5g}")
                drv.advance_far()
        except BeadchainError:
            raise
        except Exception as exc:
            raise SimulationError(f"approach run for {scene} failed: {str(exc).strip()}") from None
        finally:
            if drv is not None:
                drv.close()
    return rec.approach()


def approach_for(scene: Scene, use_disk: bool = True) -> Approach:
    """The approach path that reaches ``scene``'s D."""
    return get_approach(scene, use_disk=use_disk, need=scene.D)
