"""Finding D*: bracketing from a first guess, then parallel multi-section on D.

The search only needs an outcome function D -> RunResult-like dict (keys
``outcome``, ``eps_contact``, ``eps_snap``, ``wall_s``); :func:`find_dstar`
uses LAMMPS runs, the tests use cheap stand-ins.  Each round evaluates K
distances at once (one process, one LAMMPS instance each), so a round shrinks
the bracket by K + 1.

Rules:
- ``thick`` at D is a valid low end, ``thin`` a valid high end;
- ``no-contact`` means D is too large: come down (it is never a high end);
- ``unresolved`` means eps_max was too small: the run is repeated with eps_max
  doubled (up to 0.5), after that the search stops with SearchError;
- ``apart``, or a thick/thin pattern that is not one clean switch, stops the
  search with SearchError: such a case is reported, never turned into a number.
"""
from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from . import __version__, theory
from ._resources import cache_dir, data_json
from .errors import ParameterError, SearchError
from .scene import Protocol, Scene

OutcomeFn = Callable[[Sequence[float]], List[dict]]
CLEAN_MARGIN = 1.0  # a D* is called clean where contact comes after eps_b of the thick beam at both ends


def _slope_for(entry, ratio: float) -> float:
    """A rate slope: a number, or [[max T/t, slope], ..., [None, slope]] by T/t."""
    if isinstance(entry, (int, float)):
        return float(entry)
    for max_ratio, slope in entry:
        if max_ratio is None or ratio <= max_ratio:
            return float(slope)
    return float(entry[-1][1])


def protocol_error(N: int, protocol: Protocol, t: float, T: float) -> tuple:
    """Systematic error of D* from the protocol, from the measurements in data/error_model.json
    (scripts/error_vs_runtime.py at two pairs, scripts/sweep_rate_check.py over the sweep's
    pairs): D* moves linearly with rate_factor * damping at small rates, with a slope per N and
    T/t range, scaled with t + T.  Unmeasured N take the largest measured slope for that T/t.
    Where the dynamic D* was measured far from the quasi-static one (N = 62, T/t <= 2) the
    note says so: the error given there is a lower bound.  Returns (error, note)."""
    e, note, _ = _protocol_error(data_json("error_model.json", default={}), N, protocol, t, T)
    return e, note


def _protocol_error(model: dict, N: int, protocol: Protocol, t: float, T: float) -> tuple:
    """(error, note, rate_converged) of :func:`protocol_error` from the loaded error model."""
    slopes = {int(k): v for k, v in model.get("rate_slope", {}).items()}
    if not slopes:
        return 0.0, "no error model found: bracket half-width only", True
    ratio = T / t
    if protocol.protocol == "quasistatic":
        qs = model.get("quasistatic_error", 0.0)
        if isinstance(qs, dict):  # per N (a number or by T/t, as rate_slope); unmeasured N take the largest
            qs = {int(k): _slope_for(v, ratio) for k, v in qs.items()}
            e = qs.get(N, max(qs.values()))
            src = "measured" if N in qs else "largest measured"
        else:
            e, src = qs, "measured"
        return e, f"quasi-static error {e:.1e} ({src}: spread of the quasi-static D* over its strain step and force tolerance, and its non-monotonic window, data/error_model.json)", True
    from .numerics import rate_unit

    # an explicit rate, in rate_factor units
    rf = protocol.rate_factor if protocol.rate is None else protocol.rate / rate_unit(t, N)
    zeta = protocol.damping_ratio if protocol.gamma is None else model.get("damping_ref", 0.5)
    if N in slopes:
        slope, src = _slope_for(slopes[N], ratio), "measured"
    else:
        worst = max(slopes, key=lambda n: _slope_for(slopes[n], ratio))
        slope, src = _slope_for(slopes[worst], ratio), f"largest measured slope (N = {worst})"
    scale = (t + T) / model.get("sum_ref", t + T)  # D*, and so its error, scales with t + T
    e = abs(slope) * rf * zeta / model.get("damping_ref", 0.5) * scale
    note = f"rate error {e:.1e} ({src} at T/t = {ratio:.3g}: {abs(slope):.2g} x rate_factor x damping/{model.get('damping_ref', 0.5)})"
    unconverged = {int(k): v for k, v in model.get("rate_unconverged", {}).items()}
    limit = unconverged.get(N, max(unconverged.values()) if unconverged and N not in slopes else None)
    converged = limit is None or ratio > limit
    if not converged:
        note += (f"; NOT rate-converged: for N = {N if N in unconverged else max(unconverged)} and T/t <= {limit:g} "
                 "the dynamic D* was measured up to 7.8e-3 above the quasi-static one at the default rate, and at "
                 "T/t = 1.33 still 5.4e-4 above it at rate_factor 0.005, so this is a lower bound: "
                 "use --protocol quasistatic (the model's protocol)")
    return e, note, converged


