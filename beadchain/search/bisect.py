"""Bracketing and multi-section on D, behind an outcome function.

The search only needs a function Ds -> results (dicts with at least ``outcome``); the D*
search (:mod:`beadchain.search.dstar`) gives it LAMMPS runs, the tests give it cheap stand-ins.
Each round evaluates K distances at once, so a round shrinks the bracket by K + 1.

Rules:
- ``thick`` at D is a valid low end, ``thin`` a valid high end;
- ``no-contact`` means D is too large: come down (it is never a high end);
- ``unresolved``, ``apart``, ``contact-regime``, or a thick/thin pattern that is not one
  clean switch, stop the search with SearchError: such a case is reported, never turned
  into a number;
- every round counts toward ``max_rounds``, new points or not, so every search ends.

With a :class:`Launcher` (runs started one at a time and collected as they finish) and more
than one worker, the multi-section is asynchronous: each worker, as it frees, starts the next
distance at once instead of waiting for the round's slowest run.  A thin-side run of very
unequal beams takes 10x a thick-side one (its thin beam snaps, slowly, at the end), so a round
of a synchronous multi-section is mostly one worker waiting.  The next distance splits a gap
between the bracket's ends and the distances still running (each finished run counts as a
round) at its mid-point: the gap whose run is expected to narrow the bracket most per second
(D* uniform in the bracket; each outcome's median wall so far), and a free worker waits for a
run that is expected to end soon rather than start one that would not know its result.
"""
from __future__ import annotations

import math
import os
from typing import Callable, Dict, List, Optional, Protocol, Sequence

import numpy as np

from ..model import theory
from .._resources import data_json
from ..errors import ParameterError, SearchError, UncleanSwitchError

OutcomeFn = Callable[[Sequence[float]], List[dict]]


class Launcher(Protocol):
    """Runs started one at a time: ``start(D)`` a handle; ``wait(handles)`` [(handle, result)] of
    every run that has finished (waits for one; a launcher with spare runs may also come back with
    none when one of those ends); ``elapsed(handle)`` the seconds since a run started;
    ``abandon(handles)`` runs whose results are no longer needed.  Optional: ``busy()`` the
    workers its spare runs hold, and ``spare(D, free)`` spare runs started at D on up to ``free``
    idle workers (the checks of a bracket end, say), how many."""

    def start(self, D: float): ...

    def wait(self, handles) -> list: ...

    def elapsed(self, handle) -> float: ...

    def abandon(self, handles) -> None: ...


def _measured_lambdas() -> dict:
    table = data_json("lambda_measured.json", default={"lambda": {}})["lambda"]
    return {int(k): float(v) for k, v in table.items()}


SPREAD_MIN = 0.003  # relative; 5x the largest leave-one-out error of the N = 2 table, 2x N = 4's inside it


def _by_ratio(N: int, ratio: float):
    """lambda at T/t = ``ratio`` from the N's row of the by-ratio table, interpolated in log(T/t),
    and the spread to start with: up to half the change of lambda across the table's interval,
    in the middle of it, falling to SPREAD_MIN on the rows themselves (at most 0.03); None
    outside the table."""
    rows = data_json("lambda_measured.json", default={}).get("by_ratio", {}).get(str(N))
    if not rows or len(rows) < 2:
        return None
    x = [math.log(r) for r, _ in rows]
    y = [lam for _, lam in rows]
    lx = math.log(ratio)
    if not x[0] <= lx <= x[-1]:
        return None
    i = min(int(np.searchsorted(x, lx, side="right")) - 1, len(x) - 2)
    jump = abs(y[i + 1] - y[i]) / min(y[i], y[i + 1])
    u = (lx - x[i]) / (x[i + 1] - x[i])  # 0 and 1 on the table's rows, where the guess is measured
    return float(np.interp(lx, x, y)), min(0.03, max(SPREAD_MIN, 2.0 * jump * u * (1.0 - u)))


