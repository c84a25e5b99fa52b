"""The scene: two beams at one distance, as plain, validated data.

A :class:`Scene` holds the physical parameters of MODEL.md (t, T, N, D, E_c) and
a :class:`Protocol` with the numerical settings of one run.  Both are frozen
dataclasses: hashable, comparable, and turned into a dict with
:meth:`Scene.to_dict` for caching and storage.  They validate themselves on
construction; every failure raises :class:`~beadchain.errors.ParameterError`
naming the parameter, its value and the valid range.

Units (MODEL.md): lengths in beam lengths L, stresses in Young's modulus E,
density 1, time in L*sqrt(rho/E).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Optional

from ..errors import ParameterError

PROTOCOLS = ("dynamic", "quasistatic")
T_MIN = 1e-4  # thinnest beam (slenderness 1e4); below it runs cost beyond any budget
N_MAX = 2000
D_MAX = 2.0  # centre-line distance, beam lengths (the continuation's approach path runs at D = 2)
EC_RANGE = (1.0, 1e9)  # contact modulus: softer than E is no contact; above 1e9 the timestep vanishes
PUSH_MAX = 0.1  # the push deflection, in units of the beam's thickness
RATE_FACTOR_RANGE = (1e-5, 10.0)
DEFAULT_PUSH = 3e-4
DEFAULT_IMPERFECTION = 1e-4
DEFAULT_COAST_RATE_FACTOR = 0.64
DEFAULT_FD_STEP = 1e-6  # quasi-static: the Hessian's finite-difference step, in units of t
DEFAULT_KICK = 1e-4  # quasi-static: the step-off at a loss of stability, in units of t
QS_CHECK_STRAIN = 2.5e-5  # quasi-static: events located to this fraction of xi_N (t + T)^2 (numerics.qs_strain_scale)


def _finite(name: str, value, positive: bool = True, allow_none: bool = False):
    if value is None:
        if allow_none:
            return
        raise ParameterError(name, value, "a number is required")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, "must be a real number")
    if not math.isfinite(value):
        raise ParameterError(name, value, "must be finite")
    if positive and not value > 0:
        raise ParameterError(name, value, "must be > 0")


@dataclass(frozen=True)
class Protocol:
    """Numerical settings of one run.  ``None`` means: chosen from the scene.

    Attributes
    ----------
    rate
        strain rate d(eps)/dt, in units of sqrt(E/rho)/L.  Default: the
        strain advances by ``rate_factor`` times the thin beam's buckling
        strain per radian of the thin beam's slowest bending oscillation.
    rate_factor
        see ``rate`` (used only when rate is None).
    approach_rate_factor
        the rate before first contact, in rate_factor units (default: the
        rate after it).  Before contact the beams do not interact and the path is
        shared by every D; the snap happens after contact, so that is where a slower
        rate matters: a rate check can keep the approach and slow only what follows.
    slow_from
        the strain from which the rate after contact applies (dynamic protocol, with an
        approach rate that differs from it): between first contact and this strain the
        clamps keep the approach rate.  Default None: from first contact.  The rate
        matters where the symmetric state loses stability, near the snap; a D* search
        sets this below the snapping strains it has measured, and checks it by a run
        slow from contact (:mod:`beadchain.search.convergence`).

    coast_rate_factor
        the rate (rate_factor units) at which the shared approach path
        (:mod:`beadchain.engine.approach`, which the runs of a D* search start from)
        crosses the stretch where neither beam is near a bifurcation: from
        COAST_FROM x the thin beam's buckling strain to COAST_TO x the thick beam's,
        less the strain the damping needs to settle the path back onto the approach
        rate (dynamic protocol only; :func:`beadchain.engine.numerics.coast_window`).
        The path's states inside that stretch and while it settles are never started
        from.  None (or a rate no faster than the approach's): the approach rate
        throughout.  A run from eps = 0 (``beadchain run``) always runs at the approach
        rate throughout.
    gamma
        viscous damping rate gamma (force -gamma*m*v on free nodes), in
        units of sqrt(E/rho)/L.  Default: ``damping_ratio`` * 2 * omega_1
        of the thin beam.
    damping_ratio
        see ``gamma`` (used only when gamma is None).
    dt_factor
        timestep as a fraction of the stable limit 2/omega_max of the
        stiffest mode (stretching, bending, or contact).

    eps_max
        largest imposed strain before the run ends as no-contact or
        unresolved.  Default: max(0.05, 3*xi_N*(t+T)^2), at most 0.5.
    push
        the lateral force pushing each beam toward the other, uniform over
        its free nodes, given as the mean deflection it alone gives the
        unstrained beam, in units of that beam's thickness tau.  Removed at
        first contact.
    check_strain
        strain between two checks of the outcome (and between two recorded
        samples); first contact is looked for at every MD step.  Default:
        eps_b(thin)/200, and in dynamics at least 400 MD steps (a check costs about
        100 steps of a small chain; numerics.MIN_CHECK_STEPS).
    max_steps
        step budget of the run (default: what eps_max needs, plus 10%).
    wall_limit
        wall-time budget of the run, in seconds.

    protocol
        'dynamic' (damped molecular dynamics) or 'quasistatic' (continuation of stable
        equilibria, :mod:`beadchain.engine.continuation`; its check_strain, default 2.5e-5 x
        the pair's strain scale xi_N (t + T)^2 (the Bellini truss's pitchfork strain), is the
        strain to which contact and losses of stability are located; the largest strain step
        is 1600 x it).
    force_tol
        quasi-static only: Newton's method stops when every force component on a free
        node is below force_tol times the force per node that bends its beam by its thickness.

    imperfection
        an antisymmetric (odd in y) lateral force on every free node, present for the
        whole run: f_x = imperfection * F_1 * 2 y0 (y0 = -1/2 + j/N, the node's place along the
        unstrained beam), with F_1 the uniform force per node
        that alone bends the unstrained beam by its own thickness.  The model is
        mirror-symmetric (y -> -y); this seeds the antisymmetric modes that a generic
        imperfection would, so that no run rides a symmetric branch past the point
        where it loses stability.  0 gives an exactly symmetric run.
    fd_step
        quasi-static only: the finite-difference step of the Hessian (central differences of
        LAMMPS's forces), in units of t.
    kick
        quasi-static only: where the equilibrium loses stability, the state steps off along
        the softest eigenvector by this much (its largest node displacement, in units of t);
        the sign picks one of the two directions (mirror images where the mode is antisymmetric).
    decide_early
        end a run as 'thin' as soon as the thin beam's snap is certain: once, after
        first contact, the thick beam has been pushed back into its own side past its
        deflection at contact by its flip threshold (half its free buckled deflection).
        Such a run gives the outcome and eps_c of the full run but no eps_s (the snap
        is not simulated).  D* searches use it; their ``early`` check runs the thin end in full.
    """

    rate: Optional[float] = None
    rate_factor: float = 0.08
    approach_rate_factor: Optional[float] = None
    slow_from: Optional[float] = None
    coast_rate_factor: Optional[float] = DEFAULT_COAST_RATE_FACTOR
    gamma: Optional[float] = None
    damping_ratio: float = 0.5
    dt_factor: float = 0.5
    eps_max: Optional[float] = None
    push: float = DEFAULT_PUSH
    check_strain: Optional[float] = None
    max_steps: Optional[int] = None
    wall_limit: float = 3600.0
    protocol: str = "dynamic"
    force_tol: float = 1e-7
    imperfection: float = DEFAULT_IMPERFECTION
    decide_early: bool = False
    fd_step: float = DEFAULT_FD_STEP
    kick: float = DEFAULT_KICK

    def __post_init__(self):
        if not isinstance(self.decide_early, bool):
            raise ParameterError("decide_early", self.decide_early, "must be True or False")
        _finite("rate", self.rate, allow_none=True)
        _finite("rate_factor", self.rate_factor)
        if not RATE_FACTOR_RANGE[0] <= self.rate_factor <= RATE_FACTOR_RANGE[1]:
            raise ParameterError("rate_factor", self.rate_factor, f"must be in [{RATE_FACTOR_RANGE[0]:g}, {RATE_FACTOR_RANGE[1]:g}]")
        _finite("approach_rate_factor", self.approach_rate_factor, allow_none=True)
        if self.approach_rate_factor is not None and not RATE_FACTOR_RANGE[0] <= self.approach_rate_factor <= RATE_FACTOR_RANGE[1]:
            raise ParameterError("approach_rate_factor", self.approach_rate_factor,
                                 f"must be in [{RATE_FACTOR_RANGE[0]:g}, {RATE_FACTOR_RANGE[1]:g}]")
        _finite("coast_rate_factor", self.coast_rate_factor, allow_none=True)
        if self.coast_rate_factor is not None and not RATE_FACTOR_RANGE[0] <= self.coast_rate_factor <= RATE_FACTOR_RANGE[1]:
            raise ParameterError("coast_rate_factor", self.coast_rate_factor,
                                 f"must be in [{RATE_FACTOR_RANGE[0]:g}, {RATE_FACTOR_RANGE[1]:g}] or None")
        _finite("slow_from", self.slow_from, allow_none=True)
        if self.slow_from is not None:
            if not self.slow_from < 0.9:
                raise ParameterError("slow_from", self.slow_from, "must be in (0, 0.9) (a strain)")
            if self.protocol != "dynamic":
                raise ParameterError("slow_from", self.slow_from, "applies to the dynamic protocol only (give None)")
        _finite("gamma", self.gamma, positive=False, allow_none=True)
        if self.gamma is not None and self.gamma < 0:
            raise ParameterError("gamma", self.gamma, "must be >= 0")
        _finite("damping_ratio", self.damping_ratio, positive=False)
        if self.damping_ratio < 0:
            raise ParameterError("damping_ratio", self.damping_ratio, "must be >= 0")
        _finite("dt_factor", self.dt_factor)
        if not self.dt_factor <= 1.0:
            raise ParameterError("dt_factor", self.dt_factor, "must be in (0, 1] (fraction of the stable limit)")
        _finite("eps_max", self.eps_max, allow_none=True)
        if self.eps_max is not None and not self.eps_max < 0.9:
            raise ParameterError("eps_max", self.eps_max, "must be in (0, 0.9)")
        _finite("push", self.push)
        if not self.push <= PUSH_MAX:
            raise ParameterError("push", self.push, f"must be in (0, {PUSH_MAX:g}] (the deflection it gives, in beam thicknesses)")
        _finite("check_strain", self.check_strain, allow_none=True)
        if self.max_steps is not None:
            if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) or not 1 <= self.max_steps <= 10**10:
                raise ParameterError("max_steps", self.max_steps, "must be an integer in [1, 1e10]")
        _finite("wall_limit", self.wall_limit)
        if self.check_strain is not None and not self.check_strain < 0.1:
            raise ParameterError("check_strain", self.check_strain, "must be in (0, 0.1)")
        _finite("force_tol", self.force_tol)
        _finite("imperfection", self.imperfection, positive=False)
        if not 0 <= self.imperfection <= 0.01:
            raise ParameterError("imperfection", self.imperfection,
                                 "must be in [0, 0.01] (antisymmetric force in units of the force that bends a beam by its thickness)")
        _finite("fd_step", self.fd_step)
        if not 1e-9 <= self.fd_step <= 1e-3:
            raise ParameterError("fd_step", self.fd_step, "must be in [1e-9, 1e-3] (finite-difference step, in units of t)")
        _finite("kick", self.kick, positive=False)
        if not 1e-9 <= abs(self.kick) <= 0.01:
            raise ParameterError("kick", self.kick, "must be in [1e-9, 0.01] in size, either sign (step-off, in units of t)")
        if self.protocol not in PROTOCOLS:
            raise ParameterError("protocol", self.protocol, f"must be one of {', '.join(PROTOCOLS)}")

    def replace(self, **changes) -> "Protocol":
        return replace(self, **changes)

    @property
    def two_rates(self) -> bool:
        """Is the rate before contact set apart from the rate after it (``approach_rate_factor``)?"""
        return self.approach_rate_factor is not None

    @property
    def slow_window(self) -> bool:
        """Does the switch to the rate after contact wait for ``slow_from``?  Only where the two
        rates are set apart (``slow_from`` is refused for the quasi-static protocol)."""
        return self.slow_from is not None and self.two_rates


@dataclass(frozen=True)
class Scene:
    """Two clamped beams of thickness t < T, N segments each, centre lines D apart.

    Attributes
    ----------
    t, T
        in-plane thicknesses (units of L), 0 < t < T.
    N
        segments per beam, integer >= 2.
    D
        distance between the centre lines; must exceed (t + T)/2, else the
        beams overlap at the start.
    Ec
        contact modulus in units of E (Hertz contact stiffness); MODEL.md's
        limit is hard contact, Ec -> infinity.
    """

    t: float
    T: float
    N: int
    D: float
    Ec: float = 1.0e4
    protocol: Protocol = field(default_factory=Protocol)

    def __post_init__(self):
        _finite("t", self.t)
        _finite("T", self.T)
        if not self.t >= T_MIN:
            raise ParameterError("t", self.t, f"must be >= {T_MIN:g} (thickness in units of the beam length)")
        if not self.t < self.T:
            raise ParameterError("t", self.t, f"must be smaller than T = {self.T!r} (0 < t < T)")
        if not self.T < 0.5:
            raise ParameterError("T", self.T, "must be < 0.5 (thickness in units of the beam length)")
        if isinstance(self.N, bool) or not isinstance(self.N, int):
            if isinstance(self.N, float) and self.N.is_integer():
                object.__setattr__(self, "N", int(self.N))
            else:
                raise ParameterError("N", self.N, "must be an integer >= 2")
        if self.N < 2:
            raise ParameterError("N", self.N, "must be an integer >= 2")
        if self.N > N_MAX:
            raise ParameterError("N", self.N, f"must be <= {N_MAX}")
        _finite("D", self.D)
        if not self.D <= D_MAX:
            raise ParameterError("D", self.D, f"must be <= {D_MAX:g} (beam lengths: beams further apart never touch, "
                                 "and LAMMPS's box grows with D)")
        contact = 0.5 * (self.t + self.T)
        if not self.D > contact:
            raise ParameterError(
                "D", self.D, f"must be > (t + T)/2 = {contact:.6g}, otherwise the beams overlap at the start"
            )
        _finite("Ec", self.Ec)
        if not EC_RANGE[0] <= self.Ec <= EC_RANGE[1]:
            raise ParameterError("Ec", self.Ec, f"must be in [{EC_RANGE[0]:g}, {EC_RANGE[1]:g}] (contact modulus in units of E)")
        if not isinstance(self.protocol, Protocol):
            raise ParameterError("protocol", self.protocol, "must be a beadchain.Protocol")

    # ------------------------------------------------------------------
    def replace(self, **changes) -> "Scene":
        return replace(self, **changes)

    def with_protocol(self, **changes) -> "Scene":
        return replace(self, protocol=self.protocol.replace(**changes))

    def to_dict(self) -> dict:
        d = asdict(self)
        return d

    @property
    def imperfection_acts(self) -> bool:
        """Does the imperfection put any force on a node?  Its force c (2 y0) is zero on every
        free node at N = 2 (one free node per beam, at y0 = 0), and for imperfection 0."""
        return self.N > 2 and self.protocol.imperfection > 0.0

    def equivalent(self) -> "Scene":
        """This scene with the settings that cannot change its run set to one value, for the keys
        of saved runs and approach paths: an imperfection that puts no force on any node (N = 2;
        the input is the same for every value), so a check of the imperfection at N = 2 is the
        run itself, not a run of its own; a ``slow_from`` where one rate runs throughout; and a
        ``coast_rate_factor`` of the quasi-static protocol; and the default ``wall_limit`` (a
        budget only: a run either ends within it, with the result it has under any other, or
        raises), so that a search rerun with a larger budget after one ran out finds every run
        already finished."""
        out = self
        if self.protocol.wall_limit != Protocol.wall_limit:
            out = out.with_protocol(wall_limit=Protocol.wall_limit)
        if not self.imperfection_acts and self.protocol.imperfection != 0.0:
            out = out.with_protocol(imperfection=0.0)
        if self.protocol.slow_from is not None and not self.protocol.slow_window:
            out = out.with_protocol(slow_from=None)  # one rate throughout: nothing switches at slow_from
        if self.protocol.coast_rate_factor is not None and self.protocol.protocol != "dynamic":
            out = out.with_protocol(coast_rate_factor=None)  # strain steps: no rate to coast at
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        """The scene of :meth:`to_dict`; an unknown or missing key is a ParameterError."""
        from dataclasses import fields

        if not isinstance(d, dict):
            raise ParameterError("scene", d, "must be a dict (Scene.to_dict())")
        d = dict(d)
        proto = d.pop("protocol", None) or {}
        if not isinstance(proto, dict):
            raise ParameterError("protocol", proto, "must be a dict (Protocol fields)")
        for name, have, known in (("scene", d, cls), ("protocol", proto, Protocol)):
            names = {f.name for f in fields(known)} - ({"protocol"} if known is cls else set())
            extra = sorted(set(have) - names)
            if extra:
                raise ParameterError(name, extra, f"unknown key(s); the keys are {', '.join(sorted(names))}")
        missing = [k for k in ("t", "T", "N", "D") if k not in d]
        if missing:
            raise ParameterError("scene", sorted(d), f"lacks {', '.join(missing)}")
        return cls(protocol=Protocol(**proto), **d)