@dataclass
class DstarResult:
    t: float
    T: float
    N: int
    dstar: float
    lo: float
    hi: float
    err: float  # bracket half-width + the protocol's systematic error (see err_note)
    err_note: str
    lo_run: dict
    hi_run: dict
    runs: List[dict] = field(default_factory=list)
    rounds: int = 0
    wall_s: float = 0.0
    protocol: dict = field(default_factory=dict)
    eps_b_thick: float = 0.0
    clean: bool = True  # contact at both ends of the bracket well after the thick beam buckled
    regime: str = ""
    rate_converged: bool = True  # False where the error model measured the dynamic D* far off (err is a lower bound)

    @property
    def lam(self) -> float:
        return self.dstar / (self.t + self.T)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["lambda"] = self.lam
        return d


def _measured_lambdas() -> dict:
    table = data_json("lambda_measured.json", default={"lambda": {}})["lambda"]
    return {int(k): float(v) for k, v in table.items()}


def first_guess(t: float, T: float, N: int):
    """A starting D near the expected D*, and how far off it may be (relative).

    From this model's own measured lambda_N (data/lambda_measured.json), interpolated in
    log N between measured N, or else the Bellini-truss form with this chain's xi_N.  The
    guess only sets where the search starts, never its result.
    """
    table = _measured_lambdas()
    if table:
        Ns = sorted(table)
        if Ns[0] <= N <= Ns[-1]:
            lam = float(np.interp(math.log(N), [math.log(n) for n in Ns], [table[n] for n in Ns]))
            spread = 0.03 if N in table else 0.08
            return max(lam * (t + T), 0.5 * (t + T) * 1.05), spread
    lam = 0.5 + math.sqrt(theory.xi(N) / 2.0)
    return max(lam * (t + T), 0.5 * (t + T) * 1.05), 0.1