def first_guess(t: float, T: float, N: int):
    """A starting D near the expected D*, and how far off it may be (relative).

    From this model's own measured lambda = D*/(t+T) (beadchain/data/lambda_measured.json): by T/t for
    an N with a by-ratio table and T/t inside it (scripts/lambda_guess_table.py), else lambda_N
    interpolated in log N between measured N, or else the Bellini-truss form with this chain's
    xi_N.  The guess only sets where the search starts (and so how many runs it needs), never
    its result: the search brackets outward from there until the outcomes switch.
    """
    hit = _by_ratio(N, T / t)
    if hit is not None:
        lam, spread = hit
        return max(lam * (t + T), 0.5 * (t + T) * 1.05), spread
    table = _measured_lambdas()
    if table:
        Ns = sorted(table)
        if Ns[0] <= N <= Ns[-1]:
            lam = float(np.interp(math.log(N), [math.log(n) for n in Ns], [table[n] for n in Ns]))
            spread = 0.03 if N in table else 0.08
            return max(lam * (t + T), 0.5 * (t + T) * 1.05), spread
    lam = 0.5 + math.sqrt(theory.xi(N) / 2.0)
    return max(lam * (t + T), 0.5 * (t + T) * 1.05), 0.1


# a free worker waits for a run going that is expected to end within this fraction of the
# expected wall of the run it would start (see Searcher._soon)
WAIT = 0.5

TOL_MIN_REL = 1e-9  # a bracket narrower than 1e-9 of D is below what a run resolves


def check_tol(tol, dmin: float) -> None:
    """A bisection tolerance: a finite number between 1e-9 of the contact distance and 0.1."""
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) \
            or not TOL_MIN_REL * dmin <= tol <= 0.1:
        raise ParameterError("tol", tol, f"must be in [{TOL_MIN_REL * dmin:.2g}, 0.1] (1e-9 of (t+T)/2 up to 0.1)")


