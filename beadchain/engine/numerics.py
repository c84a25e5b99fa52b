"""Turning a scene's protocol into concrete numbers: rate, damping, timestep, budgets.

The timestep comes from the stiffest mode of the scene: the highest stretching
and bending frequencies of either chain (computed from the discrete chain, see
:mod:`beadchain.model.theory`) and the Hertz contact between a thin and a thick bead
at the overlap an upper estimate of the contact force gives.  dt = dt_factor *
2 / omega_max (velocity Verlet is stable below 2 / omega_max).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Optional

from ..model import theory
from ..errors import ParameterError
from ..model.scene import QS_CHECK_STRAIN, Scene


@dataclass(frozen=True)
class Numerics:
    rate: float  # after first contact
    approach_rate: float  # before it
    coast_rate: Optional[float]  # of the approach path between coast_from and coast_to (None: no coast)
    coast_from: Optional[float]
    coast_to: Optional[float]
    coast_settled: Optional[float]  # from here on the path's states are started from again
    gamma: float
    dt: float
    dt_factor: float
    dt_limit: str  # which mode sets the timestep
    omega_max: dict  # {"stretching": .., "bending": .., "contact": ..}
    omega1_thin: float
    eps_max: float
    check_strain: float
    check_every: int  # steps between checks before contact (at approach_rate)
    check_every_after: int  # after contact (at rate)
    frame_every: int  # steps between the frames of a requested dump (at approach_rate), by default
    max_steps: int
    wall_limit: float
    ke_max: float
    eb_thin: float
    eb_thick: float
    floor_thin: float
    floor_thick: float
    push_thin: float  # per free node
    push_thick: float
    imp_thin: float  # antisymmetric force per free node at y = +-1/2: imperfection * F_1(tau)
    imp_thick: float
    protocol: str
    est_steps: int  # steps to the expected snap strain 1.2 xi_N (t+T)^2 (or eps_max)
    est_seconds: float  # from the measured cost per step on one core (see COST_PER_STEP)

    def to_dict(self) -> dict:
        return asdict(self)

    def cost_summary(self) -> str:
        return (f"dt = {self.dt:.3g} (limited by {self.dt_limit}), about {self.est_steps:.3g} steps to the "
                f"expected snap, about {self.est_seconds:.3g} s on one core")


# a check (fix print of a sample, fix halt on the outcome and on a blow-up) parses the input's nested
# outcome variables: about 170 us at N = 2 and 4, some 100 MD steps of a small chain.  A floor of 400
# steps keeps them a small part of a small chain's run time (bench_check_interval, docs/methods.md: the
# same outcomes and eps_c, median run time 0.68x at N = 2, 0.80x at N = 4, 1.01x at N = 62); the
# checks only look at the run
MIN_CHECK_STEPS = 400
# a dump's frames (beadchain inspect, the snap shapes) keep the spacing the checks had before that
# floor (the check strain, down to 100 steps), so a trajectory resolves a snap as it did
MIN_FRAME_STEPS = 100
MAX_RUN_STEPS = 1e10  # beyond this a run takes days, and LAMMPS's step counters overflow its inputs
# wall seconds per MD step, c0 + c1 * atoms, measured on one core here (N = 2: 10 atoms,
# about 1.5 us; N = 62: 130 atoms, about 10.5 us)
COST_PER_STEP = (0.8e-6, 0.075e-6)
RATE_FACTOR_MAX = 1.0  # the fastest loading accepted, in rate_factor units
# quasi-static: the largest strain step, in units of check_strain after contact.  1600 against 400 before
# (benchmarks/continuation/max_step.py): the same outcome at all 82 runs at D* -+ 2e-5 of the 41 regime
# pairs, the same kinds of event at 78 and at all 82 once a re-snap at the next strain step is merged
# (as glide_check.py merges them); N = 2 runs a median 0.73x the wall, N = 4 and 62 0.97x and 0.99x
QS_MAX_STEP = 1600
QS_LARGEST_STEP = 0.1  # ... at most this x xi_N (t + T)^2: a larger step jumps between branches
QS_CHECK_STRAIN_MAX = QS_LARGEST_STEP / QS_MAX_STEP  # so check_strain at most this x xi_N (t + T)^2


def qs_strain_scale(t: float, T: float, N: int) -> float:
    """The strain scale of a pair's collective path, xi_N (t + T)^2: the Bellini truss's pitchfork
    strain (MODEL.md), of the order of the snapping strains; the quasi-static protocol's strain
    tolerance and steps are fractions of it."""
    return theory.xi(N) * (t + T) ** 2


def qs_check_strain(t: float, T: float, N: int) -> float:
    """The quasi-static protocol's default check_strain: QS_CHECK_STRAIN x xi_N (t + T)^2."""
    return QS_CHECK_STRAIN * qs_strain_scale(t, T, N)