class Searcher:
    """Bracketing and multi-section with an outcome function that evaluates several D at once."""

    def __init__(self, evaluate: OutcomeFn, dmin: float, tol: float, workers: int = 1,
                 progress: Optional[Callable[[dict], None]] = None, max_rounds: int = 60):
        if not tol > 0:
            raise ParameterError("tol", tol, "must be > 0")
        if workers < 1:
            raise ParameterError("workers", workers, "must be an integer >= 1")
        self.evaluate = evaluate
        self.dmin = dmin
        self.tol = tol
        self.K = int(workers)
        self.progress = progress
        self.max_rounds = max_rounds
        self.runs: Dict[float, dict] = {}
        self.rounds = 0

    def _eval(self, Ds: Sequence[float]) -> None:
        todo = [D for D in Ds if D not in self.runs]
        if not todo:
            return
        self.rounds += 1
        if self.rounds > self.max_rounds:
            raise SearchError(f"D* search did not converge in {self.max_rounds} rounds")
        for D, res in zip(todo, self.evaluate(todo)):
            self.runs[D] = dict(res, D=D)
        if self.progress is not None:
            lo, hi = self._bracket()
            self.progress(dict(round=self.rounds, runs=len(self.runs), lo=lo, hi=hi))

    def _sorted(self):
        return sorted(self.runs.items())

    def _bracket(self):
        """The tightest (lo, hi) with lo thick and hi thin, checking the pattern is one clean switch."""
        seq = [(D, r["outcome"]) for D, r in self._sorted() if r["outcome"] in ("thick", "thin")]
        lo = max((D for D, o in seq if o == "thick"), default=None)
        hi = min((D for D, o in seq if o == "thin"), default=None)
        return lo, hi

    def _check_clean(self):
        for D, r in self._sorted():
            if r["outcome"] == "apart":
                raise SearchError(f"at D = {D:.6g} both beams flipped away from each other (apart): no clean thick->thin switch")
            if r["outcome"] == "unresolved":
                raise SearchError(f"at D = {D:.6g} the beams touched but nothing snapped by eps_max; raise --eps-max")
            if r["outcome"] == "contact-regime":
                raise SearchError(f"at D = {D:.6g}: {r.get('message', 'straight beams met')}; no D* above it")
        seq = [(D, r["outcome"]) for D, r in self._sorted() if r["outcome"] in ("thick", "thin")]
        switches = sum(1 for (_, a), (_, b) in zip(seq, seq[1:]) if a != b)
        if switches > 1 or (seq and switches == 1 and seq[0][1] != "thick"):
            pattern = ", ".join(f"{D:.5g}:{o}" for D, o in seq)
            raise SearchError(f"outcomes do not switch cleanly from thick to thin with D ({pattern})")
        nc = [D for D, r in self.runs.items() if r["outcome"] == "no-contact"]
        thin = [D for D, r in self.runs.items() if r["outcome"] == "thin"]
        if nc and thin and min(nc) < max(thin):
            raise SearchError("no-contact below a thin outcome: the runs are inconsistent (check the push and eps_max)")

    def search(self, guess: float, spread: float = 0.1, min_step: float = 0.05) -> tuple:
        """Bracket D* starting from ``guess`` (K points spread by +-``spread``), stepping
        outward by factors of 1 + g with g = max(spread, min_step) doubling every round (so a
        narrow start far from D* still brackets it in a few rounds), then multi-section to ``tol``."""
        K = self.K
        grow = max(spread, min_step)
        if K == 1:
            first = [guess]
        else:
            first = [guess * (1.0 + spread * (2.0 * i / (K - 1) - 1.0)) for i in range(K)]
        self._eval([max(D, self.dmin) for D in first])
        # ---- bracketing
        while True:
            self._check_clean()
            lo, hi = self._bracket()
            if lo is not None and hi is not None:
                break
            Ds = [D for D, _ in self._sorted()]
            nc = [D for D, r in self.runs.items() if r["outcome"] == "no-contact"]
            if lo is None:
                # everything so far is thin (or no contact): go down toward contact distance
                base = min(Ds)
                if base <= self.dmin * 1.0000001:
                    raise SearchError(
                        f"even at D = {base:.6g}, just above (t+T)/2, the thick beam does not snap: no D* above contact"
                    )
                step = 1.0 + grow
                new = [max(self.dmin, base / step ** (i + 1)) for i in range(K)]
                grow = min(2.0 * grow, 1.0)
            else:
                # only thick so far, or thick below no-contact
                top = max(D for D, r in self.runs.items() if r["outcome"] == "thick")
                if nc and min(nc) > top:
                    ceiling = min(nc)
                    new = [top + (ceiling - top) * (i + 1) / (K + 1) for i in range(K)]
                else:
                    step = 1.0 + grow
                    new = [top * step ** (i + 1) for i in range(K)]
                    grow = min(2.0 * grow, 1.0)
            self._eval(sorted(set(new)))
        # ---- multi-section
        while hi - lo > self.tol:
            new = [lo + (hi - lo) * (i + 1) / (K + 1) for i in range(K)]
            self._eval(new)
            self._check_clean()
            lo, hi = self._bracket()
        return lo, hi


# ----------------------------------------------------------------------------
# LAMMPS-backed evaluation, parallel over processes, with a cache of finished runs
# ----------------------------------------------------------------------------

def _run_one(scene_dict: dict) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from .runner import LammpsRunner

    from .errors import ContactRegimeError

    scene = Scene.from_dict(scene_dict)
    try:
        res = LammpsRunner(reuse_approach=True).run(scene)
    except ContactRegimeError as exc:
        return dict(outcome="contact-regime", eps_contact=None, eps_snap=None, wall_s=0.0, steps=0, message=str(exc))
    return dict(outcome=res.outcome, eps_contact=res.eps_contact, eps_snap=res.eps_snap,
                wall_s=res.wall_s, steps=res.steps)


class RunCache:
    """Finished runs by scene, in an append-only JSON-lines file (safe to interrupt)."""

    def __init__(self, path: Optional[Path]):
        self.path = Path(path) if path else None
        self.data: Dict[str, dict] = {}
        if self.path and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    rec = json.loads(line)
                    self.data[rec["key"]] = rec["result"]
                except (ValueError, KeyError):
                    continue  # a line cut short by a kill: ignore it

    @staticmethod
    def key(scene: Scene) -> str:
        # the package version is part of the key: a run of another version is not reused
        return json.dumps(dict(scene.to_dict(), version=__version__), sort_keys=True)

    def get(self, scene: Scene) -> Optional[dict]:
        return self.data.get(self.key(scene))

    def put(self, scene: Scene, result: dict):
        k = self.key(scene)
        self.data[k] = result
        if self.path:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "a") as fh:
                fh.write(json.dumps({"key": k, "result": result}) + "\n")
                fh.flush()
                os.fsync(fh.fileno())