def cap_workers(workers: int, note=None) -> int:
    """Workers of a local search: at least 1, at most the machine's cores (with a note)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", workers, "must be an integer >= 1")
    cores = os.cpu_count() or 1
    if workers > cores:
        if note is not None:
            note(f"note: --workers {workers} is more than this machine's {cores} cores; using {cores}")
        return cores
    return workers


class Searcher:
    """Bracketing and multi-section with an outcome function that evaluates several D at once."""

    def __init__(self, evaluate: OutcomeFn, dmin: float, tol: float, workers: int = 1,
                 progress: Optional[Callable[[dict], None]] = None, max_rounds: int = 60,
                 launcher: Optional[Launcher] = None):
        check_tol(tol, dmin)
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ParameterError("workers", workers, "must be an integer >= 1")
        self.evaluate = evaluate
        self.dmin = dmin
        self.tol = tol
        self.K = int(workers)
        self.progress = progress
        self.max_rounds = max_rounds
        self.launcher = launcher
        self.runs: Dict[float, dict] = {}
        self.rounds = 0

    def seed(self, runs: Dict[float, dict]) -> None:
        """Results already known at these distances (the bracket ends' runs of a check whose
        settings the search now adopts): the search starts from them."""
        for D, r in runs.items():
            self.runs[float(D)] = dict(r, D=float(D))

    def _eval(self, Ds: Sequence[float]) -> None:
        # every call is a round, new points or not: a search whose new points coincide with old
        # ones (a tolerance below the floating-point spacing) still ends
        self._count("rounds")
        todo = [D for D in Ds if D not in self.runs]
        if not todo:
            return
        for D, res in zip(todo, self.evaluate(todo)):
            self.runs[D] = dict(res, D=D)
        self._report()

    def _count(self, unit: str) -> None:
        """One more round (of the asynchronous search: one more run); past max_rounds, SearchError."""
        self.rounds += 1
        if self.rounds > self.max_rounds:
            lo, hi = self._bracket()
            raise SearchError(f"D* search did not converge in {self.max_rounds} {unit} (bracket [{lo}, {hi}]); "
                              "a --tol below the resolution of D, or no switch in reach")

    def _report(self):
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
            raise UncleanSwitchError(f"outcomes do not switch cleanly from thick to thin with D ({pattern})")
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
        asynchronous = self.launcher is not None and K > 1
        if not self.runs:  # runs handed in with seed() stand for the first round
            first = [max(D, self.dmin) for D in first]
            if asynchronous:
                self._async(first)
            else:
                self._eval(first)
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
                    if all(r["outcome"] == "no-contact" for r in self.runs.values()):
                        raise SearchError(f"the beams never touch up to eps_max, even at D = {base:.6g} just above "
                                          "(t+T)/2: raise --eps-max")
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
                    if ceiling - top <= self.tol:
                        raise SearchError(
                            f"thick up to D = {top:.6g} and no contact from D = {ceiling:.6g} on: the thin beam "
                            "never snaps before eps_max at any D that touches; raise --eps-max")
                    new = [top + (ceiling - top) * (i + 1) / (K + 1) for i in range(K)]
                else:
                    step = 1.0 + grow
                    new = [top * step ** (i + 1) for i in range(K)]
                    grow = min(2.0 * grow, 1.0)
            self._eval(sorted(set(new)))
        # ---- multi-section
        if asynchronous:
            return self._async([])
        while hi - lo > self.tol:
            new = [lo + (hi - lo) * (i + 1) / (K + 1) for i in range(K)]
            self._eval(new)
            self._check_clean()
            lo, hi = self._bracket()
        return lo, hi

    def _async(self, first: List[float]) -> tuple:
        """Runs with every worker busy, each started as soon as one ends: ``first``, then the
        next distance of :meth:`_next` while one is left, until the bracket is within tol or
        (before there is a bracket) no run is going and none is left to start: (lo, hi)."""
        running: list = []  # (handle, D)
        todo = [D for D in first if D not in self.runs]
        try:
            while True:
                lo, hi = self._bracket()
                if lo is not None and hi is not None and hi - lo <= self.tol:
                    break
                busy = getattr(self.launcher, "busy", lambda: 0)
                while len(running) + busy() < self.K:
                    D = todo.pop(0) if todo else self._next(lo, hi, sorted(D for _, D in running), self.K - len(running))
                    if D is None or (not todo and self._soon(running, lo, hi, D)):
                        break
                    running.append((self.launcher.start(D), D))
                if not running:
                    break
                self._spare(running, lo, hi, self.K - len(running) - busy())
                for handle, res in self.launcher.wait([h for h, _ in running]):
                    i = next(i for i, (h, _) in enumerate(running) if h is handle)
                    D = running.pop(i)[1]
                    self._count("runs")
                    self.runs[D] = dict(res, D=D)
                self._report()
                self._check_clean()
        finally:
            self.launcher.abandon([h for h, _ in running])
        return self._bracket()

    def _spare(self, running: list, lo: Optional[float], hi: Optional[float], free: int) -> None:
        """Workers left idle while the runs going end (waiting for one that ends soon, or with no gap
        left to cut): where the launcher has spare runs, spare runs at the bracket's thick end (its
        checks, which the search needs if that end stays; see Evaluator.spare), when the runs going
        leave no gap wider than tol (no run of the search's own is needed after them), or when a
        thick run fits before the first of them is expected to end (one going for longer than a
        thick run is expected to be a thin one)."""
        spare = getattr(self.launcher, "spare", None)
        if spare is None or free <= 0 or lo is None or hi is None:
            return
        inside = [(h, d) for h, d in running if lo < d < hi]
        if not inside:
            return
        ends = [lo] + sorted(d for _, d in inside) + [hi]
        last = all(b - a <= self.tol for a, b in zip(ends, ends[1:]))
        walls = self._walls()

        def left(h, d):
            gone = self.launcher.elapsed(h)
            return (walls[1] if gone > walls[0] else self._expected(d, lo, hi, walls)) - gone

        if last or min(left(h, d) for h, d in inside) > walls[0]:
            spare(lo, free)

    @staticmethod
    def _expected(x: float, lo: float, hi: float, walls: tuple) -> float:
        """The expected wall of a run at x: thick_wall P(D* > x) + thin_wall P(D* < x), D* uniform
        in the bracket (``walls``: (thick_wall, thin_wall), see _walls)."""
        thick, thin = walls
        above = min(1.0, max(0.0, (hi - x) / (hi - lo)))
        return thick * above + thin * (1.0 - above)

    def _soon(self, running: list, lo: Optional[float], hi: Optional[float], D: float) -> bool:
        """Whether a run going is expected to end within WAIT x the expected wall of a run at D:
        then its result is waited for, and the next distance chosen knowing it (with both sides
        alike, the runs of a round end together, and this is the synchronous multi-section)."""
        if lo is None or hi is None:
            return False
        inside = [(h, d) for h, d in running if lo < d < hi]
        if not inside:  # (a run outside the bracket no longer moves it)
            return False
        walls = self._walls()
        left = min(self._expected(d, lo, hi, walls) - self.launcher.elapsed(h) for h, d in inside)
        return left < WAIT * self._expected(D, lo, hi, walls)

    def _walls(self) -> tuple:
        """The median wall of this search's thick and of its thin runs (each the other's where
        one has none, 1 where neither has), past its first K runs where there are others: those
        bear the workers' start (a LAMMPS instance, the approach path: 2 s against 1 s at N = 62)."""
        med = {}
        runs = list(self.runs.values())
        for o in ("thick", "thin"):
            w = [r["wall_s"] for r in runs if r.get("outcome") == o and r.get("wall_s")]
            later = [r["wall_s"] for r in runs[self.K:] if r.get("outcome") == o and r.get("wall_s")]
            w = later or w
            med[o] = float(np.median(w)) if w else None
        thick, thin = med["thick"], med["thin"]
        return (thick or thin or 1.0), (thin or thick or 1.0)

    def _next(self, lo: Optional[float], hi: Optional[float], running: List[float], free: int) -> Optional[float]:
        """The next distance to start, None if no gap wider than tol is left (or, without a
        bracket, none that a run going would close).  With no run going inside the bracket and
        every worker free: the first of K + 1 equal sections (as a round of the synchronous
        multi-section).  Else the mid-point x of the gap (between the bracket's ends and the
        distances running) of the largest |gap|^2 (the probability that it holds D*, |gap| /
        (hi - lo), times the half of it a run at x removes) per expected wall of that run,
        thick_wall P(D* > x) + thin_wall P(D* < x).  With one end only,
        the nearest run going beyond it stands for the other (that run will most likely close
        the bracket there); with no such run, None (the bracketing steps out, once the runs end)."""
        if lo is None or hi is None:
            if lo is not None:
                beyond = [D for D in running if D > lo]
                hi = min(beyond) if beyond else None
            elif hi is not None:
                beyond = [D for D in running if D < hi]
                lo = max(beyond) if beyond else None
            if lo is None or hi is None or hi - lo <= self.tol:
                return None
            return 0.5 * (lo + hi)
        inside = [D for D in running if lo < D < hi]
        if not inside and free == self.K:
            return lo + (hi - lo) / (self.K + 1)
        ends = [lo] + inside + [hi]
        walls = self._walls()
        best, score = None, -math.inf
        for a, b in zip(ends, ends[1:]):
            if b - a <= self.tol:
                continue
            x = 0.5 * (a + b)
            s = (b - a) ** 2 / self._expected(x, lo, hi, walls)
            if s > score:
                best, score = x, s
        return best
