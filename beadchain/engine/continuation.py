"""The quasi-static protocol: MODEL.md's rate -> 0 limit computed directly, by continuation.

The strain is stepped and, at every step, the equilibrium is found by Newton's method on the
forces of a LAMMPS instance (:class:`beadchain.engine.forcefield.LammpsForceField`), with a
predictor quadratic in the strain through the last three states, and adaptive steps.  A step is accepted only on a *stable* equilibrium: the Hessian of the
free coordinates (finite differences of LAMMPS forces) factorises as positive definite.  There is no
push, no imperfection and no rate:

- **Before contact** each beam follows its own path, which does not depend on D, so it is computed
  once per pair (:class:`ApproachPath`): straight up to its buckling strain (located as the strain at
  which the straight chain's smallest Hessian eigenvalue crosses zero), then buckled, the thin beam to
  +x and the thick one to -x, toward each other: the push -> 0 limit, chosen directly.  A run at D
  starts from the path's last state before beams D apart would overlap (where that overlap comes
  as the thick beam buckles, the run crosses the buckling itself, stepping off toward the thin beam).
- **After contact** the pair is followed as one system.  Where a step cannot be accepted (the
  equilibrium ahead is unstable, or Newton finds none near: a fold), the step is halved until it is
  shorter than ``check_strain`` (or aimed at the interpolated zero of the smallest eigenvalue):
  the strain of the event is located to that tolerance.  There the state steps off along the
  softest eigenvector of the last stable state and, by as much, along the softest one of the other
  mirror parity (``kick`` x t each, a little further on in strain): the vanishing generic
  imperfection, which breaks the mirror symmetry of whatever follows.  If a stable equilibrium lies
  nearby (a saddle-free Newton iteration reaches one within a small radius: a supercritical
  branch, or a step that Newton could not take) the continuation goes on from it; otherwise the beams
  snap, and LAMMPS's damped dynamics carries the snap at fixed strain (the damping of the dynamic
  protocol) until the outcome is decided, or the beams settle and the continuation goes on (a snap
  that comes to rest on a saddle steps off its unstable mode again).  A slow snap's start, growing
  from next to a barely unstable equilibrium at its linear rates, is crossed in closed form
  (:meth:`ContinuationRun.leap`, :mod:`beadchain.engine.linear`).

The outcome criterion, the series and the dump are those of every run (:mod:`beadchain.model.outcome`,
:mod:`beadchain.engine.runner`).  Numerical settings (all in :class:`beadchain.Protocol`):
``check_strain`` (the event tolerance; the largest step is ``MAX_STEP`` x that), ``force_tol``
(Newton), ``fd_step`` (the Hessian's finite-difference step, in units of t), ``kick`` and
``damping_ratio`` (the snap).  A D* search checks each on the case at hand
(:mod:`beadchain.search.convergence`).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
import tempfile
from typing import Callable, List, Optional

import numpy as np
import scipy.linalg

from ..errors import BudgetExceededError, ParameterError, SimulationError
from ..model import theory
from ..model.outcome import code as outcome_code, threshold as outcome_threshold
from ..model.scene import Scene
from . import band
from .forcefield import LammpsForceField, OutsideBox, forget_copies
from .inputs import write_frame
from .linear import LinearMotion
from .numerics import QS_MAX_STEP, Numerics, qs_check_strain
from .result import STATE_CODES

# the largest strain step, in units of check_strain, after contact (see numerics.QS_MAX_STEP) and before it
MAX_STEP = QS_MAX_STEP
MAX_STEP_APPROACH = 4000
FIRST_STEP = 16  # the first step after a start or an event, in units of check_strain
NEWTON_ITERATIONS = 8  # Newton iterations per strain step before the step is halved
FLOOR = 4.0  # an equilibrium at the forces' round-off: every force within this x its round-off
CHORD_RATE = 4.0  # the last accepted state's Hessian is reused while each iteration gains this factor
# a corrector that moves the state by more than this fraction of the predicted step (plus a
# floor of JUMP_FLOOR t) is taken for a jump to another branch, and the step is halved
JUMP = 1.0
JUMP_FLOOR = 0.01
# the state steps off this many event tolerances past the located event
STEP_OFF = 10
# a stable state found after the kick counts as "nearby" within this radius (units of t, the
# largest node displacement from the kicked state): further is a snap, left to the dynamics
NEARBY = 0.2
SADDLE_FREE_ITERATIONS = 40
# a saddle-free step cut to less than this fraction by the radius's surface: no stable state within it
SURFACE = 1e-3
DESCENT = 64.0  # an unstable saddle-free step is doubled along its direction at most to this x itself
# the snap's dynamics hands back to the continuation once the kinetic energy is below this
# fraction of the thin beam's compression energy and a stable equilibrium lies nearby
SETTLED = 1e-6
SADDLE_REST = 100.0  # a snap at rest on a saddle: forces below this x the Newton tolerance
# a run resumed from another's record of its events (ContinuationRun._resumed) takes the record's
# path where it reaches the record's state after an event within this x its own kick
MERGE = 0.1
SEED_MODES = 8  # the softest modes searched for one of the other parity (the step-off's seed)
MAX_BOOST = 1e3  # the largest step-off from a saddle a snap rests on, in units of kick
# the start of a snap next to an unstable equilibrium is crossed in closed form (LinearMotion)
# while the forces along the motion keep to their linear law within this x force_tol
LEAP = 1e4
LEAP_NEAR = 10.0  # that equilibrium lies within this x kick of the snap's start
SNAP_PERIODS = 2000  # the snap's dynamics may last this many periods of the thin beam's slowest mode
# a snap's slow stretch (ContinuationRun.glide): implicit (TR-BDF2) steps, each with a local error
# (embedded, ContinuationRun._trbdf2) below GLIDE_RTOL of its own displacement (x check_strain / its
# default: the step check's / 4 holds them to a quarter of that), while they are at least GLIDE_MIN
# of a period of the thin beam's slowest mode long (shorter, the motion is fast enough for the
# dynamics to take over).  Measured by benchmarks/continuation/glide_check.py: with 0.02, the value
# for step doubling's estimate, one run of 36 (N = 8, thin side) missed an event of the dynamics
# alone (the same outcome); with 0.005 all 36 meet them (repeats at one strain merged)
GLIDE_RTOL = 0.005
GLIDE_MIN = 0.003125
# ... and at least this many MD steps long: one TR-BDF2 step, its error embedded, is a third of the
# three steps of step doubling, which cost as much as 580 MD steps at N = 4 and 120 at N = 62
# (straight beams, (0.02, 0.03); more where the Hessian is renewed)
GLIDE_MIN_STEPS = 250
GLIDE_STEPS = 2000  # implicit steps per glide at most
FAR = 2.0  # the approach path's centre-line distance: the beams never meet
# the snap's start: Newton iterations on every mode but the softest RELAX_HELD (and any other
# unstable one), a fresh Hessian at each (Solver.relaxed)
RELAX_HELD = 2
RELAX_ITERATIONS = 3
ABSOLUTE_MODES = 4  # the softest eigenpairs a saddle-free step computes (more where all are negative)
# the quadrature of order 3 on the TR-BDF2 step's nodes 0, a, 1 (a = 2 - sqrt(2)): weights
# b1 + b2 + b3 = 1, b2 a + b3 = 1/2, b2 a^2 + b3 = 1/3 (the glide's embedded error estimate)
TRBDF2_A = 2.0 - math.sqrt(2.0)  # the fraction of a TR-BDF2 step its trapezoidal stage takes
_B2 = 1.0 / (6.0 * TRBDF2_A * (1.0 - TRBDF2_A))
_B3 = 0.5 - 1.0 / (6.0 * (1.0 - TRBDF2_A))
TRBDF2_QUADRATURE = (1.0 - _B2 - _B3, _B2, _B3)
FILTERS = 2  # the embedded error estimate's passes through (I - d J)^-1 (see ContinuationRun._trbdf2)
RITZ_VECTORS = 4  # the subspace that tracks the smallest eigenvalue along a branch
RITZ_SWEEPS = 2


@dataclass
class Settings:
    """The continuation's numbers, resolved for a scene."""

    eps_tol: float  # events located to this strain
    ftol: np.ndarray  # Newton: every force component below this (per coordinate: its beam's scale)
    h: float  # the Hessian's finite-difference step
    kick: float  # step-off amplitude (largest node displacement), signed
    gamma: float  # damping rate of the snap's dynamics
    dt: float
    eps_max: float
    glide_rtol: float  # a glide step's local error, relative to its displacement

    @classmethod
    def of(cls, scene: Scene, num: Numerics) -> "Settings":
        p = scene.protocol
        # each beam's forces against its own scale: the force per node that bends it by its thickness
        n = 2 * (scene.N - 1)
        ftol = p.force_tol * np.concatenate([np.full(n, theory.push_per_node(scene.t, scene.N, scene.t)),
                                             np.full(n, theory.push_per_node(scene.T, scene.N, scene.T))])
        # the glide's tolerance follows the event tolerance: the strain-step check (check_strain / 4)
        # checks the glide's steps too
        default = qs_check_strain(scene.t, scene.T, scene.N)
        return cls(eps_tol=num.check_strain, ftol=ftol,
                   h=p.fd_step * scene.t, kick=p.kick * scene.t, gamma=num.gamma, dt=num.dt, eps_max=num.eps_max,
                   glide_rtol=GLIDE_RTOL * min(1.0, num.check_strain / default))

    def key(self, scene: Scene) -> tuple:
        """What the approach path depends on (not D, not the snap's settings)."""
        return (scene.t, scene.T, scene.N, scene.Ec, self.eps_tol, scene.protocol.force_tol, self.h, self.eps_max)


