"""Finding D* with LAMMPS runs: search, verification on the case at hand, and the result.

:func:`find_dstar` brackets and multi-sections D (:class:`beadchain.search.bisect.Searcher`), then
checks both ends of the bracket against the settings known to move them and refines them
where an end flips (:mod:`beadchain.search.convergence`).  Runs go to a pool of processes (one
LAMMPS instance each) and into a :class:`beadchain.search.runcache.RunCache`.
"""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple

from ..model import theory
from .convergence import QS_COST, converge, variants
from ..errors import ContactRegimeError, ParameterError
from .runcache import RunCache, default_cache_path  # noqa: F401  (re-exported)
from ..model.scene import DEFAULT_KICK, Protocol, Scene
from .bisect import Searcher, cap_workers, check_tol, first_guess  # noqa: F401  (re-exported)

# a D* is called clean where contact comes after eps_b of the thick beam at both ends (contact at
# eps_b itself, as the thick beam buckles into the thin one in the quasi-static protocol, is not:
# eps_b located by its own root-finding differs from theory.buckling_strain by about 1e-7)
CLEAN_MARGIN = 1.0 + 1e-6
# the finest tol a search accepts, per protocol: the continuation was measured converging at 1e-6
# (benchmarks/continuation/tol_cost.md) and the independent reference at 1e-7; the
# dynamic protocol's rate refinements grow 4x in cost per level and its references stop near 1e-5
TOL_FLOOR = {"quasistatic": 1e-7, "dynamic": 1e-6}


def is_clean(eps_contacts, eb_thick: float) -> bool:
    """Clean: contact came after the thick beam's buckling strain (x CLEAN_MARGIN) at every end."""
    return all(e is not None and e > CLEAN_MARGIN * eb_thick for e in eps_contacts)


@dataclass(frozen=True)
class Pair:
    """The beams of a D* search: thicknesses t < T, N segments, contact modulus Ec (no D)."""

    t: float
    T: float
    N: int
    Ec: float = 1.0e4

    def __post_init__(self):
        from ..model.scene import _finite

        for name in ("t", "T", "Ec"):
            _finite(name, getattr(self, name))  # (before t + T is formed)
        Scene(t=self.t, T=self.T, N=self.N, D=self.t + self.T, Ec=self.Ec)  # validates all but D

    def at(self, D: float, protocol: Protocol) -> Scene:
        return Scene(t=self.t, T=self.T, N=self.N, D=float(D), Ec=self.Ec, protocol=protocol)


@dataclass
class DstarResult:
    t: float
    T: float
    N: int
    dstar: float
    lo: float
    hi: float
    err: float  # measured on this case: see err_note and checks
    err_note: str
    lo_run: dict
    hi_run: dict
    status: str = "converged"  # 'converged', 'push-dependent', 'not-converged', 'unchecked'
    checks: List[dict] = field(default_factory=list)  # {setting, value, D, outcome, expected, held, level}
    levels: List[dict] = field(default_factory=list)  # the settings tried, each with its bracket
    runs: List[dict] = field(default_factory=list)
    rounds: int = 0
    wall_s: float = 0.0
    protocol: dict = field(default_factory=dict)  # the final settings
    eps_b_thick: float = 0.0
    clean: bool = True  # contact at both ends of the bracket after the thick beam buckled
    regime: str = ""

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def lam(self) -> float:
        return self.dstar / (self.t + self.T)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["lambda"] = self.lam
        return d