def default_cache_path() -> Path:
    return cache_dir() / "runs.jsonl"


UNCLEAN_NOTE = ("; NOT covered: this D* is not clean, and an unclean D* moves with the rate and the push by more "
                "than this (measured on the sweep pairs: up to 1.5e-3 between rate_factor 0.08 and 0.02 for N = 4; "
                "data/results/sweep_rate_check.md)")


def find_dstar(t: float, T: float, N: int, tol: float = 1e-4, protocol: Optional[Protocol] = None,
               Ec: float = 1e4, workers: int = 1, guess: Optional[float] = None,
               cache: Optional[Path] = None, progress=None, spread: Optional[float] = None) -> DstarResult:
    """D* for (t, T, N) by bracketing and multi-section with real runs.

    ``guess`` and ``spread`` (relative) set where the search starts; given a spread, the
    bracketing also steps outward by that factor (a narrow start around a D* known from
    another protocol).  Neither changes the bracket, only the number of runs.
    """
    if spread is not None and not 0 < spread < 0.5:
        raise ParameterError("spread", spread, "must be in (0, 0.5)")
    protocol = protocol or Protocol()
    Scene(t=t, T=T, N=N, D=t + T, Ec=Ec, protocol=protocol)  # validates everything but D
    dmin = 0.5 * (t + T) * (1.0 + 1e-6)
    store = RunCache(cache)
    start = time.perf_counter()
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None

    def evaluate(Ds):
        scenes = [Scene(t=t, T=T, N=N, D=float(D), Ec=Ec, protocol=protocol) for D in Ds]
        out: List[Optional[dict]] = [store.get(s) for s in scenes]
        todo = [i for i, r in enumerate(out) if r is None]
        dicts = [scenes[i].to_dict() for i in todo]
        results = list(pool.map(_run_one, dicts)) if pool else [_run_one(d) for d in dicts]
        for i, r in zip(todo, results):
            if r["outcome"] == "unresolved" and (protocol.eps_max or 0) < 0.5:
                from .numerics import resolve

                bigger = min(0.5, 2.0 * resolve(scenes[i]).eps_max)
                retry = scenes[i].with_protocol(eps_max=bigger)
                r = store.get(retry) or _run_one(retry.to_dict())
                store.put(retry, r)
            store.put(scenes[i], r)
            out[i] = r
        return out

    try:
        searcher = Searcher(evaluate, dmin=dmin, tol=tol, workers=workers, progress=progress)
        g, s0 = first_guess(t, T, N)
        if spread is not None:
            lo, hi = searcher.search(guess or g, spread, min_step=spread)
        else:
            lo, hi = searcher.search(guess or g, s0 if guess is None else 0.03)
    finally:
        if pool:
            pool.shutdown()
    runs = [r for _, r in sorted(searcher.runs.items())]
    perr, pnote, converged = _protocol_error(data_json("error_model.json", default={}), N, protocol, t, T)
    eb = theory.buckling_strain(T, N)
    ec = [searcher.runs[x].get("eps_contact") for x in (lo, hi)]
    clean = all(e is not None and e > CLEAN_MARGIN * eb for e in ec)
    ratio = min(e or 0 for e in ec) / eb
    regime = (f"clean: contact after the thick beam buckled at both ends (eps_c / eps_b(T) >= {ratio:.3f})" if clean else
              f"not clean: contact at eps_c = {min(e or 0 for e in ec):.4g} <= {CLEAN_MARGIN} x eps_b(T) = "
              f"{CLEAN_MARGIN * eb:.4g}; the switch is set by contact before buckling (push- and rate-sensitive)")
    return DstarResult(
        eps_b_thick=eb, clean=clean, regime=regime, rate_converged=converged,
        t=t, T=T, N=N, dstar=0.5 * (lo + hi), lo=lo, hi=hi, err=0.5 * (hi - lo) + perr,
        err_note=f"bracket half-width {0.5 * (hi - lo):.1e} + {pnote}" + ("" if clean else UNCLEAN_NOTE),
        lo_run=searcher.runs[lo], hi_run=searcher.runs[hi], runs=runs, rounds=searcher.rounds,
        wall_s=time.perf_counter() - start, protocol=asdict(protocol),
    )
