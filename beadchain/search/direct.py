"""D* solved directly, as the bifurcation point the loading path passes through (``dstar --method direct``).

The two runs of a D* search's final bracket follow one path of stable equilibria up to a dip of
the smallest eigenvalue of the Hessian; past it, one path leads to the thick beam's snap and the
other to the thin beam's.  The dip is an imperfect bifurcation whose imperfection is D - D_c: at
N = 2 (0.02, 0.04) its depth is A |D - D_c|^(2/3) within 4% in seven runs on both sides
(benchmarks/direct/dip_depth.md).  At D_c the path passes through the bifurcation point itself:
an equilibrium f(q; eps, D) = 0 whose Hessian K has a null mode phi with phi . df/deps = 0 (where
the one-parameter family at fixed D has a branch point, not a fold).  That point is solved for
z = (q, phi, eps, D), 2n + 2 unknowns, by Gauss-Newton steps on

    f(q; eps, D) = 0,   K(q) phi = 0,   phi . phi = 1,   phi . df/deps (q; eps, D) = 0,

every term from LAMMPS's forces (K phi and df/deps by central differences), with the free
coordinates taken relative to each beam's clamp line, so that D moves the beams apart rigidly.  The
Jacobian is built from its blocks: LAMMPS's Hessian K, its derivative along phi (two Hessians), and
the strain's and D's columns by central differences of the residual; three Hessians and twenty
force calls a step, where the columns of all 2n + 2 unknowns by differences took 10 (2n + 2) force
calls (the same D_c to 1e-12 at N = 2 to 128; the whole solve, its runs included, in 0.29-0.61 x
the time at N = 16 to 128, and about the same at N = 2 and 4, benchmarks/direct/jacobian_cost.md).  An
equilibrium is accepted at the Newton tolerance or, as in the continuation, within FLOOR x the
round-off of LAMMPS's forces.  The starts are the dips of the smallest eigenvalue, deepest
first, between the last event the two bracket runs share and the first where they part.  The step
is a least-squares one: at the solution the Jacobian is singular along the strain (the bifurcation
point is degenerate there), while D is determined.

A solution is a number only once the case confirms it: two runs of the continuation at the final
settings at D_c - delta and D_c + delta must give 'thick' and 'thin'; else the next start is tried.
At 37 of the 41 regime pairs one is confirmed, each within the bisection's err of its D*
(benchmarks/direct/regimes_direct.md).  At near-equal pairs (T/t 1.2-1.4 at N = 4) it reaches a
point with 'thin' on both sides: there the two runs mostly part inside a snap they share, whose
dynamics decides the outcome (``parting``).  The result says so and the bisection's D* stands.
"""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import List, Optional

import numpy as np
import scipy.linalg

from ..errors import BeadchainError, ParameterError
from ..model.scene import Protocol

ITERATIONS = 16  # Gauss-Newton steps at most
DELTA = 0.01  # the confirmation runs sit this x the bracket's width either side of D_c (by default)
CANDIDATES = 4  # dips tried, deepest first
# two bracket runs share an event of one kind at strains this close (relative), in either of two
# readings: across a bracket of 1e-4 the events the runs share moved by up to 6e-4 of their strain at
# N = 4 (0.02, 0.04) and more than 1e-3 at N = 2 (0.03, 0.04), while the snaps where they part lie
# 4e-3 apart at N = 62 (0.01, 0.1); the dips of both windows are tried
SHARED = (1e-2, 1e-3)


@dataclass
class DirectResult:
    """The direct solve beside a bisection: ``dstar`` is D_c where ``confirmed``, else None."""

    # 'confirmed', 'not-confirmed' (a solution the runs at D_c -+ delta contradict), 'no-solution', or
    # 'failed' (a run raised: note says why; the bisection's result is untouched)
    status: str
    dstar: Optional[float]
    delta: float
    eps: Optional[float] = None  # the strain of the bifurcation point
    below: Optional[str] = None  # the outcomes at D_c - delta and D_c + delta
    above: Optional[str] = None
    bisection_dstar: float = math.nan
    bisection_err: float = math.nan
    difference: Optional[float] = None  # dstar - bisection_dstar
    attempts: List[dict] = field(default_factory=list)  # per start: its dip, the solution, why it was left
    # where the bracket's two runs part (see _parting): the events they share, the last of them, and
    # how far apart (in units of t) their first stable states after it lie
    parting: Optional[dict] = None
    wall_s: float = 0.0
    note: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