class Stiffness:
    """A Hessian and its factorisation: Cholesky where it is positive definite (a stable state), LU
    otherwise (computed when first needed); ``solve`` serves Newton's steps, ``stable`` the
    acceptance of a state.  A pair's Hessian of more than a few dozen coordinates is factorised
    as the band matrix it is (:mod:`beadchain.engine.band`), others as dense matrices."""

    def __init__(self, H: np.ndarray):
        self.H = H
        self.band = band.of(H)
        self.lu = None
        if self.band is not None:
            self.cho = self.band.cholesky()
            return
        try:
            self.cho = scipy.linalg.cho_factor(H, check_finite=False)
        except np.linalg.LinAlgError:
            self.cho = None

    @property
    def stable(self) -> bool:
        return self.cho is not None

    def solve(self, f: np.ndarray) -> np.ndarray:
        if self.band is not None:
            return self.band.solve(f)
        if self.cho is not None:
            return scipy.linalg.cho_solve(self.cho, f, check_finite=False)
        if self.lu is None:
            self.lu = scipy.linalg.lu_factor(self.H, check_finite=False)
        return scipy.linalg.lu_solve(self.lu, f, check_finite=False)

    def lowest(self) -> float:
        """The smallest eigenvalue."""
        return self.band.lowest() if self.band is not None else lowest(self.H)

    def eigenpairs(self, k: int):
        """The k smallest eigenvalues (ascending) and their eigenvectors (columns)."""
        if self.band is not None and self.H.shape[0] >= band.EIGEN_MIN_SIZE:
            return self.band.eigenpairs(k)
        return scipy.linalg.eigh(self.H, subset_by_index=[0, k - 1], check_finite=False)

    def softest(self):
        """The smallest eigenvalue and its eigenvector, signed so that its largest entry is positive."""
        w, V = self.eigenpairs(1)
        return float(w[0]), signed(V[:, 0])


def signed(v: np.ndarray) -> np.ndarray:
    """v, or each column of v, signed so that its largest entry is positive."""
    if v.ndim == 1:
        return -v if v[np.argmax(np.abs(v))] < 0 else v
    return v * np.where(v[np.argmax(np.abs(v), axis=0), np.arange(v.shape[1])] < 0, -1.0, 1.0)


def lowest(H: np.ndarray) -> float:
    return float(scipy.linalg.eigvalsh(H, subset_by_index=[0, 0], check_finite=False)[0])


def softest(H: np.ndarray):
    """The smallest eigenvalue of H and its eigenvector, signed so that its largest entry is positive."""
    w, v = scipy.linalg.eigh(H, subset_by_index=[0, 0], check_finite=False)
    return float(w[0]), signed(v[:, 0])


class Solver:
    """Newton's method and stability on one force field."""

    def __init__(self, ff: LammpsForceField, s: Settings):
        self.ff, self.s = ff, s
        self.hessians = 0
        self.newton = 0
        self.floored = 0  # equilibria (and glide stages) accepted at the forces' round-off, above the Newton tolerance

    def stiffness(self, q) -> Stiffness:
        self.hessians += 1
        return Stiffness(self.ff.hessian(q, self.s.h))

    def equilibrium(self, q0: np.ndarray, eps: float, K0: Optional[Stiffness] = None, limit: Optional[float] = None):
        """Newton from q0 at strain eps: (q, its Stiffness) on convergence, None otherwise.  The
        iterations reuse K0 (the chord method) while each gains CHORD_RATE, later ones a fresh Hessian;
        ``limit`` bounds the corrector's displacement from q0."""
        self.ff.set_strain(eps)
        q = q0.copy()
        K = K0
        last = math.inf
        for it in range(NEWTON_ITERATIONS):
            try:
                f = self.ff.forces(q)
            except OutsideBox:
                return None
            if not np.all(np.isfinite(f)):
                return None
            res = np.max(np.abs(f) / self.s.ftol)
            if K is not K0 and res > last:  # a Newton step with a fresh Hessian made it worse: no root
                return self._floored(q)     # near, unless the forces are at their round-off already
            # the chord iterations go on while each divides the residual by CHORD_RATE at least (a
            # force call each, against the 20 or more of a fresh Hessian)
            slow = res > last / CHORD_RATE
            last = res
            if res < 1.0:
                try:
                    return q, self.stiffness(q)
                except OutsideBox:
                    return None
            if K is None or (K is K0 and it >= 1 and slow):
                try:
                    K = self.stiffness(q)
                except OutsideBox:
                    return None
            dq = K.solve(f)
            self.newton += 1
            if not np.all(np.isfinite(dq)) or (limit is not None and np.max(np.abs(dq)) > 2.0 * limit):
                return None
            q = q + dq
            if limit is not None and np.max(np.abs(q - q0)) > limit:
                return None
        return self._floored(q)

    def relaxed(self, q: np.ndarray, eps: float) -> np.ndarray:
        """q with its fast modes in equilibrium: the start of a snap.

        A snap steps off a little further on in strain than its last stable state, from that
        state's prediction there plus the step-off: off equilibrium in every mode, the stiff ones
        (stretching, contact) included.  From rest there, the dynamics rings those modes, which
        its damping (set for the slowest mode) takes periods of the slowest mode to calm, and
        which keep the glide's implicit steps from crossing the slow start.  In the rate -> 0
        limit the beams leave along the slow modes only, every other mode in equilibrium: this
        is that start.  Newton iterations, a fresh Hessian at each, projected off its RELAX_HELD
        softest eigenvectors (the step-off's two modes) and any other unstable one among the
        SEED_MODES softest, so that the state keeps its step-off along them.  Each iteration must
        lower the largest projected force and move the state by less than NEARBY t; q itself
        where the first does not."""
        ff = self.ff
        ff.set_strain(eps)
        k = min(SEED_MODES, len(q))
        try:
            f = ff.forces(q)
            for _ in range(RELAX_ITERATIONS):
                K = self.stiffness(q)
                w, U = K.eigenpairs(k)
                held = [j for j in range(k) if j < RELAX_HELD or w[j] <= 0.0]
                if len(held) == k:
                    return q
                Q = U[:, held]
                r = without(f, Q)
                res = np.max(np.abs(r) / self.s.ftol)
                if res < 1.0:
                    return q
                d = without(K.solve(r), Q)
                if not np.all(np.isfinite(d)) or np.max(np.abs(d)) > NEARBY * ff.scene.t:
                    return q
                qn = q + d
                fn = ff.forces(qn)
                if not np.max(np.abs(without(fn, Q)) / self.s.ftol) < res:
                    return q
                q, f = qn, fn
        except OutsideBox:
            pass
        return q

    def round_off(self, q: np.ndarray) -> np.ndarray:
        """Each beam's force round-off at q: the largest change of a force component when every
        coordinate moves by one or two units in the last place (forces cannot be resolved finer),
        per coordinate."""
        f = self.ff.forces(q)
        rng = np.random.default_rng(len(q))
        worst = np.zeros_like(f)
        for _ in range(2):
            nudged = q + rng.choice((-1.0, 1.0), size=q.shape) * np.spacing(np.abs(q) + 1.0)
            worst = np.maximum(worst, np.abs(self.ff.forces(nudged) - f))
        half = len(q) // 2
        return np.concatenate([np.full(half, worst[:half].max()), np.full(len(q) - half, worst[half:].max())])

    def _at_round_off(self, q: np.ndarray, f: np.ndarray) -> bool:
        """Forces above the Newton tolerance but within FLOOR x their round-off (counted)."""
        if np.max(np.abs(f) / self.s.ftol) > 1e4:  # far from it: not worth the three force calls
            return False
        if np.all(np.abs(f) < FLOOR * self.round_off(q)):
            self.floored += 1
            return True
        return False

    def _floored(self, q: np.ndarray):
        """Newton stalled at q: an equilibrium if every force is within FLOOR x its round-off (the
        Newton tolerance asked for is below what LAMMPS's forces resolve, as at N >= 128 with
        force_tol 1e-8; counted in ``floored``), else None."""
        try:
            f = self.ff.forces(q)
            tol = np.maximum(self.s.ftol, FLOOR * self.round_off(q))
            if np.all(np.isfinite(f)) and np.all(np.abs(f) < tol):
                self.floored += 1
                return q, self.stiffness(q)
        except OutsideBox:
            pass
        return None

    def saddle_free(self, q0: np.ndarray, eps: float, radius: float, away: Optional[np.ndarray] = None):
        """A stable equilibrium near q0 at strain eps by saddle-free Newton steps (absolute eigenvalues in
        place of the eigenvalues, so negative curvature is descended), each at most radius / 4 (then
        doubled along itself while the energy falls ever faster along it, :meth:`_descend`; on a
        stable state followed by chord steps, :meth:`_chord`), never further than ``radius`` from
        q0 (a step leaving the ball ends on its surface): (q, Stiffness) or None.

        Near a saddle the forces along its unstable mode can be below the force tolerance (a
        small step-off on a barely unstable state).  With ``away`` (the step-off), the iteration
        then doubles its excursion along the most negative eigenvector, on the side of ``away``,
        until it reaches a stable state: it never stops on a saddle."""
        self.ff.set_strain(eps)
        q = q0.copy()
        f = None  # the forces at q, where the last step already evaluated them
        for _ in range(SADDLE_FREE_ITERATIONS):
            try:
                if f is None:
                    f = self.ff.forces(q)
                H = self.ff.hessian(q, self.s.h)
            except OutsideBox:
                return None
            self.hessians += 1
            K = Stiffness(H)
            at_rest = bool(np.all(np.abs(f) < self.s.ftol)) or self._at_round_off(q, f)
            if at_rest and K.stable:
                return q, K
            if K.stable:  # positive definite: the saddle-free step is the Newton step
                got = self._chord(q, q0, f, K, radius)
                if got is None:
                    return None
                q, f = got
                continue
            w, V, dq = absolute_solve(H, f, K=K)
            if at_rest:
                if away is None:
                    return None
                v = V[:, 0]
                side = 1.0 if float(v @ away) >= 0 else -1.0
                dq = dq + side * v * (abs(float(v @ (q - q0))) + np.linalg.norm(away))
            dq = self._capped(q - q0, dq, radius)
            if dq is None:
                return None
            q, f = self._descend(q, dq, q0, radius)
        return None

    @staticmethod
    def _capped(d: np.ndarray, dq: np.ndarray, radius: float) -> Optional[np.ndarray]:
        """The step dq from d (the state's offset from the start) cut to at most radius / 4 and,
        where it would leave the ball of ``radius``, to its surface: a stable state just inside it
        is still found.  None for a step from the surface outward: none lies within it."""
        big = np.max(np.abs(dq))
        if big > 0.25 * radius:
            dq = dq * (0.25 * radius / big)
        frac = to_surface(d, dq, radius)
        return None if frac < SURFACE else frac * dq

    def _chord(self, q: np.ndarray, q0: np.ndarray, f: np.ndarray, K: Stiffness, radius: float):
        """Newton steps from q with K's factors (the chord method: a force call each, not a
        Hessian) while each divides the residual by CHORD_RATE and is at most half the step
        before (a contraction: the iteration stays where K holds): the last state and its forces
        (the caller then takes a fresh Hessian there), or None at the ball's surface."""
        last, step = np.max(np.abs(f) / self.s.ftol), math.inf
        while True:
            dq = self._capped(q - q0, K.solve(f), radius)
            if dq is None:
                return None
            size = np.max(np.abs(dq))
            if size > 0.5 * step:
                return q, f
            q = q + dq
            self.newton += 1
            try:
                f = self.ff.forces(q)
            except OutsideBox:
                return None
            res = np.max(np.abs(f) / self.s.ftol)
            if res < 1.0 or res > last / CHORD_RATE:
                return q, f
            last, step = res, size

    def _descend(self, q: np.ndarray, dq: np.ndarray, q0: np.ndarray, radius: float):
        """q + a dq, a = 1, 2, 4, ... doubled while the force along dq at the doubled step is
        larger still than at the step before (the energy falls ever faster along dq, a negative
        curvature all the way: a saddle-free step there stops far short of the valley ahead; the
        doubling stops before the curvature turns, never across a barrier), within the ball of
        ``radius``: a force call each instead of a saddle-free iteration's Hessian and eigenpairs.
        Returns that state and its forces (None where they could not be evaluated)."""
        a, f = 1.0, None
        try:
            f = self.ff.forces(q + dq)
            pull = float(dq @ f)
            while a < DESCENT and pull > 0.0:
                nxt = 2.0 * a * dq
                if to_surface(q - q0, nxt, radius) < 1.0:
                    break
                fn = self.ff.forces(q + nxt)
                more = float(dq @ fn)
                if not more > pull:
                    break
                a, pull, f = 2.0 * a, more, fn
        except OutsideBox:
            pass
        return q + a * dq, f