def rate_unit(t: float, N: int) -> float:
    """The strain rate of rate_factor 1: the thin beam's buckling strain per radian of its
    slowest bending oscillation, eps_b(t) * omega_1(t)."""
    return theory.buckling_strain(t, N) * float(theory.bending_omegas(t, N)[0])


# The coast (Protocol.coast_rate_factor): the shared approach path crosses, faster, the stretch
# where the thin beam has long buckled and the thick beam is still far below its buckling
# strain, from COAST_FROM eps_b(t) to COAST_TO eps_b(T) less the settling strain.  Back at the
# approach rate, the lag the faster rate left decays with the damping: the amplitude of every
# mode falls as exp(-gamma t / 2), an e-fold per approach_rate * 2 / gamma of strain, and the
# path's states are started from again after COAST_SETTLE e-folds (at most exp(-COAST_SETTLE)
# of the lag is left).  Measured against the plain path (bench_coast, docs/methods.md).
COAST_FROM = 4.0
COAST_TO = 0.85
COAST_SETTLE = 20.0


def coast_window(approach_rate: float, coast_rate: Optional[float], gamma: float, eb_thin: float,
                 eb_thick: float) -> tuple:
    """(coast_rate, coast_from, coast_to, coast_settled), or four None where there is no coast:
    none asked for, none faster than the approach, no damping to settle it, or no room."""
    if coast_rate is None or not coast_rate > approach_rate or not gamma > 0:
        return None, None, None, None
    settle = COAST_SETTLE * approach_rate * 2.0 / gamma
    start, settled = COAST_FROM * eb_thin, COAST_TO * eb_thick
    stop = settled - settle
    if not stop > start:
        return None, None, None, None
    return coast_rate, start, stop, settled


def default_eps_max(scene: Scene) -> float:
    x = 3.0 * theory.xi(scene.N) * (scene.t + scene.T) ** 2
    return min(0.5, max(0.05, x))