class _Recorded:
    """One continuation run of a scene with its accepted stable states (strain, q, smallest eigenvalue)."""

    def __init__(self, scene, keep: bool = True):
        from ..engine.continuation import ContinuationRun
        from ..engine.numerics import resolve

        self.scene = scene
        self.num = resolve(scene)
        self.states: list = []
        self._tmp = tempfile.TemporaryDirectory(prefix="beadchain-direct-")
        self.run = ContinuationRun(scene, Path(self._tmp.name), self.num)
        if keep:
            self.run.on_state = lambda eps, q, K: self.states.append((float(eps), q.copy(), K))
        try:
            self.outcome, _ = self.run.run()
        except BaseException:  # (the caller never holds this object: its LAMMPS instance goes now)
            self.close()
            raise
        self.events = [(e.kind, float(e.eps)) for e in self.run.events]

    def lowest(self) -> list:
        """(eps, q, smallest eigenvalue) of every stable state kept."""
        return [(eps, q, float(K.lowest())) for eps, q, K in self.states]

    def close(self):
        self.run.close()
        self._tmp.cleanup()


def _shared(a: list, b: list, shared_tol: float) -> int:
    """How many events, from the first, two runs share: the same kind within ``shared_tol`` in
    strain (relative)."""
    shared = 0
    while shared < min(len(a), len(b)) and a[shared][0] == b[shared][0] \
            and abs(a[shared][1] - b[shared][1]) <= shared_tol * abs(b[shared][1]):
        shared += 1
    return shared


def _window(a: list, b: list, shared_tol: float) -> tuple:
    """The strains between the last event two runs share (the same kind within ``shared_tol`` in
    strain, relative) and the later of the first events where they part."""
    shared = _shared(a, b, shared_tol)
    start = a[shared - 1][1] if shared else 0.0
    ends = [r[shared][1] for r in (a, b) if len(r) > shared]
    return start, max(ends) if ends else math.inf


def _parting(a: "_Recorded", b: "_Recorded", shift: np.ndarray, t: float) -> dict:
    """Where the two bracket runs part: the events they share (of one kind, within SHARED[0] in
    strain), the last of them, and the largest difference of their first stable states after it,
    in coordinates relative to the clamp lines and units of t (None where a run has none).  Where
    the runs part along the static path, the states after their last shared event (a step-off that
    continued) differ by 0.0004-0.006 t at N = 2 and 4, 0.004-0.22 t at N = 62; where they share a
    snap whose dynamics sends them to different states, by 0.90-1.12 t (the near-equal N = 4 pairs;
    benchmarks/direct/regimes_direct.md and paper/regimes_direct.md)."""
    shared = _shared(a.events, b.events, SHARED[0])
    out = dict(shared=shared, last=a.events[shared - 1][0] if shared else None,
               eps_lo=a.events[shared - 1][1] if shared else None, eps_hi=b.events[shared - 1][1] if shared else None,
               separation=None)
    if shared:
        after = []
        for run, D, e in ((a, a.scene.D, out["eps_lo"]), (b, b.scene.D, out["eps_hi"])):
            after.append(next((q - D * shift for eps, q, _ in run.states if eps > e), None))
        if after[0] is not None and after[1] is not None:
            out["separation"] = float(np.max(np.abs(after[0] - after[1])) / t)
    return out


def _dips(states: list, lo: float, hi: float, D: float) -> list:
    """Interior local minima of the smallest eigenvalue in (lo, hi) of a run at D: (lam, eps, q, D)."""
    out = []
    for i in range(1, len(states) - 1):
        eps, q, lam = states[i]
        if lo < eps < hi and 0.0 < lam < states[i - 1][2] and lam <= states[i + 1][2]:
            out.append((lam, eps, q, D))
    return out