def to_surface(d: np.ndarray, dq: np.ndarray, radius: float) -> float:
    """The largest fraction (at most 1) of the step dq from d that stays within ``radius`` of
    the origin in every component."""
    end = d + dq
    out = np.abs(end) > radius
    if not np.any(out):
        return 1.0
    # each component leaving the ball reaches its face sign(dq) x radius at (that - d) / dq
    dd, sq = d[out], dq[out]
    return float(max(0.0, np.min((np.sign(sq) * radius - dd) / sq)))


def without(x: np.ndarray, V: np.ndarray) -> np.ndarray:
    """x less its parts along the orthonormal columns of V."""
    return x - V @ (V.T @ x)


def absolute_solve(H: np.ndarray, f: np.ndarray, k: int = ABSOLUTE_MODES, K: Optional[Stiffness] = None):
    """|H|^-1 f, |H| the matrix of H's eigenvectors with the absolute values of its eigenvalues
    (the saddle-free Newton step), and the softest eigenpairs (w, V) found on the way.

    H has few negative eigenvalues: the k softest eigenpairs, where the k-th is positive, hold them
    all, and |H| = H + sum over them of 2 |w| v v^T, factorised by Cholesky.  That is a third of the
    cost of every eigenpair; they are computed where the k softest are all negative, or |H| is
    numerically singular (an eigenvalue below 1e-12 of the largest, which is then floored there).
    With ``K``, H's :class:`Stiffness` in band form, the same step is H^-1 on the complement of the
    negative modes (a banded solve: H^-1 and |H|^-1 agree there) plus their own part."""
    n = H.shape[0]
    if n > 2 * k:
        banded = K is not None and K.band is not None
        w, V = K.eigenpairs(k) if K is not None else scipy.linalg.eigh(H, subset_by_index=[0, k - 1], check_finite=False)
        if w[-1] > 0 and np.min(np.abs(w)) > 1e-12 * np.max(np.abs(np.diag(H))):
            neg = w < 0
            Vn = V[:, neg]
            if banded:  # (H^-1 off the negative modes)
                return w, V, without(K.solve(without(f, Vn)), Vn) + Vn @ ((Vn.T @ f) / np.abs(w[neg]))
            try:
                cho = scipy.linalg.cho_factor(H + (Vn * (-2.0 * w[neg])) @ Vn.T, check_finite=False)
            except np.linalg.LinAlgError:
                cho = None
            if cho is not None:
                return w, V, scipy.linalg.cho_solve(cho, f, check_finite=False)
    w, V = scipy.linalg.eigh(H, check_finite=False)
    aw = np.maximum(np.abs(w), 1e-12 * np.max(np.abs(w)))
    return w, V, V @ ((V.T @ f) / aw)


def ritz(K: Stiffness, V: Optional[np.ndarray], k: int = RITZ_VECTORS, sweeps: int = RITZ_SWEEPS):
    """The smallest Ritz value of a positive definite stiffness after ``sweeps`` of inverse subspace
    iteration (from V, the last state's subspace, or from a fixed start), and the new subspace.

    Two solves with the Cholesky factor already at hand per sweep: far cheaper than an eigenvalue
    routine.  A Ritz value is never below the smallest eigenvalue; it converges fastest exactly where
    it matters, as that eigenvalue goes to zero."""
    n = K.H.shape[0]
    if n <= 2 * k:  # a small matrix: its eigenvalue directly
        return lowest(K.H), None
    if V is None or V.shape != (n, k):
        V = np.cos(np.outer(np.arange(n) + 0.5, np.arange(1, k + 1)) * (math.pi / n))
    for _ in range(sweeps):
        V, _ = np.linalg.qr(K.solve(V))
    w = np.linalg.eigvalsh(V.T @ K.H @ V)
    return float(w[0]), V


def zero_ahead(eps: List[float], lam: List[float]) -> Optional[float]:
    """Where the smallest eigenvalue, sampled at the last accepted states, is expected to reach zero
    (None: it is not falling).  Through three samples the strain is interpolated as a quadratic in the
    eigenvalue (exact at a fold, where lam^2 is linear in the strain, and at a bifurcation, where lam
    is); through two, lam^2 is taken linear (exact at a fold, early at a bifurcation: never late)."""
    if len(lam) < 2 or not lam[-1] < lam[-2] or lam[-1] <= 0:
        return None
    e1, e2, l1, l2 = eps[-2], eps[-1], lam[-2], lam[-1]
    two = e2 + l2 * l2 * (e2 - e1) / (l1 * l1 - l2 * l2)
    if len(lam) >= 3 and lam[-3] > l1:
        e0, l0 = eps[-3], lam[-3]
        three = (e0 * l1 * l2 / ((l0 - l1) * (l0 - l2)) + e1 * l0 * l2 / ((l1 - l0) * (l1 - l2))
                 + e2 * l0 * l1 / ((l2 - l0) * (l2 - l1)))
        if e2 < three:
            return float(three)
    return float(two)


@dataclass
class Branch:
    """Accepted states of one path: strains, free coordinates, Hessian of the last, and the
    smallest eigenvalue's estimates along them (:func:`ritz`)."""

    eps: List[float] = field(default_factory=list)
    q: List[np.ndarray] = field(default_factory=list)
    K: Optional[Stiffness] = None
    lam: Optional[float] = None  # the last state's smallest eigenvalue, once asked for
    crossing: Optional[float] = None  # where the smallest eigenvalue is expected to cross zero ahead
    ritz: List[float] = field(default_factory=list)  # Ritz estimates of lam at eps[-len(ritz):]
    V: Optional[np.ndarray] = None

    def add(self, eps, q, K):
        self.eps.append(float(eps))
        self.q.append(q)
        self.K = K
        self.lam = None
        if len(self.eps) > 3:  # the predictors look back three states at most
            del self.eps[0], self.q[0]
        if K is not None and K.stable:
            est, self.V = ritz(K, self.V)
            self.ritz = (self.ritz + [est])[-3:]
        else:
            self.ritz = []

    def ahead(self) -> Optional[float]:
        """The strain where the smallest eigenvalue is expected to cross zero next (see zero_ahead)."""
        n = len(self.ritz)
        return zero_ahead(self.eps[-n:], self.ritz) if n >= 2 else None

    def smallest(self) -> float:
        if self.lam is None:
            self.lam = self.K.lowest()
        return self.lam

    def predict(self, eps: float) -> np.ndarray:
        """The state at ``eps`` extrapolated from the last three states, quadratic in the strain
        (the secant of the last two after a start, the last state alone at a start).  Against the
        secant, measured on runs at N = 2, 4 and 62 next to D*: the same events (within 0.8
        check_strain), 2-26% fewer Newton iterations, and at T/t = 10 a third to nearly half fewer
        strain steps (fewer steps shortened after a failed trial)."""
        e, q = self.eps, self.q
        if len(e) >= 3 and e[-3] < e[-2] < e[-1]:
            e0, e1, e2 = e[-3:]
            l0 = (eps - e1) * (eps - e2) / ((e0 - e1) * (e0 - e2))
            l1 = (eps - e0) * (eps - e2) / ((e1 - e0) * (e1 - e2))
            l2 = (eps - e0) * (eps - e1) / ((e2 - e0) * (e2 - e1))
            return l0 * q[-3] + l1 * q[-2] + l2 * q[-1]
        if len(e) < 2 or e[-1] == e[-2]:
            return q[-1].copy()
        a = (eps - e[-1]) / (e[-1] - e[-2])
        return q[-1] + a * (q[-1] - q[-2])

    def restart(self):
        """Forget the predictor's and the eigenvalue's history (after an event or a jump in state)."""
        del self.eps[:-1], self.q[:-1]
        self.ritz = self.ritz[-1:]
        self.crossing = None


def step_along(solver: Solver, branch: Branch, h: float, max_h: float, eps_tol: float,
               accept: Callable[[np.ndarray], bool] = lambda q: True):
    """One accepted step of at most h along ``branch``: (new h) on success, or None where the step was
    halved below eps_tol without a stable equilibrium ahead (an event at branch.eps[-1])."""
    eps_a = branch.eps[-1]
    if branch.crossing is not None and branch.crossing <= eps_a:
        branch.crossing = None
    # do not step past a known crossing, nor past where the smallest eigenvalue is expected to
    # cross zero: the event is then located in a few trials, not by halving from the largest step
    ahead = [c for c in (branch.crossing, branch.ahead()) if c is not None and c > eps_a]
    if ahead:
        h = min(h, max(eps_tol, min(ahead) - eps_a - 0.25 * eps_tol))
    first = True
    while h >= eps_tol:
        eps = eps_a + h
        pred = branch.predict(eps)
        move = np.max(np.abs(pred - branch.q[-1]))
        limit = JUMP * move + JUMP_FLOOR * solver.ff.scene.t
        found = solver.equilibrium(pred, eps, branch.K, limit=limit)
        if found is not None and found[1].stable and accept(found[0]):
            branch.add(eps, *found)
            if branch.crossing is not None and branch.crossing <= eps:
                branch.crossing = None
            # the step grows after a step taken at the first trial; after a shortened one, it is
            # kept (doubling it again would fail the same way)
            return min(max_h, 2.0 * h) if first else h
        if found is not None and not found[1].stable:
            # an unstable equilibrium ahead: the smallest eigenvalue crossed zero in between; its
            # linear interpolation says where, and the next trial aims just short of it
            lam_a, lam_b = branch.smallest(), found[1].lowest()
            if lam_a > 0 > lam_b:
                cross = eps_a + h * lam_a / (lam_a - lam_b)
                branch.crossing = cross
                aim = cross - eps_a - 0.25 * eps_tol
                h = min(0.9 * h, aim)
                first = False
                continue
        h *= 0.5
        first = False
    return None