def _run_one(scene_dict: dict, resume: Optional[dict] = None) -> dict:
    """One run, as the search keeps it.  ``resume``: the record of another run's events to start
    from (a quasi-static run that differs from it only in the kick or the snap's damping); a
    quasi-static run hands its own back under "checkpoint", which the search keeps in memory and
    never caches."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from ..engine.runner import LammpsRunner
    from ..interrupts import task

    scene = Scene.from_dict(scene_dict)
    runner = LammpsRunner(reuse_approach=True, resume=resume)
    try:
        with task():
            res = runner.run(scene)
    except ContactRegimeError as exc:
        return dict(outcome="contact-regime", eps_contact=None, eps_snap=None, wall_s=0.0, steps=0, message=str(exc))
    loose = {"diagnostics": res.diagnostics} if res.diagnostics else {}
    if runner.checkpoint is not None:
        loose["checkpoint"] = runner.checkpoint
    return dict(outcome=res.outcome, eps_contact=res.eps_contact, eps_snap=res.eps_snap,
                wall_s=res.wall_s, steps=res.steps, **loose)


def event_free_key(scene: Scene) -> Optional[str]:
    """What a quasi-static run's course depends on but at its events: the scene but for the
    step-off (kick) and the snap's damping (None for a dynamic run, all of whose course depends
    on its damping)."""
    if scene.protocol.protocol != "quasistatic":
        return None
    return RunCache.key(scene.with_protocol(damping_ratio=0.5, gamma=None, kick=DEFAULT_KICK))


def _prepare_approach(scene_dict: dict) -> bool:
    """Compute (or load) the approach path a scene starts from, into the disk cache; False if
    that failed (the run itself then reports why)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from ..engine.approach import approach_for
    from ..interrupts import task

    try:
        with task():
            approach_for(Scene.from_dict(scene_dict))
    except Exception:  # the run that needs it raises the explained error
        return False
    return True


def _collect(finished, done: Callable[[int, dict], None]) -> None:
    """done(i, result()) for each (i, result) of ``finished`` (in the order the runs finish); the
    first error (of a run, or of done) is raised once all have ended."""
    error = None
    for i, result in finished:
        try:
            done(i, result())
        except Exception as exc:
            error = error or exc
    if error is not None:
        raise error


def _finished(futures: dict):
    """(i, its result) for futures {i: future}, in the order they finish."""
    from concurrent.futures import as_completed

    index = {f: i for i, f in futures.items()}
    return ((index[f], f.result) for f in as_completed(index))