class BranchPoint:
    """The extended system of a bifurcation point on LAMMPS's forces, for one pair."""

    def __init__(self, run):
        self.run = run
        self.ff = run.ff
        self.scene = run.scene
        self.n = self.ff.n
        t = self.scene.t
        half = self.n // 2
        self.shift = np.zeros(self.n)  # d q / d D at fixed relative coordinates: each beam with its clamps
        self.shift[0:half:2] = -0.5
        self.shift[half::2] = 0.5
        self.ftol = run.s.ftol
        self.ftol_max = float(np.max(self.ftol))
        self.check_strain = run.num.check_strain
        self.hK = 1e-4 * t  # K phi by central differences of the forces along phi
        self.he = 1e-6  # df/deps by central differences in the strain
        self.steps = {2 * self.n: 1e-6, 2 * self.n + 1: 1e-6 * t}  # the strain's and D's difference steps
        self.hessians = 0
        self.floored = False  # the last solve accepted forces at their round-off

    def _at(self, eps: float, D: float):
        """The clamp lines at D and strain eps (the copies of the Hessian follow the force field's D)."""
        self.ff.set_distance(D)
        self.ff.set_strain(eps)

    def _forces(self, qr: np.ndarray, eps: float, D: float) -> np.ndarray:
        self._at(eps, D)
        return self.ff.forces(qr + D * self.shift)

    def _parts(self, z: np.ndarray) -> tuple:
        """The forces f, K phi (central differences along phi) and df/deps at z's state."""
        n = self.n
        qr, phi, eps, D = z[:n], z[n:2 * n], z[2 * n], z[2 * n + 1]
        f = self._forces(qr, eps, D)
        kphi = -(self._forces(qr + self.hK * phi, eps, D) - self._forces(qr - self.hK * phi, eps, D)) / (2.0 * self.hK)
        fe = (self._forces(qr, eps + self.he, D) - self._forces(qr, eps - self.he, D)) / (2.0 * self.he)
        return f, kphi, fe

    def _scaled(self, z: np.ndarray, f: np.ndarray, kphi: np.ndarray, fe: np.ndarray) -> np.ndarray:
        n, t = self.n, self.scene.t
        phi = z[n:2 * n]
        return np.concatenate([f / self.ftol, kphi * t / self.ftol, [1e6 * (phi @ phi - 1.0)],
                               [phi @ fe * self.check_strain / self.ftol_max]])

    def residual(self, z: np.ndarray) -> np.ndarray:
        """The four equations, each in units of its tolerance: forces / force_tol, K phi in force_tol
        per t, the norm to 1e-6, phi . df/deps in force_tol per check_strain."""
        return self._scaled(z, *self._parts(z))

    def start(self, eps: float, q: np.ndarray, D: float) -> np.ndarray:
        """z at a state q (absolute coordinates) of a run at D, phi its softest mode."""
        self._at(eps, D)
        _, phi = self.run.solver.stiffness(q).softest()
        return np.concatenate([q - D * self.shift, phi, [eps, D]])

    def _hessian(self, qr: np.ndarray, eps: float, D: float) -> np.ndarray:
        self._at(eps, D)
        self.hessians += 1
        return self.ff.hessian(qr + D * self.shift, self.run.s.h)

    def jacobian(self, z: np.ndarray, fe: np.ndarray) -> np.ndarray:
        """The residual's Jacobian from its blocks: d f / dq = -K and d(K phi) / dphi = K (LAMMPS's
        Hessian at q), d(K phi) / dq = the Hessian's derivative along phi (central differences of
        two Hessians, step hK), the row of phi . df/deps in q from d(K phi) / deps (K is symmetric),
        and the columns of eps and D by central differences of the whole residual.  Three Hessians
        and twenty force calls, against 10 (2n + 2) force calls for every column by differences."""
        n, t = self.n, self.scene.t
        qr, phi, eps, D = z[:n], z[n:2 * n], z[2 * n], z[2 * n + 1]
        m = 2 * n + 2
        J = np.zeros((m, m))
        for k in self.steps:  # the strain and D
            dz = np.zeros_like(z)
            dz[k] = self.steps[k]
            J[:, k] = (self.residual(z + dz) - self.residual(z - dz)) / (2.0 * self.steps[k])
        K = self._hessian(qr, eps, D)
        dK = (self._hessian(qr + self.hK * phi, eps, D) - self._hessian(qr - self.hK * phi, eps, D)) / (2.0 * self.hK)
        sf, sk, sl = 1.0 / self.ftol, t / self.ftol, self.check_strain / self.ftol_max
        J[:n, :n] = -K * sf[:, None]
        J[n:2 * n, :n] = dK * sk[:, None]
        J[n:2 * n, n:2 * n] = K * sk[:, None]
        J[2 * n, n:2 * n] = 2e6 * phi
        dkphi_deps = J[n:2 * n, 2 * n] / sk  # d(K phi) / deps, unscaled
        J[2 * n + 1, :n] = -dkphi_deps * sl  # phi . d(df/deps)/dq = -phi . dK/deps
        J[2 * n + 1, n:2 * n] = fe * sl
        return J

    def at_rest(self, z: np.ndarray, f: np.ndarray) -> bool:
        """Every force below the Newton tolerance, or (above it, as at N >= 256, where LAMMPS's
        forces reach their round-off first) within FLOOR x its round-off: the continuation's own
        test (:meth:`Solver._at_round_off`)."""
        if np.all(np.abs(f) < self.ftol):
            return True
        n = self.n
        qr, eps, D = z[:n], z[2 * n], z[2 * n + 1]
        self._at(eps, D)
        if self.run.solver._at_round_off(qr + D * self.shift, f):
            self.floored = True
            return True
        return False

    def solve(self, z: np.ndarray) -> tuple:
        """Gauss-Newton from z: (z, converged, iterations, the last residual's largest term)."""
        from ..engine.forcefield import OutsideBox

        n = self.n
        last_D = math.inf
        worst = math.inf
        self.floored = False
        for it in range(ITERATIONS):
            try:
                f, kphi, fe = self._parts(z)
                g = self._scaled(z, f, kphi, fe)
                worst = float(np.max(np.abs(g)))
                moved = abs(z[2 * n + 1] - last_D)
                # converged: in equilibrium, and D settled to 1e-10 of the pair's size
                if moved < 1e-10 * (self.scene.t + self.scene.T) and self.at_rest(z, f):
                    return z, True, it, worst
                J = self.jacobian(z, fe)
            except (OutsideBox, ParameterError):  # a bead outside the box, or D where the beams overlap
                return z, False, it, worst
            last_D = z[2 * n + 1]
            # (a complete orthogonal factorisation: the least-squares step of least norm, several
            # times faster than the SVD's at n in the thousands, and the same D)
            z = z + scipy.linalg.lstsq(J, -g, lapack_driver="gelsy")[0]
            if not np.all(np.isfinite(z)):
                return z, False, it + 1, worst
        return z, False, ITERATIONS, worst

    def smallest(self, z: np.ndarray) -> tuple:
        """The two smallest eigenvalues of LAMMPS's Hessian at z's state."""
        n = self.n
        qr, eps, D = z[:n], z[2 * n], z[2 * n + 1]
        self._at(eps, D)
        w, _ = self.run.solver.stiffness(qr + D * self.shift).eigenpairs(2)
        return float(w[0]), float(w[1])