class ApproachPath:
    """Both beams far apart, from eps = 0: the path before contact that every D shares.

    States are kept in coordinates relative to each beam's centre line, with ``dc``, the largest D
    at which beams in that state would overlap (increasing along the path: the beams bow toward
    each other).  Extended on demand, up to eps_max.
    """

    def __init__(self, scene: Scene, num: Numerics, s: Settings):
        from .approach import overlap_distance

        self._overlap = overlap_distance
        self.scene, self.num, self.s = scene, num, s
        # the input files are read once, as LAMMPS starts: the folder goes at once (a path is kept
        # per process for its lifetime, and a pool's worker ends without running finalizers)
        with tempfile.TemporaryDirectory(prefix="beadchain-path-") as tmp:
            self.ff = LammpsForceField(scene, Path(tmp), num, D=FAR)
        self.solver = Solver(self.ff, s)
        n = self.ff.n // 2
        self.thin_dofs = np.arange(n)
        self.thick_dofs = np.arange(n, self.ff.n)
        self.eb = {"thin": self._buckling(self.thin_dofs, scene.t), "thick": self._buckling(self.thick_dofs, scene.T)}
        self.eps: List[float] = []
        self.rel: List[np.ndarray] = []
        self.dc: List[float] = []
        self.branch = Branch()
        self.done = False
        self.wall = 0.0
        self._start()

    # ---- the straight chains' loss of stability
    def _lam(self, eps: float, dofs: np.ndarray) -> float:
        self.ff.set_strain(eps)
        H = self.ff.hessian(self.ff.q_straight(eps), self.s.h)[np.ix_(dofs, dofs)]
        chain = band.of(H, pair=False)  # (one chain: banded in its own order)
        return chain.lowest() if chain is not None else lowest(H)

    def _buckling(self, dofs: np.ndarray, tau: float) -> float:
        """The strain at which the straight chain's smallest eigenvalue crosses zero (to eps_tol / 100)."""
        import scipy.optimize

        guess = theory.buckling_strain(tau, self.scene.N)
        lo, hi = 0.9 * guess, 1.1 * guess
        while self._lam(lo, dofs) <= 0:
            lo *= 0.8
        while self._lam(hi, dofs) >= 0:
            hi *= 1.25
            if hi > 0.9:
                raise SimulationError(f"the straight chain of thickness {tau:g} never loses stability")
        return float(scipy.optimize.brentq(lambda e: self._lam(e, dofs), lo, hi, xtol=1e-3 * self.s.eps_tol,
                                           rtol=1e-14))

    def _mode(self, eps: float, dofs: np.ndarray) -> np.ndarray:
        """The straight chain's buckling mode at its buckling strain (x components only, in the
        full coordinate vector), scaled to a mean lateral deflection of 1."""
        self.ff.set_strain(eps)
        H = self.ff.hessian(self.ff.q_straight(eps), self.s.h)
        _, v = softest(H[np.ix_(dofs, dofs)])
        full = np.zeros(self.ff.n)
        full[dofs] = v
        full[1::2] = 0.0  # lateral only (the mode's axial part is second order)
        xs = full[dofs][0::2]
        return full / np.mean(xs)

    def _buckle(self, q: np.ndarray, beam: str, sign: float) -> np.ndarray:
        """Put a beam onto its buckled branch just past its buckling strain: its mode at the
        mean deflection sqrt(eps - eps_b) / pi of the freely buckled beam, to the side ``sign``."""
        eb = self.eb[beam]
        dofs = self.thin_dofs if beam == "thin" else self.thick_dofs
        eps = eb + FIRST_STEP * self.s.eps_tol
        out = q.copy()
        out[dofs] = self.ff.q_straight(eps)[dofs]
        out += sign * math.sqrt(eps - eb) / math.pi * self._mode(eb, dofs)
        found = self.solver.saddle_free(out, eps, radius=10.0 * max(self.scene.T, math.sqrt(eps - eb)))
        if found is None:
            raise SimulationError(f"the {beam} beam's buckled branch was not found past eps_b = {eb:.6g}")
        qn, H = found
        d = np.mean(qn[dofs][0::2] - self.ff.q_straight(eps)[dofs][0::2])
        if not sign * d > 0:
            raise SimulationError(f"the {beam} beam buckled to the wrong side past eps_b = {eb:.6g}")
        self.branch.add(eps, qn, H)
        self.branch.restart()
        return qn

    def _start(self):
        # straight up to the thin beam's buckling strain: exact, nothing to compute but the sample
        for eps in (0.0, self.eb["thin"]):
            self._keep(eps, self.ff.q_straight(eps))
        self._buckle(self.ff.q_straight(self.eb["thin"]), "thin", +1.0)
        self._keep(self.branch.eps[-1], self.branch.q[-1])
        self.buckled = {len(self.eps) - 1: "thin"}  # path index -> the beam that has just buckled there
        self.h = FIRST_STEP * self.s.eps_tol
        self.thick_buckled = False

    def _keep(self, eps: float, q: np.ndarray):
        self.ff.set_strain(eps)  # (nothing to do where the strain is already eps)
        rel = self.ff.positions(q)
        per = self.scene.N + 3
        rel[:per, 0] += 0.5 * FAR
        rel[per:, 0] -= 0.5 * FAR
        self.eps.append(float(eps))
        self.rel.append(rel)
        self.dc.append(self._overlap(rel, self.scene.N, self.scene.t, self.scene.T))

    def extend(self, D: float) -> None:
        """Extend the path until beams D apart would overlap, or to eps_max."""
        t0 = time.perf_counter()
        max_h = MAX_STEP_APPROACH * self.s.eps_tol
        while not self.done and self.dc[-1] < D:
            eps0 = self.branch.eps[-1]
            # the straight thick beam is followed up to FIRST_STEP event tolerances below its eps_b
            stop = self.eb["thick"] - FIRST_STEP * self.s.eps_tol
            if not self.thick_buckled and eps0 + self.h >= stop:
                # the thick beam leaves its straight state at its eps_b: from the thin beam's state
                # predicted there (the straight thick beam is singular at eps_b, no Newton solve)
                q = self.branch.predict(self.eb["thick"]) if eps0 < self.eb["thick"] else self.branch.q[-1]
                self._buckle(q, "thick", -1.0)
                self._keep(self.branch.eps[-1], self.branch.q[-1])
                self.buckled[len(self.eps) - 1] = "thick"
                self.thick_buckled = True
                self.h = FIRST_STEP * self.s.eps_tol
                continue
            h = min(self.h, self.s.eps_max - eps0) if eps0 < self.s.eps_max else 0.0
            if h <= 0:
                self.done = True
                break
            if not self.thick_buckled:
                h = min(h, stop - eps0)
            new = step_along(self.solver, self.branch, h, max_h, self.s.eps_tol)
            if new is None:
                raise SimulationError(f"the approach path of {self.scene} could not be followed past eps = {eps0:.6g}, "
                                      "before contact: no stable equilibrium within Newton's tolerance down to steps "
                                      "of check_strain (a lone buckled beam has one; raise --force-tol or --fd-step)")
            self.h = new
            self._keep(self.branch.eps[-1], self.branch.q[-1])
            if self.branch.eps[-1] >= self.s.eps_max:
                self.done = True
        self.wall += time.perf_counter() - t0

    def before(self, D: float) -> Optional[int]:
        """Index of the last state before beams D apart overlap (None: they never do up to eps_max)."""
        self.extend(D)
        dc = np.asarray(self.dc)
        hit = np.nonzero(dc >= D)[0]
        if len(hit) == 0:
            return None
        return int(hit[0]) - 1


_PATHS: dict = {}  # per process: the approach paths of the pairs run here, the newest last
KEEP_PATHS = 8


def forget_paths():
    """Drop the approach paths (and the force engine's copies) kept in this process (for timed
    searches from nothing)."""
    while _PATHS:
        _PATHS.popitem()[1].ff.close()
    forget_copies()


def approach_path(scene: Scene, num: Numerics, s: Settings) -> ApproachPath:
    """The approach path of the scene's pair (shared by every D, kept per process)."""
    k = s.key(scene)
    path = _PATHS.pop(k, None)
    if path is None:
        path = ApproachPath(scene.replace(D=FAR), num, s)
    _PATHS[k] = path
    while len(_PATHS) > KEEP_PATHS:
        _PATHS.pop(next(iter(_PATHS))).ff.close()
    return path


@dataclass
class Event:
    """A loss of stability on the way: where, how it was left, and the softest eigenvalue."""

    eps: float
    kind: str  # 'continued' (a stable state nearby) or 'snap' (dynamics)
    lam: float
    symmetric: bool  # the softest mode even under y -> -y