class Evaluator:
    """Runs scenes of one pair, several at once, through the cache; retries an unresolved
    run once with eps_max doubled.

    Before the beams touch, a run depends on neither D nor the rate after contact, so runs of
    one setting share an approach path (:mod:`beadchain.engine.approach`, through the disk
    cache).  A batch's runs go to the pool at once, except those whose path this search has not
    computed yet and that share it with another run of the batch: that path is computed once,
    as a task of its own, and its runs follow it (else every worker would compute the same
    path at once).  Where workers would idle while paths are computed, they compute the paths
    of the checks to come (``upcoming``: scenes of the current settings' push check, and of the
    imperfection check where its path is not the current one rescaled), which the check round
    then finds ready.
    """

    def __init__(self, pair: Pair, store: RunCache, workers: int):
        self.pair = pair
        self.store = store
        self.workers = workers
        from ..interrupts import die_with_parent

        self.pool = ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent,
                                        initargs=(True,)) if workers > 1 else None
        self.runs: dict = {}  # every (protocol, D) run of this search
        # event_free_key -> the record of the events of a run of this search: a run that differs
        # only in the kick or the damping (those checks) starts from it (memory only: never cached)
        self.checkpoints: dict = {}
        self._approached: dict = {}  # approach key -> the largest D it was prepared for
        self._pending: dict = {}  # approach key -> (future, D) of a path computed ahead
        self.upcoming: Callable[[float], List[Scene]] = lambda D: []
        self.paths_ahead: List[str] = []  # keys of the paths computed ahead (for tests and reports)
        self.strays: dict = {}  # future -> scene of the abandoned runs still going
        # the runs a search may start on idle workers at its thick end (see spare): by default none
        self.spare_scenes: Callable[[float], List[Scene]] = lambda D: []
        self.spares: dict = {}  # cache key -> (scene, future) of the spare runs the checks have not taken
        self.spared: List[Scene] = []  # every spare run started (for tests and reports)

    def _ready(self, k: str, D: float) -> bool:
        pending = self._pending.get(k)
        if pending is not None and pending[0].done():
            del self._pending[k]
            if pending[0].result():
                self._approached[k] = max(pending[1], self._approached.get(k, -math.inf))
        return D <= self._approached.get(k, -math.inf)

    def _run_batch(self, scenes: Sequence[Scene], done: Callable[[int, dict], None]) -> None:
        """Run the scenes, calling done(i, result) as each run finishes, so that a finished run
        is kept where another of the batch fails; the first error is raised once every run of
        the batch has ended."""
        from ..engine.approach import key, no_disk

        dicts = [s.to_dict() for s in scenes]
        resumes = [self.checkpoints.get(event_free_key(s)) for s in scenes]
        if self.pool is None:
            _collect(((i, partial(_run_one, d, r)) for i, (d, r) in enumerate(zip(dicts, resumes))), done)
            return
        if no_disk() or all(s.protocol.protocol == "quasistatic" for s in scenes):
            # no disk cache: nothing to share a path through; quasi-static runs keep their
            # approach path in each worker (beadchain.engine.continuation); a spare run of the
            # same scene, ended or still going, is taken over, not started again
            _collect(_finished({i: self._spare_of(s) or self.pool.submit(_run_one, d, r)
                                for i, (s, d, r) in enumerate(zip(scenes, dicts, resumes))}), done)
            return
        groups: dict = {}  # approach key -> the runs that need that path, not computed yet
        for i, sc in enumerate(scenes):
            k = key(sc)
            if not self._ready(k, sc.D):
                groups.setdefault(k, []).append(i)
        shared = {k: idx for k, idx in groups.items() if len(idx) >= 2 or k in self._pending}
        paths = {}
        for k, idx in shared.items():
            D = max(scenes[i].D for i in idx)
            if k in self._pending and self._pending[k][1] >= D:
                paths[k] = self._pending.pop(k)
            else:
                paths[k] = (self.pool.submit(_prepare_approach, scenes[max(idx, key=lambda i: scenes[i].D)].to_dict()), D)
        waiting = {i for idx in shared.values() for i in idx}
        futures = {i: self.pool.submit(_run_one, dicts[i]) for i in range(len(scenes)) if i not in waiting}
        idle = self.workers - len(paths) - len(futures)
        if paths and idle > 0:  # workers that would wait for the paths: compute the checks' paths
            reach = max(sc.D for sc in scenes)
            for sc in self.upcoming(reach):
                k = key(sc)
                if idle <= 0:
                    break
                if k in paths or k in groups or k in self._pending or self._ready(k, sc.D):
                    continue
                self._pending[k] = (self.pool.submit(_prepare_approach, sc.to_dict()), sc.D)
                self.paths_ahead.append(k)
                idle -= 1
        for k, (fut, D) in paths.items():
            if fut.result():
                self._approached[k] = max(D, self._approached.get(k, -math.inf))
            for i in shared[k]:  # (if the path failed, the run explains why)
                futures[i] = self.pool.submit(_run_one, dicts[i])
        _collect(_finished(futures), done)

    def __call__(self, jobs: Sequence[Tuple[Protocol, float]]) -> List[dict]:
        scenes = [self.pair.at(D, p) for p, D in jobs]
        out: List[Optional[dict]] = [self.store.get(s) for s in scenes]
        first: dict = {}  # one run per distinct key: equivalent scenes (Scene.equivalent) share it
        for i, r in enumerate(out):
            if r is None:
                first.setdefault(self.store.key(scenes[i]), i)
        todo = list(first.values())

        def done(j: int, r: dict):
            i = todo[j]
            out[i] = self._finish(scenes[i], r)

        self._reap()
        self._run_batch([scenes[i] for i in todo], done)
        out = [r if r is not None else self.store.get(s) for s, r in zip(scenes, out)]
        for s, r in zip(scenes, out):
            self.runs[(s.protocol, s.D)] = r
        return out

    def _finish(self, scene: Scene, r: dict) -> dict:
        """A run's result as the search keeps it: its checkpoint kept aside, an unresolved run
        retried once with eps_max doubled, the result cached."""
        cp = r.pop("checkpoint", None)
        if cp is not None:
            self.checkpoints.setdefault(event_free_key(scene), cp)
        p = scene.protocol
        if r["outcome"] == "unresolved" and (p.eps_max or 0) < 0.5:
            from ..engine.numerics import resolve

            retry = scene.with_protocol(eps_max=min(0.5, 2.0 * resolve(scene).eps_max))
            r = self.store.get(retry) or _run_one(retry.to_dict())
            r.pop("checkpoint", None)
            self.store.put(retry, r)
        self.store.put(scene, r)
        return r

    # ---- runs one at a time (the asynchronous multi-section of bisect.Searcher)
    def launcher(self, p: Protocol) -> Optional["RunLauncher"]:
        """Runs of settings ``p`` started one at a time, for :class:`Searcher`; None where runs go
        in batches (one worker, or dynamic runs that share approach paths through the disk)."""
        from ..engine.approach import no_disk

        if self.pool is None or not (p.protocol == "quasistatic" or no_disk()):
            return None
        return RunLauncher(self, p)

    def start(self, p: Protocol, D: float) -> "Running":
        scene = self.pair.at(D, p)
        r = self.store.get(scene)
        if r is not None:
            f: Future = Future()
            f.set_result(r)
            return Running(scene, f, True, time.perf_counter())
        f = self.pool.submit(_run_one, scene.to_dict(), self.checkpoints.get(event_free_key(scene)))
        return Running(scene, f, False, time.perf_counter())

    def wait(self, handles: list) -> list:
        """[(handle, result)] of every run of ``handles`` that has finished: at least one, or none
        where a spare run ended first (freeing its worker; the check round takes its result).  A
        run that failed raises its error, once the others that finished are kept."""
        from concurrent.futures import FIRST_COMPLETED, wait

        spares = [f for _, f in self.spares.values() if not f.done()]
        done, _ = wait([h.future for h in handles] + spares, return_when=FIRST_COMPLETED)
        out, error = [], None
        for handle in handles:
            if handle.future not in done:
                continue
            try:
                r = handle.future.result()
                if not handle.cached:
                    r = self._finish(handle.scene, r)
            except Exception as exc:
                error = error or exc
                continue
            self.runs[(handle.scene.protocol, handle.scene.D)] = r
            out.append((handle, r))
        if error is not None:
            raise error
        return out

    # ---- spare runs: the checks of the thick end, on workers the search leaves idle
    def spare(self, p: Protocol, D: float, free: int) -> int:
        """Start up to ``free`` of the runs of ``spare_scenes(D)`` (the checks of settings p at the
        bracket's thick end D, whose own run has ended) that are neither known nor started: the
        check round takes them over, ended or still going (see _spare_of).  How many."""
        if self.pool is None or free <= 0:
            return 0
        if (p, D) not in self.runs:
            return 0
        started = 0
        for scene in self.spare_scenes(D):
            if started >= free:
                break
            k = self.store.key(scene)
            if k in self.spares or self.store.get(scene) is not None:
                continue
            f = self.pool.submit(_run_one, scene.to_dict(), self.checkpoints.get(event_free_key(scene)))
            self.spares[k] = (scene, f)
            self.spared.append(scene)
            started += 1
        return started

    def busy(self) -> int:
        """The workers the spare runs still hold."""
        return sum(1 for _, f in self.spares.values() if not f.done())

    def _spare_of(self, scene: Scene) -> Optional[Future]:
        """The future of the spare run of this scene, ended or going, taken over by the caller (its
        result then goes through _finish as any run of the batch does), or None."""
        spare = self.spares.pop(self.store.key(scene), None)
        return None if spare is None else spare[1]

    def abandon(self, handles: list) -> None:
        """Runs no longer needed: their workers finish them (cached as they end, where they end
        before the search does), or are stopped when the search closes."""
        for h in handles:
            if not h.cached and not h.future.cancel():
                self.strays[h.future] = h.scene

    def _reap(self) -> None:
        """The abandoned runs that have ended: cached (a resolved outcome only; errors dropped)."""
        for f in [f for f in self.strays if f.done()]:
            scene = self.strays.pop(f)
            try:
                r = f.result()
            except Exception:
                continue
            r.pop("checkpoint", None)
            if r.get("outcome") != "unresolved":
                self.store.put(scene, r)

    def close(self, interrupted: bool = False):
        if self.pool is None:
            return
        for scene, f in self.spares.values():  # spare runs the checks did not need: cached as strays
            self.strays[f] = scene
        self.spares.clear()
        self._reap()
        if interrupted or self.strays:  # the workers' runs are abandoned: stop them now, not when they finish
            for proc in list(getattr(self.pool, "_processes", {}).values()):
                proc.terminate()
            self.pool.shutdown(wait=True, cancel_futures=True)
            return
        self.pool.shutdown()