def find_dstar_direct(pair, bisection, delta: Optional[float] = None, progress=None) -> DirectResult:
    """The direct solve beside a finished bisection (:func:`beadchain.search.dstar.find_dstar`, the
    quasi-static protocol): started from the dips of its final bracket's two runs, confirmed by
    runs at D_c -+ ``delta`` (default: DELTA x the bracket's width)."""
    from .dstar import DstarResult, Pair

    start_time = time.perf_counter()
    if not isinstance(pair, Pair):
        raise ParameterError("pair", pair, "must be a beadchain.Pair(t, T, N, Ec)")
    if not isinstance(bisection, DstarResult):
        raise ParameterError("bisection", type(bisection).__name__, "must be the DstarResult of find_dstar for this pair")
    if (bisection.t, bisection.T, bisection.N) != (pair.t, pair.T, pair.N):
        raise ParameterError("bisection", f"(t, T, N) = ({bisection.t}, {bisection.T}, {bisection.N})",
                             f"is another pair's search: give the one of ({pair.t}, {pair.T}, {pair.N})")
    p = Protocol(**bisection.protocol)
    if p.protocol != "quasistatic":
        raise ParameterError("protocol", p.protocol, "the direct solve follows the quasi-static continuation: "
                             "give the quasi-static protocol")
    lo, hi = bisection.lo, bisection.hi
    width = hi - lo
    delta = DELTA * width if delta is None else delta
    if not (isinstance(delta, (int, float)) and 0.0 < delta < width):
        raise ParameterError("delta", delta, f"must be in (0, the bracket's width {width:.3g})")
    say = progress or (lambda msg: None)
    result = DirectResult(status="no-solution", dstar=None, delta=delta, bisection_dstar=bisection.dstar,
                          bisection_err=bisection.err)
    runs = {}
    try:
        return _solve(pair, p, lo, hi, width, delta, say, result, runs, bisection)
    except BeadchainError as exc:  # a run that failed: said, and the bisection's D* stands
        result.status, result.dstar = "failed", None
        result.note = f"{type(exc).__name__}: {exc}"
        return result
    finally:
        for r in runs.values():
            r.close()
        result.wall_s = time.perf_counter() - start_time