class ContinuationRun:
    """One quasi-static run of a scene: the approach path, contact, continuation, events, snaps."""

    def __init__(self, scene: Scene, folder: Path, num: Numerics, dump_path: Optional[Path] = None,
                 progress=None, wall_limit: Optional[float] = None, resume: Optional[dict] = None):
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)  # matrices of a few hundred rows: threads cost more than they give
        self.scene, self.num = scene, num
        self.thresholds = {k: getattr(num, k) for k in ("eb_thin", "eb_thick", "floor_thin", "floor_thick")}
        self._at = None  # (strain, its thresholds) of the outcome rule, last asked for
        self.s = Settings.of(scene, num)
        if resume is not None and dump_path is not None:
            raise ParameterError("dump", str(dump_path), "a run resumed from another run's record of its events has no trajectory before them")
        self.resume = resume
        # this run's record of its events (see _record): what a run that differs only in the
        # step-off or the snap's damping starts from (None where it had no event, or with a dump)
        self.checkpoint: Optional[dict] = None
        self.marks: List[dict] = []  # one per event: the state before the step-off, and after it
        self.merged: List[float] = []  # a resumed run: the events after which it took the record's path
        self.mirrored_at: List[float] = []  # ... of those, where it took the path's mirror image
        self._path: Optional[ApproachPath] = None
        self.ff = LammpsForceField(scene, Path(folder), num)
        self.solver = Solver(self.ff, self.s)
        self.rows: list = []
        self.events: List[Event] = []
        self.frame_eps: list = []
        self.dump_path = dump_path
        self.progress = progress
        self.md_steps = 0
        self.leapt_steps = 0  # the snaps' time crossed in closed form (ContinuationRun.leap), in MD steps
        self.leaping = True  # False: the snaps' dynamics from their start, as a check of the leap
        self.gliding = True  # False: the snaps' slow stretches by their dynamics, as a check of the glide
        self.glided_steps = 0  # the snaps' time crossed by implicit steps (ContinuationRun.glide), in MD steps
        self.glide_order = 2  # the implicit steps' order: 2 (TR-BDF2), or 1 (backward Euler, as a check)
        self.accepted = 0
        # called as on_state(eps, q, Stiffness) with every accepted stable state after contact (the
        # direct D* solve, beadchain.search.direct, starts from them)
        self.on_state: Optional[Callable] = None
        n1 = scene.N - 1  # a free coordinate's mass (a bead's, rho w tau l), thin beam first
        self.mass = np.concatenate([np.full(2 * n1, scene.t / scene.N), np.full(2 * n1, scene.T / scene.N)])
        self.wall_limit = wall_limit if wall_limit is not None else num.wall_limit
        self.start = time.perf_counter()
        self.mirror_idx, self.mirror_sign = self._mirror_map()

    @property
    def path(self) -> ApproachPath:
        """The pair's approach path (shared per process; not needed by a run resumed at a snap)."""
        if self._path is None:
            self._path = approach_path(self.scene, self.num, self.s)
        return self._path

    # ---------------------------------------------------------------- observations
    def _mirror_map(self) -> tuple:
        """Index map and signs of y -> -y on the free coordinates (node j <-> N - j, y -> -y)."""
        n = self.scene.N - 1
        idx = np.empty(self.ff.n, dtype=int)
        sign = np.ones(self.ff.n)
        for b in (0, n):
            for i in range(n):
                k = b + (n - 1 - i)
                idx[2 * (b + i)], idx[2 * (b + i) + 1] = 2 * k, 2 * k + 1
                sign[2 * (b + i) + 1] = -1.0
        return idx, sign

    def deflections(self, q: np.ndarray) -> tuple:
        xy = np.reshape(q, (-1, 2))
        n = self.scene.N - 1
        out = (float(np.mean(xy[:n, 0]) + 0.5 * self.scene.D), float(np.mean(xy[n:, 0]) - 0.5 * self.scene.D))
        # a straight beam's deflection is zero, not the round-off of -D/2 + D/2 (whose sign would
        # read as a crossing of zero)
        return tuple(0.0 if abs(d) < 1e-12 * tau else d for d, tau in zip(out, (self.scene.t, self.scene.T)))

    def observe(self, eps: float, q: np.ndarray, contact: bool) -> int:
        dthin, dthick = self.deflections(q)
        st = int(outcome_code(dthin, dthick, *self._thresholds(eps)))
        self.rows.append((eps, dthin, dthick, float(contact), float(st)))
        if self.dump_path is not None:
            self.ff.set_strain(eps)
            self.ff._place(q)
            self.ff.lmp.command(write_frame(self.dump_path, append=bool(self.frame_eps)))
            self.frame_eps.append(float(eps))
        return st

    def _thresholds(self, eps: float) -> tuple:
        """The outcome rule's thresholds (thin, thick) at strain eps, kept for the last strain (a
        snap observes many states at one)."""
        if self._at is None or self._at[0] != eps:
            th = self.thresholds
            self._at = (eps, float(outcome_threshold(eps, th["eb_thin"], th["floor_thin"])),
                        float(outcome_threshold(eps, th["eb_thick"], th["floor_thick"])))
        return self._at[1:]

    def touching(self, q: np.ndarray) -> bool:
        return self.ff.touching(q)

    def _budget(self, eps: float):
        if time.perf_counter() - self.start > self.wall_limit:
            raise BudgetExceededError(f"run exceeded its wall-time budget of {self.wall_limit:g} s (--wall-limit) at "
                                      f"eps = {eps:.5g}; raise --wall-limit (a search run again reuses the runs it finished)")

    # ---------------------------------------------------------------- the run
    def run(self):
        """(outcome, eps_contact)."""
        if self.resume is not None:
            return self._resumed(self.resume)
        outcome, eps_c = self._run()
        if self.marks and self.dump_path is None:
            self.checkpoint = dict(n=self.ff.n, rows=[list(map(float, r)) for r in self.rows],
                                   events=[asdict(e) for e in self.events], marks=self.marks,
                                   accepted=self.accepted, outcome=outcome, eps_c=eps_c)
        return outcome, eps_c

    def _run(self):
        D = self.scene.D
        k = self.path.before(D)
        if k is None:
            return "no-contact", None
        if self.path.buckled.get(k + 1) == "thin":
            from ..errors import ContactRegimeError

            raise ContactRegimeError(
                f"at D = {D:.6g} the beams touch as the thin beam buckles (eps_b = {self.path.eb['thin']:.3g}): "
                f"only {D - 0.5 * (self.scene.t + self.scene.T):.3g} above the overlap distance (t+T)/2, where the "
                "model does not define the outcome; use a larger D")
        # where beams D apart first overlap as the thick beam leaves its straight state, the run
        # crosses that buckling itself, and its step-off there is turned toward the thin beam (event)
        eps0 = self.path.eps[k]
        rel = self.path.rel[k]
        self.ff.set_strain(eps0)
        full = rel.copy()
        per = self.scene.N + 3
        full[:per, 0] -= 0.5 * D
        full[per:, 0] += 0.5 * D
        q = full[self.ff.free_ids].ravel()
        branch = Branch()
        # the path's state is an equilibrium here too (the beams do not touch yet: the same forces)
        K = self.solver.stiffness(q)
        if not K.stable:
            raise SimulationError(f"the approach state at eps = {eps0:.6g} is not a stable equilibrium at D = {D:.6g}")
        branch.add(eps0, q, K)
        self.observe(eps0, q, False)
        return self._follow(branch, None, True, FIRST_STEP * self.s.eps_tol)

    def _follow(self, branch: Branch, eps_c: Optional[float], apart: bool, h: float):
        """The continuation from the last state of ``branch`` to the outcome: (outcome, eps_contact).
        ``apart``: no contact yet, nor within eps_tol ahead."""
        max_h = MAX_STEP * self.s.eps_tol
        while True:
            eps = branch.eps[-1]
            self._budget(eps)
            if eps >= self.s.eps_max:
                return ("no-contact" if eps_c is None else "unresolved"), eps_c
            if apart:
                # before contact: steps that do not reach the overlap; the overlap is located by halving
                new = step_along(self.solver, branch, min(h, self.s.eps_max - eps), max_h, self.s.eps_tol,
                                 accept=lambda qq: not self.touching(qq))
                if new is None:  # the next step touches at every step length down to eps_tol: contact
                    apart = False  # the next accepted state, within 2 eps_tol, is the first in contact
                    h = 2.0 * self.s.eps_tol
                    continue
                h = new
                self.observe(branch.eps[-1], branch.q[-1], False)
                continue
            new = step_along(self.solver, branch, min(h, self.s.eps_max - eps), max_h, self.s.eps_tol)
            if new is not None:
                h = new
                touching = self.touching(branch.q[-1])
                if eps_c is None and touching:
                    eps_c = branch.eps[-1]
                st = self.observe(branch.eps[-1], branch.q[-1], touching)
                self.accepted += 1
                if self.on_state is not None:
                    self.on_state(branch.eps[-1], branch.q[-1], branch.K)
                if st in STATE_CODES:
                    return STATE_CODES[st], eps_c
                if self.progress is not None:
                    self.progress(dict(step=int(1000 * eps / self.s.eps_max), max_steps=1000, eps=eps, phase="contact",
                                       wall_s=time.perf_counter() - self.start))
                continue
            # an event at branch.eps[-1]: step off along the softest mode of the last stable state
            before_contact = eps_c is None
            if eps_c is None:  # at contact (or at the thick beam's buckling, with contact at once)
                eps_c = branch.eps[-1]  # contact within eps_tol ahead
            outcome = self.event(branch, toward=before_contact, eps_c=eps_c)
            if outcome is not None:
                return outcome, eps_c
            h = FIRST_STEP * self.s.eps_tol

    def event(self, branch: Branch, toward: bool = False, eps_c: Optional[float] = None) -> Optional[str]:
        """Leave the last stable state at a loss of stability: the outcome if the snap decided
        one, else None with ``branch`` moved on to the stable state reached.  ``toward``: the beams
        have not touched yet (a beam's own buckling): the step-off bends it toward the other beam,
        the push -> 0 limit, as on the approach path."""
        lam, v, seed = self.step_off(branch.K)
        if toward:
            n = self.ff.n // 2
            lean = float(np.mean(v[0:n:2]) - np.mean(v[n::2]))  # thin to +x, thick to -x
            if lean < 0:
                v = -v
        eps = branch.eps[-1] + STEP_OFF * self.s.eps_tol
        pred = branch.predict(eps)
        mark = None
        if self.dump_path is None and self.resume is None:
            mark = self._mark(branch, eps, pred, v, seed, lam, eps_c)
        eps0 = branch.eps[-1]
        outcome = self._leave(branch, eps0, eps, pred, v, seed, lam)
        if mark is not None:
            mark.update(post=None if outcome is not None else [float(x) for x in branch.q[-1]],
                        post_rows=len(self.rows), post_accepted=self.accepted)
        elif outcome is None and self.resume is not None:
            joined = self._rejoin(branch, eps0)
            if joined is not None:
                return joined[0]
        return outcome

    def _leave(self, branch: Branch, eps0: float, eps: float, pred: np.ndarray, v: np.ndarray,
               seed: Optional[np.ndarray], lam: float) -> Optional[str]:
        """The step-off at strain eps from the prediction ``pred`` along the softest mode v (and
        the seed of the other parity), of the event located at eps0; as :meth:`event`."""
        symmetric = self.parity(v) > 0
        away = self.s.kick * v / np.max(np.abs(v))
        # the step-off along the softest mode, and as much along the softest mode of the other
        # parity under y -> -y: a snap that starts symmetric (or antisymmetric) must not keep that
        # symmetry exactly, or it rides a state that is unstable to the other parity, delayed by
        # round-off (MODEL.md); its two signs are mirror images of each other
        kicked = pred + away + (0.0 if seed is None else self.s.kick * seed / np.max(np.abs(seed)))
        found = self.solver.saddle_free(kicked, eps, radius=NEARBY * self.scene.t, away=away)
        if found is not None:
            self.events.append(Event(eps0, "continued", lam, symmetric))
            branch.add(eps, *found)
            branch.restart()
            st = self.observe(eps, found[0], self.touching(found[0]))
            return STATE_CODES.get(st)
        self.events.append(Event(eps0, "snap", lam, symmetric))
        return self._snap_from(branch, kicked, eps)

    def _snap_from(self, branch: Branch, kicked: np.ndarray, eps: float) -> Optional[str]:
        """The snap from ``kicked`` at strain eps: the outcome if it decided one, else None with
        ``branch`` moved on to the stable state it settled in."""
        found = self.snap(self.solver.relaxed(kicked, eps), eps)
        if found is None:
            return STATE_CODES[int(self.rows[-1][4])]
        branch.add(eps, *found)
        branch.restart()
        st = self.observe(eps, found[0], self.touching(found[0]))
        return STATE_CODES.get(st)

    # ---------------------------------------------------------------- the record of the events
    # The step-off's size (kick) and the snap's damping act at the events only: between two events
    # the path is the continuation of the stable state the last one left, which neither touches.
    # A run keeps, at each event, what the step-off starts from (the located strain, the
    # prediction, the softest modes) and the stable state it reached.  A run that differs from it
    # only in the kick or the damping (the D* search's kick and damping checks,
    # beadchain.search.dstar) starts at its first event, bit for bit the state it would reach
    # itself, and leaves every event with its own kick and damping.  Where it reaches the state the
    # record reached (within MERGE x its kick), the path to the next event is the record's; where it
    # reaches that state's mirror image (y -> -y, under which the model is symmetric), the path is the
    # mirror image of the record's, and the next event's modes are the record's mirrored and signed
    # as step_off signs them; where it reaches another state (a snap's other basin), it follows its
    # own path from there.
    RECORD_KEYS = ("n", "rows", "events", "marks", "accepted", "outcome", "eps_c")

    def _mark(self, branch: Branch, eps: float, pred, v, seed, lam: float, eps_c: Optional[float]) -> dict:
        m = dict(eps0=float(branch.eps[-1]), eps=float(eps), pred=[float(x) for x in pred],
                 v=[float(x) for x in v], seed=None if seed is None else [float(x) for x in seed],
                 lam=float(lam), eps_c=eps_c, V=None if branch.V is None else np.asarray(branch.V).tolist(),
                 rows=len(self.rows), events=len(self.events), accepted=self.accepted,
                 counts=dict(force_calls=self.ff.calls, hessians=self.solver.hessians, newton_iterations=self.solver.newton,
                             floored=self._floored()),
                 wall_s=time.perf_counter() - self.start)
        self.marks.append(m)
        return m

    def _vector(self, x, name: str) -> np.ndarray:
        a = np.asarray(x, dtype=float)
        if a.shape != (self.ff.n,) or not np.all(np.isfinite(a)):
            raise ParameterError("resume", name, "a record's states must be finite and this scene's")
        return a

    def _resumed(self, cp: dict):
        """The run from another run's record of its events (see RECORD_KEYS): (outcome, eps_contact)."""
        if (not isinstance(cp, dict) or any(k not in cp for k in self.RECORD_KEYS) or cp.get("n") != self.ff.n
                or not cp["marks"]):
            raise ParameterError("resume", type(cp).__name__, "not a record of the events of a run of this scene")
        m = cp["marks"][0]
        self.rows = [tuple(r) for r in cp["rows"][:m["rows"]]]
        self.events = [Event(**e) for e in cp["events"][:m["events"]]]
        self.accepted = int(m["accepted"])
        self.resumed_at = dict(eps=float(m["eps"]), **m["counts"], wall_s=float(m["wall_s"]))
        return self._chain(0, False)

    def _chain(self, k: int, mirror: bool):
        """From the record's k-th event on, this run at the state the record had there (``mirror``:
        at its mirror image): each event left with this run's own settings, the record's path
        taken between them while the states agree, this run's own from where they part:
        (outcome, eps_contact)."""
        cp = self.resume
        marks = cp["marks"]
        while True:
            m = marks[k]
            pred, v = self._vector(m["pred"], "prediction"), self._vector(m["v"], "mode")
            seed = None if m["seed"] is None else self._vector(m["seed"], "seed")
            V = None if m["V"] is None else np.asarray(m["V"], dtype=float)
            if mirror:  # the record's event seen in the mirror, its modes signed as step_off signs them
                pred, v = self.mirrored(pred), signed(self.mirrored(v))
                seed = None if seed is None else signed(self.mirrored(seed))
                V = None if V is None else self.mirrored(V)
            branch = Branch()
            branch.V = V
            outcome = self._leave(branch, float(m["eps0"]), float(m["eps"]), pred, v, seed, float(m["lam"]))
            if outcome is not None:
                return outcome, m["eps_c"]
            frame = self._frame(branch.q[-1], m)
            if frame is None:
                return self._follow(branch, m["eps_c"], False, FIRST_STEP * self.s.eps_tol)
            done = self._take_path(k, frame)
            if done is not None:
                return done
            k, mirror = k + 1, frame

    def _frame(self, q: np.ndarray, m: dict) -> Optional[bool]:
        """Whether q, this run's state after an event, is the state the record reached after event
        ``m`` (False), its mirror image (True), or neither (None)."""
        if m["post"] is None:
            return None
        post = self._vector(m["post"], "state")
        if self._same(q, post):
            return False
        if self._same(q, self.mirrored(post)):
            return True  # (the model is symmetric under y -> -y: so is the path from here)
        return None

    def _take_path(self, k: int, mirror: bool) -> Optional[tuple]:
        """The record's path from its state after event k to its next event (the rows it observed
        on the way), taken by this run; after the record's last event, to the record's end, whose
        (outcome, eps_contact) is returned (else None)."""
        cp = self.resume
        marks, rows = cp["marks"], cp["rows"]
        m = marks[k]
        self.merged.append(float(m["eps0"]))
        if mirror:
            self.mirrored_at.append(float(m["eps0"]))
        if k + 1 == len(marks):
            self.rows += [tuple(r) for r in rows[m["post_rows"]:]]
            self.accepted += int(cp["accepted"]) - int(m["post_accepted"])
            return cp["outcome"], cp["eps_c"]
        nxt = marks[k + 1]
        self.rows += [tuple(r) for r in rows[m["post_rows"]:nxt["rows"]]]
        self.accepted += int(nxt["accepted"]) - int(m["post_accepted"])
        return None

    def _rejoin(self, branch: Branch, eps0: float) -> Optional[tuple]:
        """A resumed run on its own path, just past its own event at eps0: where that event is the
        record's of the same place in the order of events (located within event tolerance) and
        this run reached the record's state or its mirror image, the record's path from there
        (see _chain): (outcome, eps_contact); else None (this run goes on its own way)."""
        i = len(self.events) - 1
        for k, m in enumerate(self.resume["marks"]):
            if m["events"] == i and abs(float(m["eps0"]) - eps0) <= self.s.eps_tol:
                frame = self._frame(branch.q[-1], m)
                if frame is None:
                    return None
                done = self._take_path(k, frame)
                return done if done is not None else self._chain(k + 1, frame)
        return None

    def mirrored(self, q: np.ndarray) -> np.ndarray:
        """The mirror image (node j <-> N - j, y -> -y) of free coordinates q, or of each column of q."""
        return (self.mirror_sign * q[self.mirror_idx]) if q.ndim == 1 else self.mirror_sign[:, None] * q[self.mirror_idx, :]

    def _same(self, q: np.ndarray, other: np.ndarray) -> bool:
        """Whether two stable states at one strain are the same (every coordinate within MERGE x kick)."""
        return float(np.max(np.abs(q - other))) <= MERGE * abs(self.s.kick)

    def parity(self, v: np.ndarray) -> float:
        """+1 for a mode even under y -> -y (node j <-> N - j, y -> -y), -1 for an odd one."""
        return float(np.sign(np.dot(self.mirror_sign * v[self.mirror_idx], v)))

    def step_off(self, K: Stiffness):
        """(smallest eigenvalue, its eigenvector, the softest eigenvector of the other parity or
        None) of the stiffness K, each signed so that its largest entry is positive."""
        w, V = K.eigenpairs(min(SEED_MODES, K.H.shape[0]))
        V = signed(V)
        first = self.parity(V[:, 0])
        other = next((V[:, j] for j in range(1, V.shape[1]) if self.parity(V[:, j]) != first), None)
        return float(w[0]), V[:, 0], other

    def snap(self, q: np.ndarray, eps: float) -> Optional[np.ndarray]:
        """Damped dynamics at fixed strain from q at rest.  Returns None once the outcome is decided
        (the last row says which), or (q, Stiffness) of the stable state the beams settle in undecided."""
        lmp, ff = self.ff.lmp, self.ff
        period = 2.0 * math.pi / self.num.omega1_thin
        limit = int(SNAP_PERIODS * period / self.s.dt)
        ff.set_strain(eps)
        ff._place(q)
        v = ff.array("v")
        v[:, :] = 0.0
        start = q.copy()
        m = dict(thin=self.mass[0], thick=self.mass[-1])
        lmp.commands_list([
            f"timestep {self.s.dt:.17g}",
            "fix snap_nve free nve",
            f"fix snap_damp_thin thinfree viscous {self.s.gamma * m['thin']:.17g}",
            f"fix snap_damp_thick thickfree viscous {self.s.gamma * m['thick']:.17g}",
        ])
        chunk = max(10, int(period / 40.0 / self.s.dt))
        scale = 0.5 * self.scene.t * eps**2  # the thin beam's compression energy: what a snap releases is of this order
        first = True
        done = 0
        settled = SETTLED * scale
        boost = 1.0
        # chunks until the next try of a glide, and the wait after a failed one: the first try after
        # 1/8 of a period of the thin beam's slowest mode (a snap that short is fast throughout), then
        # after every chunk while the glides succeed, else after a wait doubled at each failure (from
        # 8 chunks at the snap's start, from 1 after a glide that went on), up to 64
        wait, backoff = 4, 8
        try:
            while done < limit:
                lmp.command(f"run {chunk} pre {'yes' if first else 'no'} post no")
                first = False
                done += chunk
                self.md_steps += chunk
                x = ff.array("x")
                qq = np.array(x[ff.free_local, :2]).ravel()
                if not np.all(np.isfinite(qq)):
                    raise SimulationError(f"the snap's dynamics at eps = {eps:.6g} blew up (lower --dt-factor)")
                st = self.observe(eps, qq, self.touching(qq))
                if st in STATE_CODES:
                    return None
                ke = self._kinetic()
                if ke > SETTLED * scale:
                    # moving fast again: where it slows down next, it is tested at the full threshold
                    # (not at one lowered while it crept from its start)
                    settled = SETTLED * scale
                if ke < settled:
                    # nearly at rest: a stable equilibrium close by ends the snap (Newton with the
                    # Hessian instead of waiting for the slowest modes to creep in)
                    lmp.commands_list(["unfix snap_nve", "run 0 post no"])
                    # the velocities held aside: the tests' force calls are static ones (with them,
                    # the damping's force on a slowly creeping state would balance its forces, and
                    # a state still moving would pass for one at rest)
                    moving = self._velocities()
                    # a stable state close by (never far: where the beams go is the dynamics' to say)
                    found = self.solver.saddle_free(qq, eps, radius=NEARBY * self.scene.t)
                    resting = None
                    leapt = None
                    mode = None
                    if found is None:
                        K = self.solver.stiffness(qq)
                        if not K.stable and np.max(np.abs(qq - start)) < LEAP_NEAR * abs(self.s.kick):
                            # this slow, and still by its start: leaving a barely unstable
                            # equilibrium along its unstable modes at their linear rates, which is
                            # crossed in closed form
                            leapt = self._leap_moving(qq, moving, eps, (limit - done) * self.s.dt)
                        # at rest on a saddle?  A snap that kept the mirror symmetry (a symmetric
                        # step-off) can come to rest on a state unstable to an antisymmetric mode,
                        # which the dynamics alone never leaves: step off along that mode too
                        if leapt is None and not K.stable and np.all(np.abs(ff.forces(qq)) < SADDLE_REST * self.s.ftol):
                            lam, mode = K.softest()
                        if mode is not None and self.parity(mode) > 0 and self._leaving(qq, eps, mode):
                            # a mode even under the mirror: its two signs are different snaps, and the
                            # state is already leaving along one of them: the dynamics' to carry on
                            mode = None
                        if mode is not None:
                            self.events.append(Event(eps, "snap", lam, self.parity(mode) > 0))
                            # each time the beams are found resting there again (an unstable mode
                            # so soft that its growth from the step-off takes longer than the
                            # dynamics waits), the step-off along it is ten times larger: the state
                            # moves along the same unstable manifold, skipping the slow linear start
                            resting = qq + boost * self.s.kick * mode / np.max(np.abs(mode))
                            boost = min(10.0 * boost, MAX_BOOST)
                    lmp.commands_list(["fix snap_nve free nve"])
                    first = True
                    if found is not None:
                        return found
                    if leapt is not None:
                        qq = leapt[0]
                        self._velocities(leapt[1])
                    elif resting is not None:
                        qq = resting  # at rest (the velocities stay zero)
                        settled = SETTLED * scale
                    else:
                        glided = self._glide_moving(qq, moving, eps, (limit - done) * self.s.dt)
                        if glided is False:
                            return None
                        if glided is not None:  # a slow stretch crossed by implicit steps
                            qq = glided
                            settled = SETTLED * scale
                            wait, backoff = 0, 1
                        else:
                            settled *= 0.01  # not yet: try again once the motion has died down further
                    ff._place(qq)
                elif self.gliding:
                    # moving, or creeping below the settling test's full threshold but above the
                    # lowered one that failed tests leave: implicit steps may take it from here, tried
                    # every chunk while they do, else after a wait doubled at each failure (up to 64)
                    if wait > 0:
                        wait -= 1
                    else:
                        lmp.commands_list(["unfix snap_nve", "run 0 post no"])
                        glided = self._glide_moving(qq, self._velocities(), eps, (limit - done) * self.s.dt)
                        lmp.commands_list(["fix snap_nve free nve"])
                        first = True
                        if glided is False:
                            return None
                        if glided is not None:
                            qq = glided
                            wait, backoff = 0, 1
                        else:
                            wait, backoff = backoff, min(2 * backoff, 64)
                        ff._place(qq)
                self._budget(eps)
            raise SimulationError(f"the snap at eps = {eps:.6g} did not settle in {SNAP_PERIODS} periods of the "
                                  "thin beam's slowest mode (raise --damping-ratio)")
        finally:
            # the fixes go, and one run with set-up (pre yes) rebuilds LAMMPS's lists of them: a later
            # "run 1 pre no" with stale lists would use freed fixes
            # (snap_nve is defined anew first: an error in a settling test leaves it unfixed)
            lmp.commands_list(["fix snap_nve free nve", "unfix snap_nve", "unfix snap_damp_thin",
                               "unfix snap_damp_thick", "run 0 post no"])
            v = ff.array("v")
            v[:, :] = 0.0

    def leap(self, q: np.ndarray, eps: float, tau_max: float, v0: np.ndarray):
        """The start of a snap from q moving at v0, crossed in closed form: (q, v, time) or None.

        A snap that steps off a barely unstable equilibrium x_s (just past a bifurcation, where the
        smallest eigenvalue is of order check_strain) grows along its unstable modes at their linear
        rates, e-fold after e-fold, for most of its time.  That motion is :class:`LinearMotion`
        about x_s, every mode at its own rate (the step-off's seed of the other mirror parity
        included), exact while the forces keep to their linear law.  The leap goes, in steps of
        doubling amplitude, as far as the force along the motion differs from -K d by less than
        LEAP x force_tol (relative), measured by a force call at each step's end; the dynamics goes
        on from there.  None where no unstable equilibrium lies within 2 LEAP_NEAR x kick of q (a
        fold: nothing to linearise about) or the first doubling already leaves the linear law."""
        if not self.leaping:
            return None
        found = self._unstable_equilibrium(q, eps, 2.0 * LEAP_NEAR * abs(self.s.kick))
        if found is None:
            return None
        xs, K, f0 = found
        motion = LinearMotion(K.H, self.mass, self.s.gamma)
        if not motion.unstable:
            return None
        tol = LEAP * self.scene.protocol.force_tol
        d0 = q - xs
        target = 2.0 * np.max(np.abs(d0))
        best = None
        tau, dtau = 0.0, 0.125 / motion.rate
        while tau + dtau < min(tau_max, 40.0 / motion.rate):  # (40 e-folds: from round-off to any size)
            tau += dtau
            d, v = motion.at(d0, v0, tau)
            amp = np.max(np.abs(d))
            if not np.isfinite(amp):
                break
            if amp < target:
                continue
            u = d / np.linalg.norm(d)
            linear = -float(u @ (K.H @ d))
            try:
                actual = float(u @ (self.ff.forces(xs + d) - f0))
            except OutsideBox:
                break
            if not (linear != 0.0 and abs(actual / linear - 1.0) < tol):
                break
            best = (xs + d, v, tau)
            target = 2.0 * amp
        return best

    def _leap_moving(self, q: np.ndarray, v: np.ndarray, eps: float, tau_max: float):
        """:meth:`leap` from the snap's state q moving at v (LAMMPS's velocities held aside):
        (q, v) at the leap's end, or None."""
        leapt = self.leap(q, eps, tau_max, v0=v)
        if leapt is None:
            return None
        qn, vn, tau = leapt
        self.leapt_steps += int(round(tau / self.s.dt))
        return qn, vn

    def glide(self, q: np.ndarray, v: np.ndarray, eps: float, tau_max: float):
        """A snap's stretch from q moving at v that implicit steps of its damped dynamics
        M q'' = f(q) - gamma M q' at fixed strain can take: (q, v, time, decided) at the glide's end
        (decided: a state it reached decided the outcome, observed as every state of a snap is), or
        None where not even the first step is slow enough.

        The timestep of the dynamics is set by the stiffest of the beams' modes (stretching, bending of
        the thick beam, or the contact), the snap's motion by the softest: a creep (growing from next
        to a barely unstable equilibrium, or passing the ghost of a fold) or a ring-down takes up to
        millions of MD steps.  Implicit steps are stable at any length, and damp the stiff modes
        instead of resolving them.  They are TR-BDF2 steps (:meth:`_trbdf2`, second order; backward
        Euler with ``glide_order`` 1), whose stages solve by Newton's method with (M + c K) (a
        banded factorisation; the Hessian K kept while the iterations converge, else taken afresh),
        to the Newton tolerance in force (or, where they stall, to FLOOR x the forces' round-off).
        Each step's local error (embedded in the TR-BDF2 step, :meth:`_trbdf2`; backward Euler's
        by step doubling, the whole step against two halves, whose result is kept) must stay below
        GLIDE_RTOL (scaled with check_strain) of the step's displacement, and h adapts.  The glide
        ends once the steps this asks for are shorter than GLIDE_MIN of a
        period of the thin beam's slowest mode or GLIDE_MIN_STEPS MD steps (the motion is too fast:
        the dynamics goes on from there, with the glide's velocities), at tau_max, after
        GLIDE_STEPS steps, or where a step cannot be solved.  Its error along a creep is a shift in
        time, which at fixed strain changes nothing; across it, the stable modes decay."""
        if not self.gliding:
            return None
        self.ff.set_strain(eps)
        shortest = max(GLIDE_MIN * 2.0 * math.pi / self.num.omega1_thin, GLIDE_MIN_STEPS * self.s.dt)
        h = 2.0 * shortest  # (twice the shortest: a motion too fast fails at once, a slow one doubles
        tau, steps = 0.0, 0  # the step at every step it takes)
        order = self.glide_order
        grow = 1.0 if order == 1 else 1.0 / (order + 1.0)  # (backward Euler's steps as they always were)
        self._glide_K, self._glide_A = None, {}  # the Hessian the steps keep, and M + c K by c
        rtol = self.s.glide_rtol
        acc = None  # M^-1 f at q, which the TR-BDF2 step starts from
        try:
            while tau < tau_max and steps < GLIDE_STEPS:
                h = min(h, tau_max - tau)
                if h < shortest:
                    break
                if order == 2:  # one step, its error embedded
                    if acc is None:
                        acc = self.ff.forces(q) / self.mass
                    taken = self._trbdf2(q, v, h, acc, estimate=True)
                    if taken is None:
                        h *= 0.5
                        continue
                    kept, err = taken[:2], np.max(np.abs(taken[2]))
                else:  # backward Euler by step doubling: the whole step against two halves, whose
                    # result is kept; their difference is its error (/ (2^1 - 1))
                    whole = self._euler(q, v, h)
                    first = self._euler(q, v, 0.5 * h) if whole is not None else None
                    kept = self._euler(*first, 0.5 * h) if first is not None else None
                    if kept is None:
                        h *= 0.5
                        continue
                    err = np.max(np.abs(kept[0] - whole[0]))
                disp = np.max(np.abs(kept[0] - q))
                if not err <= rtol * disp:
                    h *= max(0.2, 0.9 * (rtol * disp / err) ** grow) if err > 0 else 0.5
                    continue
                q, v = kept
                acc = None
                tau += h
                steps += 1
                h *= min(2.0, 0.9 * (rtol * disp / err) ** grow) if err > 0 else 2.0
                if self.observe(eps, q, self.touching(q)) in STATE_CODES:
                    return q, v, tau, True
        except OutsideBox:
            pass
        self._glide_K, self._glide_A = None, {}
        if steps == 0:
            return None
        return q, v, tau, False

    def _euler(self, q: np.ndarray, v: np.ndarray, h: float, acc: Optional[np.ndarray] = None):
        """One backward Euler step of the damped dynamics from (q, v), the stage y = y0 + h F(y):
        (q1, v1), or None (``acc`` is not needed)."""
        q1 = self._stage(q, v, h)
        return None if q1 is None else (q1, (q1 - q) / h)

    def _trbdf2(self, q: np.ndarray, v: np.ndarray, h: float, acc: Optional[np.ndarray] = None,
                estimate: bool = False):
        """One TR-BDF2 step of the damped dynamics from (q, v), y' = F(y) with y = (q, v) and
        F = (v, M^-1 f(q) - gamma v): a trapezoidal stage over a fraction a = 2 - sqrt(2) of h, then
        BDF2 over the rest.  Second order and L-stable (the stiff modes are damped, not rung); both
        stages solve y = b + d F(y) with the same d = a h / 2, so they share M + c K.  ``acc``: M^-1 f(q),
        where the caller has it.  (q1, v1), or None.

        With ``estimate``, (q1, v1, e): e the step's local error in q, embedded (as Hosea and
        Shampine's TR-BDF2 does): the third-order quadrature of F over the step's nodes 0, a, 1 (F
        at the stages is (y - b) / d, no force call) less the step, O(h^3) as the step's error is,
        passed FILTERS times through (I - d J)^-1 (a solve each with the stages' own M + c K) so
        that the stiff modes the step damps do not inflate it.  On the damped linear motion of
        straight beams (N = 4 and 62) it is the true local error within 1% at steps of 1/40 of the
        slowest period and within 6% at 1/10; with the stiffest mode excited as well, it is 0.77
        to 0.98 of step doubling's estimate, which compares two results that both damp it."""
        a = TRBDF2_A
        d = 0.5 * a * h
        g = self.s.gamma
        if acc is None:
            acc = self.ff.forces(q) / self.mass
        bq, bv = q + d * v, v + d * (acc - g * v)
        qg = self._stage(bq, bv, d)
        if qg is None:
            return None
        vg = (qg - bq) / d
        ag = (vg - bv) / d  # F's second half at the stage: M^-1 f(qg) - gamma vg
        s, w = a * (2.0 - a), (1.0 - a) ** 2
        bq, bv = (qg - w * q) / s, (vg - w * v) / s
        q1 = self._stage(bq, bv, d)
        if q1 is None:
            return None
        v1 = (q1 - bq) / d
        if not estimate:
            return q1, v1
        b1, b2, b3 = TRBDF2_QUADRATURE
        eq = h * (b1 * v + b2 * vg + b3 * v1) - (q1 - q)
        ev = h * (b1 * (acc - g * v) + b2 * ag + b3 * (v1 - bv) / d) - (v1 - v)
        A = self._glide_A[self._shift(d)]  # the stages' own M + c K
        for _ in range(FILTERS):
            xq = A.solve(self.mass * (eq + d * ev / (1.0 + g * d)))
            eq, ev = xq, (xq - eq) / d
        return q1, v1, eq

    def _shift(self, d: float) -> float:
        """c = d^2 / (1 + gamma d) of an implicit stage with step d (see _stage), by which the
        glide keeps its factorisations of M + c K."""
        return d * d / (1.0 + self.s.gamma * d)

    def _stage(self, bq: np.ndarray, bv: np.ndarray, d: float) -> Optional[np.ndarray]:
        """The implicit stage y = b + d F(y): q = bq + d v, v = bv + d (M^-1 f(q) - gamma v), that is
        M (q - p) / c = f(q) with p = bq + d bv / (1 + gamma d) and c = d^2 / (1 + gamma d).  Newton's
        method from p with (M + c K), the glide's Hessian K kept while the iterations converge, once
        more with a fresh one where they do not, to the Newton tolerance, or to FLOOR x the forces'
        round-off where they stall (Solver._at_round_off): q, or None where neither converges."""
        g = self.s.gamma
        c = self._shift(d)
        pred = bq + d * bv / (1.0 + g * d)
        for fresh in (False, True):
            if self._glide_K is None or fresh:
                self._glide_K = self.solver.stiffness(pred)
                self._glide_A = {}
            # (M + c K) factorised once per c and K: the steps of one length share it
            A = self._glide_A.get(c)
            if A is None:
                A = self._glide_A[c] = Stiffness(np.diag(self.mass) + c * self._glide_K.H)
            if not A.stable:
                continue
            x, last = pred, math.inf
            for _ in range(NEWTON_ITERATIONS):
                r = self.ff.forces(x) - self.mass * (x - pred) / c
                res = np.max(np.abs(r) / self.s.ftol)
                if res < 1.0:
                    return x
                if not res < last / CHORD_RATE:
                    break
                last = res
                x = x + c * A.solve(r)
                self.solver.newton += 1
            else:
                r = self.ff.forces(x) - self.mass * (x - pred) / c
            # stalled: solved where the residual is at the forces' round-off (as every stage is at
            # N >= 512, where it is 100x the Newton tolerance)
            if self.solver._at_round_off(x, r):
                return x
        return None

    def _glide_moving(self, q: np.ndarray, v: np.ndarray, eps: float, tau_max: float):
        """:meth:`glide` from the snap's state q moving at v (LAMMPS's velocities held aside): the
        state at its end, LAMMPS's velocities set to the glide's; None where it took no step (the
        velocities v restored); False where it decided the outcome (the last row says which)."""
        glided = self.glide(q, v, eps, tau_max)
        if glided is None:
            self._velocities(v)
            return None
        qn, vn, tau, decided = glided
        self.glided_steps += int(round(tau / self.s.dt))
        self._velocities(vn)
        return False if decided else qn

    def _velocities(self, v: Optional[np.ndarray] = None) -> np.ndarray:
        """The free beads' velocities, which are then set to v (zero if None)."""
        vel = self.ff.array("v")
        held = np.array(vel[self.ff.free_local, :2]).ravel()
        vel[self.ff.free_local, :2] = 0.0 if v is None else np.reshape(v, (-1, 2))
        return held

    def _leaving(self, q: np.ndarray, eps: float, v: np.ndarray) -> bool:
        """Whether q, next to a saddle with unstable mode v, is already leaving it along v: its
        departure from the saddle (Newton's, within NEARBY t) along v is at least half the kick,
        far above round-off.  A state resting on the saddle is not leaving it."""
        found = self._unstable_equilibrium(q, eps, NEARBY * self.scene.t)
        if found is None:
            return False
        along = float(v @ (q - found[0])) / float(v @ v)
        return abs(along) * float(np.max(np.abs(v))) >= 0.5 * abs(self.s.kick)

    def _unstable_equilibrium(self, q: np.ndarray, eps: float, near: float):
        """An unstable equilibrium within ``near`` of q by Newton's method with a fresh Hessian at
        every iteration (near a saddle the first step may raise the residual, which
        :meth:`Solver.equilibrium` takes for no root), refined by one step past the Newton
        tolerance (a residual force would move the centre of a soft mode): (x, Stiffness, force)."""
        ff = self.ff
        ff.set_strain(eps)
        x = q.copy()
        try:
            for _ in range(NEWTON_ITERATIONS):
                f = ff.forces(x)
                K = self.solver.stiffness(x)
                if np.max(np.abs(f) / self.s.ftol) < 1.0:
                    if K.stable:
                        return None
                    x = x + K.solve(f)
                    return x, K, ff.forces(x)
                x = x + K.solve(f)
                self.solver.newton += 1
                if not np.all(np.isfinite(x)) or np.max(np.abs(x - q)) > near:
                    return None
        except OutsideBox:
            pass
        return None

    def _kinetic(self) -> float:
        v = self.ff.array("v")
        vv = np.array(v[self.ff.free_local, :2])
        n = len(self.ff.free_j)
        return 0.5 * (self.scene.t * np.sum(vv[:n] ** 2) + self.scene.T * np.sum(vv[n:] ** 2)) / self.scene.N

    def series(self) -> np.ndarray:
        return np.asarray(self.rows, dtype=float).reshape(-1, 5)

    def _floored(self) -> int:
        """Equilibria accepted at the forces' round-off, by this run and its approach path."""
        return self.solver.floored + (0 if self._path is None else self._path.solver.floored)

    def diagnostics(self) -> dict:
        """Counts of this run's work.  A run resumed from another's record of its events counts
        only what it did itself, and says where it started (``resumed_at``: the strain, and the
        other run's counts and wall time up to there) and after which events it took the record's
        path (``merged_at``: their strains; ``mirrored_at``: those where it took its mirror image)."""
        path = self._path
        out = dict(strain_steps=self.accepted, force_calls=self.ff.calls, copies_calls=self.ff.batch_calls,
                   hessians=self.solver.hessians,
                   newton_iterations=self.solver.newton, snap_md_steps=self.md_steps,
                   snap_leapt_steps=self.leapt_steps, snap_glided_steps=self.glided_steps,
                   floored=self._floored(),
                   events=[asdict(e) for e in self.events],
                   approach_wall_s=round(0.0 if path is None else path.wall, 4))
        if self.resume is not None:
            out["resumed_at"] = self.resumed_at
            out["merged_at"] = list(self.merged)
            out["mirrored_at"] = list(self.mirrored_at)
        return out

    def close(self):
        self.ff.close()