def resolve(scene: Scene) -> Numerics:
    p = scene.protocol
    t, T, N = scene.t, scene.T, scene.N
    om_thin = theory.bending_omegas(t, N)
    omega1 = float(om_thin[0])
    eb_thin = theory.buckling_strain(t, N)
    eb_thick = theory.buckling_strain(T, N)

    rate = p.rate if p.rate is not None else p.rate_factor * rate_unit(t, N)
    approach_rate = rate if p.approach_rate_factor is None else p.approach_rate_factor * rate_unit(t, N)
    fastest = RATE_FACTOR_MAX * rate_unit(t, N)
    for name, value, r in (("rate", p.rate, rate), ("rate_factor", p.rate_factor, rate),
                           ("approach_rate_factor", p.approach_rate_factor, approach_rate)):
        if value is not None and p.protocol == "dynamic" and not r <= fastest * (1 + 1e-12):
            raise ParameterError(name, value, f"too fast for this scene: the strain rate may be at most {fastest:.3g} "
                                 f"(rate_factor {RATE_FACTOR_MAX:g}: the thin beam's buckling strain per radian of its "
                                 "slowest oscillation); faster, the loading is nowhere near the quasi-static one of "
                                 "MODEL.md")
    gamma = p.gamma if p.gamma is not None else 2.0 * p.damping_ratio * omega1
    coast = (None,) * 4
    if p.protocol == "dynamic" and p.coast_rate_factor is not None:
        coast = coast_window(approach_rate, p.coast_rate_factor * rate_unit(t, N), gamma, eb_thin, eb_thick)

    omegas = {
        "stretching": theory.stretch_omega_max(T, N),
        "bending": float(theory.bending_omegas(T, N)[-1]),
        "contact": theory.contact_omega(t, T, N, scene.Ec, theory.expected_contact_force(T)),
    }
    limit = max(omegas, key=omegas.get)
    omega_max = omegas[limit]
    # damping adds nothing to the Verlet limit for gamma*dt << 1; guard the overdamped case
    dt = p.dt_factor * 2.0 / omega_max
    if gamma > 0:
        dt = min(dt, p.dt_factor * 2.0 / gamma)
        if p.dt_factor * 2.0 / gamma < p.dt_factor * 2.0 / omega_max:
            limit = "damping"

    eps_max = p.eps_max if p.eps_max is not None else default_eps_max(scene)
    qs_scale = qs_strain_scale(t, T, N)
    if p.check_strain is not None:
        check_strain = p.check_strain
        if p.protocol == "quasistatic" and not check_strain <= QS_CHECK_STRAIN_MAX * qs_scale:
            # the largest strain step is QS_MAX_STEP x this: it must stay well inside the
            # branches' curvature, or a step jumps between branches
            raise ParameterError("check_strain", check_strain, f"quasi-static: must be at most {QS_CHECK_STRAIN_MAX:g} x "
                                 f"xi_N (t + T)^2 = {QS_CHECK_STRAIN_MAX * qs_scale:.3g} (the strain to which "
                                 f"events are located; the largest step is {QS_MAX_STEP} x it)")
        if p.protocol == "dynamic" and not check_strain <= eb_thin / 10.0:
            raise ParameterError("check_strain", check_strain, f"dynamic: must be at most eps_b(t) / 10 = {eb_thin / 10:.3g} "
                                 "(the strain between the run's checks of its outcome)")
    else:
        check_strain = qs_check_strain(t, T, N) if p.protocol == "quasistatic" else eb_thin / 200.0
    # checks at least MIN_CHECK_STEPS steps apart unless the user asked for a finer check_strain
    def checks(r, floor=MIN_CHECK_STEPS):
        every = max(1, int(round(check_strain / (r * dt))))
        return max(floor, every) if p.check_strain is None else every

    check_every, check_every_after = checks(approach_rate), checks(rate)
    steps_needed = eps_max / (min(rate, approach_rate) * dt)
    if not steps_needed <= MAX_RUN_STEPS:
        if limit == "damping":  # the timestep is the damping's: it is the damping that is too strong
            name, value = ("gamma", p.gamma) if p.gamma is not None else ("damping_ratio", p.damping_ratio)
            raise ParameterError(name, value, f"too strong: its timestep dt = {dt:.3g} would take {steps_needed:.3g} "
                                              f"MD steps to reach eps_max = {eps_max:.3g} (at most {MAX_RUN_STEPS:.0e}); "
                                              "lower it")
        name, value = ("rate", p.rate) if p.rate is not None else ("rate_factor", p.rate_factor)
        raise ParameterError(name, value, f"too slow: reaching eps_max = {eps_max:.3g} would take {steps_needed:.3g} "
                                          f"MD steps of dt = {dt:.3g} (at most {MAX_RUN_STEPS:.0e}); raise it")
    needed = int(math.ceil(steps_needed))
    max_steps = p.max_steps if p.max_steps is not None else int(needed * 1.1) + check_every
    # kinetic energy can never exceed the work done by the drivers, which is below
    # the energy of both beams compressed straight to eps_max: (t + T) eps_max^2 / 2
    ke_max = 10.0 * 0.5 * (t + T) * eps_max**2
    eps_est = min(eps_max, 1.2 * theory.xi(N) * (t + T) ** 2)
    eps_c_est = min(eps_est, theory.buckling_strain(T, N))
    est_steps = int((eps_c_est / approach_rate + (eps_est - eps_c_est) / rate) / dt)

    return Numerics(
        rate=rate,
        approach_rate=approach_rate,
        coast_rate=coast[0],
        coast_from=coast[1],
        coast_to=coast[2],
        coast_settled=coast[3],
        gamma=gamma,
        dt=dt,
        dt_factor=p.dt_factor,
        dt_limit=limit,
        omega_max=omegas,
        omega1_thin=omega1,
        eps_max=eps_max,
        check_strain=check_strain,
        check_every=check_every,
        check_every_after=check_every_after,
        frame_every=checks(approach_rate, MIN_FRAME_STEPS),
        max_steps=max_steps,
        wall_limit=p.wall_limit,
        ke_max=ke_max,
        eb_thin=eb_thin,
        eb_thick=eb_thick,
        floor_thin=0.1 * eb_thin,
        floor_thick=0.1 * eb_thick,
        push_thin=theory.push_per_node(t, N, p.push * t),
        push_thick=theory.push_per_node(T, N, p.push * T),
        imp_thin=theory.push_per_node(t, N, p.imperfection * t),
        imp_thick=theory.push_per_node(T, N, p.imperfection * T),
        protocol=p.protocol,
        est_steps=est_steps,
        est_seconds=est_steps * (COST_PER_STEP[0] + COST_PER_STEP[1] * 2 * (N + 3)),
    )