def _solve(pair, p, lo, hi, width, delta, say, result, runs, bisection) -> DirectResult:
    """The bracket's runs again (kept in ``runs``), their dips, the solves and the confirmations."""
    for side, D in (("lo", lo), ("hi", hi)):
        runs[side] = _Recorded(pair.at(D, p))
    a, b = runs["lo"], runs["hi"]
    if (a.outcome, b.outcome) != ("thick", "thin"):
        result.note = f"the bracket's runs gave {a.outcome} and {b.outcome} again, not thick and thin"
        return result
    system = BranchPoint(a.run)
    result.parting = _parting(a, b, system.shift, pair.t)
    found, windows = {}, []
    low_a, low_b = a.lowest(), b.lowest()
    for tol_ in SHARED:
        e0, e1 = _window(a.events, b.events, tol_)
        windows.append(f"({e0:.6g}, {e1:.6g})")
        for dip in _dips(low_a, e0, e1, lo) + _dips(low_b, e0, e1, hi):
            found[(dip[3], dip[1])] = dip
    dips = sorted(found.values(), key=lambda d: d[0])[:CANDIDATES]
    if not dips:
        result.note = f"no dip of the smallest eigenvalue in eps {' or '.join(windows)}, where the runs part" \
            + _parting_note(result.parting)
        return result
    for lam, eps, q, D0 in dips:
        attempt = dict(start_D=D0, start_eps=eps, start_lam=lam)
        say(f"direct: from the dip at eps = {eps:.6g} (lambda = {lam:.2e}) of D = {D0:.7g}")
        hessians = system.hessians
        z, ok, its, worst = system.solve(system.start(eps, q, D0))
        n = system.n
        Dc, ec = float(z[2 * n + 1]), float(z[2 * n])
        attempt.update(converged=ok, iterations=its, D=Dc, eps=ec, residual=worst, floored=system.floored,
                       hessians=system.hessians - hessians)
        result.attempts.append(attempt)
        if not ok:
            attempt["left"] = "Gauss-Newton did not converge"
            continue
        attempt["lam"], attempt["lam2"] = system.smallest(z)
        if not lo - width <= Dc <= hi + width:
            attempt["left"] = f"D = {Dc:.7g} lies outside the bracket widened by its width"
            continue
        below = _Recorded(pair.at(Dc - delta, p), keep=False)
        below.close()
        above = _Recorded(pair.at(Dc + delta, p), keep=False)
        above.close()
        attempt.update(below=below.outcome, above=above.outcome)
        say(f"direct: D = {Dc:.9g}; {below.outcome} at D - {delta:.2g}, {above.outcome} at D + {delta:.2g}")
        if (below.outcome, above.outcome) == ("thick", "thin"):
            result.status, result.dstar, result.eps = "confirmed", Dc, ec
            result.below, result.above = below.outcome, above.outcome
            result.difference = Dc - bisection.dstar
            result.note = (f"the outcome switches between D_c - {delta:.2g} and D_c + {delta:.2g} at the final settings "
                           "(the bisection's checks of those settings are not repeated here)")
            return result
        attempt["left"] = f"{below.outcome} at D - delta and {above.outcome} at D + delta, not thick and thin"
        result.status = "not-confirmed"
    result.note = "; ".join(a_.get("left", "") for a_ in result.attempts) + _parting_note(result.parting)
    return result


def _parting_note(parting: dict) -> str:
    """Where the runs part in a snap, said (the switch then lies in the snap's dynamics)."""
    if parting["last"] != "snap" or parting["separation"] is None:
        return ""
    return (f"; the bracket's runs share {parting['shared']} events, the last a snap at eps = {parting['eps_lo']:.6g}, "
            f"and their first stable states after it lie {parting['separation']:.2g} t apart: they part in the snap's "
            "dynamics, where no bifurcation point of the static path decides the outcome")