class Running(NamedTuple):
    """A run an :class:`Evaluator` started (``cached``: its result was in the cache)."""

    scene: Scene
    future: Future
    cached: bool
    started: float  # time.perf_counter() at its start


@dataclass
class RunLauncher:
    """An :class:`Evaluator`'s runs of one setting, started one at a time (bisect.Launcher)."""

    evaluate: Evaluator
    protocol: Protocol

    def start(self, D: float):
        return self.evaluate.start(self.protocol, D)

    def wait(self, handles) -> list:
        return self.evaluate.wait(handles)

    def elapsed(self, handle: Running) -> float:
        return time.perf_counter() - handle.started

    def abandon(self, handles) -> None:
        self.evaluate.abandon(handles)

    def spare(self, D: float, free: int) -> int:
        return self.evaluate.spare(self.protocol, D, free)

    def busy(self) -> int:
        return self.evaluate.busy()


def find_dstar(pair: Pair, tol: float = 1e-4, protocol: Optional[Protocol] = None, workers: int = 1,
               guess: Optional[float] = None, cache: Optional[Path] = None, progress=None,
               spread: Optional[float] = None, verify: bool = True, decide_early: bool = True) -> DstarResult:
    """D* for a :class:`Pair` of beams, verified on the case itself.

    The search brackets and multi-sections to ``tol`` at ``protocol``'s settings, then checks
    both ends with the push / 10, the rate / 4 and the imperfection / 10
    (:mod:`beadchain.search.convergence`), refining the settings and searching on until every
    check holds.  ``verify=False`` skips the checks (the result says so).

    ``protocol`` None is the quasi-static protocol (the continuation of
    :mod:`beadchain.engine.continuation`, MODEL.md's rate -> 0 and push -> 0 limit computed
    directly); a Protocol is used as given (``Protocol()`` for damped dynamics, whose search starts
    faster where :func:`beadchain.search.start.first_settings` was measured to hold when
    ``protocol=first_settings(t, T, N)``).

    ``guess`` and ``spread`` (relative) set where the search starts; they change the number
    of runs, not the bracket.  ``decide_early`` (default) ends thin-side runs as soon as the thin
    beam's snap is certain (:class:`Protocol`); the ``early`` check runs the bracket's thin end
    in full, so an early decision the full run would not make shows there.
    """
    if not isinstance(pair, Pair):
        raise ParameterError("pair", pair, "must be a beadchain.Pair(t, T, N, Ec)")
    t, T, N = pair.t, pair.T, pair.N
    if protocol is not None and not isinstance(protocol, Protocol):
        raise ParameterError("protocol", protocol, "must be a beadchain.Protocol or None")
    protocol = protocol or Protocol(protocol="quasistatic")
    # the early decision is the dynamic protocol's shortcut (a continuation ends at the snap anyway)
    protocol = protocol.replace(decide_early=decide_early and protocol.protocol == "dynamic")
    pair.at(t + T, protocol)  # validates the protocol
    dmin = 0.5 * (t + T) * (1.0 + 1e-6)
    check_tol(tol, dmin)
    floor = TOL_FLOOR[protocol.protocol]
    if not tol >= floor:
        raise ParameterError("tol", tol, f"must be at least {floor:g} with the {protocol.protocol} protocol: finer, its "
                             "checks move D* by more than tol at every refinement of its settings, each refinement "
                             "costs about four times the last, and the search would not end in useful time")
    if spread is not None and not (isinstance(spread, (int, float)) and 0 < spread < 0.5):
        raise ParameterError("spread", spread, "must be in (0, 0.5)")
    if guess is not None and not (isinstance(guess, (int, float)) and math.isfinite(guess) and dmin < guess < 1.0):
        raise ParameterError("guess", guess, f"must be in ((t+T)/2 = {0.5 * (t + T):.6g}, 1) (a distance D)")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "must be an integer >= 1")
    from ..engine.approach import no_disk
    from .._resources import cache_dir

    if not no_disk():
        cache_dir()  # a bad $BEADCHAIN_CACHE is refused here, not in the workers that keep approach paths
    store = RunCache(cache)
    start = time.perf_counter()
    evaluate = Evaluator(pair, store, workers)
    searchers: List[Searcher] = []

    def search(p: Protocol, g: float, s: float, seed: dict):
        # the push and imperfection checks of these settings need approach paths of their own:
        # idle workers compute them ahead (the rate, window and early checks share this path;
        # the imperfection check's is this path rescaled where it can be, not run)
        ahead = [q for name, _, q in variants(p, check_strain)
                 if name == "push" or name == "imperfection" and not rescales_from(pair.at(g, q), pair.at(g, p))
                 ] if verify else []
        evaluate.upcoming = lambda D: [pair.at(D, q) for q in ahead]
        # the quasi-static checks of the thick end, on workers the search would leave idle: the
        # shortest first (those that start from the end's own record; QS_COST)
        checked = variants(p, check_strain) if verify and p.protocol == "quasistatic" else []
        checks = [q for _, _, q in sorted(checked, key=lambda c: -QS_COST[c[0]])]
        evaluate.spare_scenes = lambda D: [pair.at(D, q) for q in checks]
        searcher = Searcher(lambda Ds: evaluate([(p, D) for D in Ds]), dmin=dmin, tol=tol, workers=workers,
                            progress=progress, launcher=evaluate.launcher(p))
        searcher.seed(seed)
        searchers.append(searcher)
        return searcher.search(g, s, min_step=s)

    from ..engine.approach import rescales_from
    from ..engine.numerics import resolve

    g0, s0 = first_guess(t, T, N)
    g = guess or g0
    s = spread if spread is not None else (s0 if guess is None else 0.03)
    check_strain = resolve(pair.at(g, protocol)).check_strain
    try:
        verdict = converge(search, evaluate, protocol, g, s, check_strain,
                           tol=tol, verify=verify, N=N, progress=progress)
    except BaseException:
        evaluate.close(interrupted=True)
        raise
    evaluate.close()
    final = verdict.final
    lo, hi = final.lo, final.hi
    lo_run, hi_run = evaluate.runs[(final.protocol, lo)], evaluate.runs[(final.protocol, hi)]
    eb = theory.buckling_strain(T, N)
    ec = [r.get("eps_contact") for r in (lo_run, hi_run)]
    clean = is_clean(ec, eb)
    ratio = min(e or 0 for e in ec) / eb
    regime = (f"clean: contact after the thick beam buckled at both ends (eps_c / eps_b(T) >= {ratio:.3f})" if clean else
              f"not clean: contact at eps_c = {min(e or 0 for e in ec):.4g} <= {CLEAN_MARGIN} x eps_b(T) = "
              f"{CLEAN_MARGIN * eb:.4g}; the switch is set by contact before the thick beam buckles")
    runs = [dict(r, D=D, push=p.push, rate_factor=p.rate_factor, rate=p.rate, imperfection=p.imperfection,
                 protocol=p.protocol, check_strain=p.check_strain) for (p, D), r in evaluate.runs.items()]
    return DstarResult(
        t=t, T=T, N=N, dstar=final.dstar, lo=lo, hi=hi, err=verdict.err, err_note=verdict.note,
        lo_run=dict(lo_run, D=lo), hi_run=dict(hi_run, D=hi), status=verdict.status,
        checks=[c.to_dict() for c in verdict.checks], levels=[lv.to_dict() for lv in verdict.levels],
        runs=runs, rounds=sum(sr.rounds for sr in searchers) + sum(1 for lv in verdict.levels if lv.checks),
        wall_s=time.perf_counter() - start, protocol=asdict(final.protocol),
        eps_b_thick=eb, clean=clean, regime=regime,
    )
