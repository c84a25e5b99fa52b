"""Every D* verified on the case at hand: the checks that move a bracket's ends, and what to refine.

MODEL.md's D* is a limit: the push -> 0 (removed before it can bias the outcome),
quasi-static loading, and a vanishing *generic* imperfection (antisymmetric ones included:
the model is mirror-symmetric, and a run that rides the symmetric branch past the point
where it loses stability measures its own delay).  A search at finite settings gives a
bracket [lo thick, hi thin]; it brackets that limit only if both ends keep their outcomes
when each setting is moved toward it.  The checks, at both ends:

- ``push``: the push / 10, with the approach before contact / 4 where it ran faster than
  the rate after contact (never below that rate);
- ``rate``: the strain rate after contact / 4 (the approach before contact, shared by every
  D, is kept; quasi-static protocol: the strain step / 4);
- ``imperfection``: the antisymmetric imperfection / 10 (a run without one is checked
  with the default one instead);
- ``window``: where the rate after contact waits for ``slow_from`` (the approach rate goes on
  after contact up to that strain), the same run with that rate from first contact;
- ``early``: where thin-side runs are decided early (``decide_early``), the thin end run in
  full (the thick end is the same run either way: a run that ends thick was never decided
  early), so the check sees an early decision that the full run would not make.

If an end changes outcome, the settings are refined and the search continues there:

- ``push`` flipped: push / 10;
- ``rate`` flipped: rate / 4 (strain step / 4);
- ``imperfection`` flipped: in dynamics the outcome then depends on the size of the seed
  of the antisymmetric mode, which is the signature of a delayed departure from the
  symmetric branch (a passage that is too fast): rate / 4.  Quasi-statically it is the
  imperfection's own bias: imperfection / 10;
- ``window`` flipped: the rate after contact from first contact (no ``slow_from``);
- ``early`` flipped: runs in full.

A rate check that moves D* beyond the probe in dynamics (with an imperfection) is asked once
more whether the move is the rate's: both ends are run at the check's rate with the
imperfection / 10 as well (``rate+imperfection``, one round).  At a fixed imperfection, rate -> 0
tends to the quasi-static D* *of that imperfection*, whose bias grows as the passage slows;
the model's D* is that of a vanishing one, so both limits are taken together.  If both ends
keep their outcomes with rate / 4 and imperfection / 10 moved together, the rate check's flip
is the imperfection's bias, not the rate's: it is not refined, and the joint check's D*, inside
the bracket, counts in ``err`` like a held check's.  If the flipped end holds but the other end
flips under the joint move, both are refined together; if the flipped end flips again, the rate
alone is refined (as without this check).  The bias is real: at N = 62 (0.025, 0.03), T/t =
1.2, rate_factor 0.0003125 and imperfection 1e-4, the rate check (7.8e-5) turned the thick end
D = 0.0789919 thin, and at that rate with imperfection 1e-5 or 1e-6 it stays thick (its
snapping strain equal at both to 1e-9).  But in the regime benchmark (N = 4 and 62) the joint
check explained no flip: wherever it ran, the end the rate turned turned with it.

Where the rate is refined in dynamics, the refined search runs the approach rate on after
contact up to ``slow_from``, set from the rate check's runs (which ran at the refined rate, in
full): SLOW_WINDOW of the way from their contact strain to their earliest snap
(:func:`slow_from`), never later than an earlier level's, for N >= WINDOW_MIN_N.  The rate matters where the
symmetric state loses stability, just before the snap; the ``window`` check measures what
the fast stretch before it does to the case at hand.

Where an end flips, one probe run at that check's settings, ``tol`` / 2 beyond the mid-point
on the flipped side, tells whether the check moved D* by more than ``tol`` / 2 (then the
settings are refined) or not (then the check's D* is bracketed between the flipped end and
the probe).  A D* is ``converged`` when no check moves it by more than ``tol`` / 2, so that
its error stays below ``tol`` (half-width below tol / 2, plus at most tol / 2: checks that
each move D* by almost tol can add up, in opposite directions or the same, to more than
tol between the search's settings and the model's limit); its
error is measured there: the bracket's half-width plus the largest distance from the
mid-point to a checked setting's D* (half the width where the ends held, since that D*
then lies inside the same bracket; the far end of the probe's bracket where one flipped).
Where the push keeps moving the switch however small it gets (contact exactly at the thick
beam's buckling), the result is ``push-dependent``, reported with its trend (the D* of
every push tried), never with a small error.

Where the outcomes at one set of settings do not switch once with D (thick, thin, thick: the
push, removed at first contact while the thick beam is at its buckling, decides the outcome
instead of D), that set is kept as an unclean level and the search goes on with the push /
10 (and, after a second unclean set in a row, the rate / 4 as well); if the last settings
allowed are still unclean, the search ends with that error.  Measured at N = 4 (0.01, 0.1):
push 3e-4 gives thin, thick, thin at D = 0.15028, 0.15073, 0.1512 at rate_factor 0.08 and at
0.02; push 3e-5 gives thin at all three (D* = 0.14938 lies below them).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from ..errors import UncleanSwitchError
from ..model.scene import DEFAULT_IMPERFECTION, Protocol

CHECKS = ("push", "rate", "imperfection", "window", "early")
# the quasi-static protocol (a continuation: no push, rate or imperfection) checks its own numerics:
# the event tolerance (and so every strain step) / 4, Newton's force tolerance / 10, the Hessian's
# finite-difference step / 10, the step-off / 10, and the snap's damping x 2 and / 2.  The damping is
# part of the model's dynamics, not a numerical limit: a damping check that moves D* beyond the probe
# is reported (status 'damping-dependent'), not refined
QS_CHECKS = ("step", "newton", "fd", "kick", "damping x2", "damping /2")
# the order the quasi-static checks of an end go to the workers, longest first: the step check
# costs two to three runs, the Newton and difference-step checks a run each, the others start
# from the end's own record (the damping / 2 the longest of them: its snaps ring down slowest)
QS_COST = {"step": 0, "newton": 1, "fd": 1, "damping /2": 2, "kick": 3, "damping x2": 3}
QS_MEASURED_ONLY = ("damping x2", "damping /2")
QS_FACTORS = {"newton": ("force_tol", 10.0), "fd": ("fd_step", 10.0), "kick": ("kick", 10.0),
              "damping x2": ("damping_ratio", 0.5), "damping /2": ("damping_ratio", 2.0)}
PUSH_FACTOR = 10.0
RATE_FACTOR = 4.0
IMPERFECTION_FACTOR = 10.0
MAX_LEVELS = 6  # settings tried at most: the first and five refinements (N = 62 (0.025, 0.03) converges at the sixth)
PUSH_DEPENDENT_AFTER = 2  # push refinements after which a switch that still moves with it is push-dependent
# a flipped check is accepted if its D* lies within PROBE x tol of the mid-point; the bracket's
# half-width is below tol / 2, so a converged D*'s err (half-width + that distance) is below tol
PROBE = 0.5
# the rate after contact starts this fraction of the way from contact to the snap (slow_from);
# measured at N = 62 (0.02, 0.03), rate_factor 0.005, at the bracket ends D = 0.0735947 (thick)
# and 0.0736333 (thin): contact at 0.004116, snap of the thick end at 0.006594.  Both outcomes
# (and the thick end's snapping strain, within 3e-8) were those of the runs slow from contact
# for slow_from up to 0.0060 (76% of the way); at 0.0062 (84%) the thin end went thick
SLOW_WINDOW = 0.5
# ... and only for N >= 16: bench_rate_window (docs/methods.md) found
# the fast stretch harmless at N = 2, 16 and 62 up to half way, but at N = 4 (0.02, 0.025) even
# a quarter of the way turned an end's outcome (where runs are short, so little is saved)
WINDOW_MIN_N = 16


@dataclass(frozen=True)
class Check:
    """One end of a bracket run again with one setting moved toward the model's limit."""

    setting: str  # 'push', 'rate' or 'imperfection'
    value: float  # the setting's value in the check (rate: rate_factor, or rate if explicit; step: check_strain)
    D: float
    expected: str  # the end's outcome at the search's settings: 'thick' (lo) or 'thin' (hi)
    outcome: str
    level: int  # which settings (0: the first) the bracket was found with

    @property
    def held(self) -> bool:
        return self.outcome == self.expected

    def to_dict(self) -> dict:
        return dict(asdict(self), held=self.held)


JOINT = "rate+imperfection"  # the rate check's settings with the imperfection / 10 too (value: that imperfection)


def _rate_value(p: Protocol) -> Tuple[str, float]:
    if p.protocol == "quasistatic":
        return "check_strain", p.check_strain
    return ("rate", p.rate) if p.rate is not None else ("rate_factor", p.rate_factor)


def slow_from(runs: Sequence[dict], before: Optional[float] = None) -> Optional[float]:
    """Where a refined search's rate after contact should start, from runs at the bracket's ends
    at that rate or faster (``eps_contact``, ``eps_snap``; runs decided early, without a snap,
    are passed over): SLOW_WINDOW of the way from the latest contact to the earliest snap, and
    not after ``before`` (an earlier level's).  ``before`` where no run tells."""
    runs = [r for r in runs if r.get("eps_contact") is not None and r.get("eps_snap") is not None]
    if not runs:  # no snap seen (decided early, or unresolved)
        return before
    c, e = max(r["eps_contact"] for r in runs), min(r["eps_snap"] for r in runs)
    if not e > c:
        return before
    start = c + SLOW_WINDOW * (e - c)
    return start if before is None else min(start, before)


def _moved(p: Protocol, setting: str, check_strain: float) -> Protocol:
    """``p`` with one setting moved one step toward the model's limit: push / PUSH_FACTOR; the
    rate after contact / RATE_FACTOR with the approach before it kept (the approach path is
    shared; the snap, after contact, is where the rate matters), or the quasi-static strain
    step / RATE_FACTOR; the imperfection / IMPERFECTION_FACTOR, or the default one for a
    symmetric run.  ``check_strain`` is the strain step ``p`` resolves to (scene-dependent).

    A smaller push also slows the approach / RATE_FACTOR, down to the rate after contact (where
    a rate refinement had kept it faster): the push is what makes the thick beam leave its
    straight state, and with a tiny push a fast approach delays that buckling past contact.
    (Slowing it all the way to the rate after contact cost up to 2.8x at N = 62, where the rate
    had been refined to 0.00125, for checks whose push never needed it.)  Measured at N = 4
    (0.0125, 0.0175), rate_factor 0.005: with the approach at 0.08, D* went 0.035707 (push
    3e-5), 0.035720 (3e-7), and at 3e-8 the outcomes no longer switched once with D; with the
    approach at 0.02 or 0.005 it is 0.035707 at every push from 3e-5 to 3e-8 (contact strain
    0.00097 at approach 0.08 against 0.00068 at 0.005, push 3e-5)."""
    if setting == "step":
        return p.replace(check_strain=(p.check_strain or check_strain) / RATE_FACTOR)
    if setting in QS_FACTORS:
        name, factor = QS_FACTORS[setting]
        return p.replace(**{name: getattr(p, name) / factor})
    if setting == "push":
        if p.approach_rate_factor is None or p.rate is not None:  # the approach runs at the rate after contact
            return p.replace(push=p.push / PUSH_FACTOR, approach_rate_factor=None)
        slower = p.approach_rate_factor / RATE_FACTOR
        return p.replace(push=p.push / PUSH_FACTOR, approach_rate_factor=None if slower <= p.rate_factor else slower)
    if setting == "window":
        return p.replace(slow_from=None)
    if setting == "early":
        return p.replace(decide_early=False)
    if setting == "rate":
        if p.protocol == "quasistatic":
            return p.replace(check_strain=(p.check_strain or check_strain) / RATE_FACTOR)
        if p.rate is not None:
            return p.replace(rate=p.rate / RATE_FACTOR)
        return p.replace(rate_factor=p.rate_factor / RATE_FACTOR,
                         approach_rate_factor=p.approach_rate_factor if p.approach_rate_factor is not None else p.rate_factor)
    return p.replace(imperfection=p.imperfection / IMPERFECTION_FACTOR if p.imperfection > 0 else DEFAULT_IMPERFECTION)


def variants(p: Protocol, check_strain: float) -> List[Tuple[str, float, Protocol]]:
    """The checked settings of protocol ``p``: (setting, value, protocol), one per CHECKS entry
    that applies (``window`` only where the rate switch waits for slow_from); the value is the
    moved setting's (rate: rate_factor, or rate if explicit; quasi-static: check_strain;
    window: the slow_from checked against, the run's own)."""
    out = []
    if p.protocol == "quasistatic":
        for name in QS_CHECKS:
            q = _moved(p, name, check_strain)
            key = "check_strain" if name == "step" else QS_FACTORS[name][0]
            out.append((name, getattr(q, key), q))
        return out
    for name in CHECKS:
        if name == "window":
            if p.slow_window:
                out.append((name, p.slow_from, _moved(p, name, check_strain)))
            continue
        if name == "early":
            if p.decide_early:
                out.append((name, 0.0, _moved(p, name, check_strain)))
            continue
        q = _moved(p, name, check_strain)
        key = {"push": "push", "imperfection": "imperfection"}.get(name) or _rate_value(q)[0]
        out.append((name, getattr(q, key), q))
    return out


def refine(p: Protocol, flipped: Sequence[str], check_strain: float) -> Protocol:
    """The settings to continue the search with, given the checks whose ends flipped.

    A flipped imperfection check moves the imperfection where the run had none or is
    quasi-static; in dynamics it means the departure from the symmetric branch is delayed,
    so it slows the rate instead."""
    if p.protocol == "quasistatic":
        for setting in QS_CHECKS:
            if setting in flipped and setting not in QS_MEASURED_ONLY:
                p = _moved(p, setting, check_strain)
        return p
    moves = []
    if "push" in flipped:
        moves.append("push")
    if "rate" in flipped or ("imperfection" in flipped and p.protocol != "quasistatic" and p.imperfection > 0):
        moves.append("rate")
    if "imperfection" in flipped and (p.imperfection == 0 or p.protocol == "quasistatic"):
        moves.append("imperfection")
    if "window" in flipped:
        moves.append("window")
    early = p.decide_early and "early" not in flipped
    for setting in moves:
        p = _moved(p, setting, check_strain)
    return p.replace(decide_early=early)


@dataclass
class Level:
    """One set of settings, the bracket the search found with it, and its checks."""

    protocol: Protocol
    lo: float
    hi: float
    checks: List[Check] = field(default_factory=list)
    # for each check with a flipped end: where that check's own D* lies, found by one probe
    # run PROBE x tol beyond the mid-point on the flipped side: (lo, hi) when the probe brackets
    # it (a shift of at most PROBE x tol), or (probe, None) / (None, probe) when it lies beyond
    shifted: Dict[str, Tuple[Optional[float], Optional[float]]] = field(default_factory=dict)
    # the search at these settings found no single thick -> thin switch (lo, hi are NaN): why
    unclean: Optional[str] = None
    # flipped checks whose flip the joint check explained (both ends held under it): 'rate'
    explained: List[str] = field(default_factory=list)
    # the joint check held where the rate check flipped, not at the other end: refine both
    joint: bool = False

    @property
    def dstar(self) -> float:
        return 0.5 * (self.lo + self.hi)

    @property
    def flipped(self) -> List[str]:
        return sorted({c.setting for c in self.checks if not c.held})

    def big(self, setting: str) -> bool:
        """Did this check move D* by more than the probe distance (PROBE x tol)?"""
        return None in self.shifted[setting]

    def shift(self, setting: str) -> float:
        """The check's shift of D*: its bracket's mid-point minus this level's; where the probe
        did not bracket it, the probe's distance, a lower bound (with its sign)."""
        lo, hi = self.shifted[setting]
        if lo is None or hi is None:
            return (lo if hi is None else hi) - self.dstar
        return 0.5 * (lo + hi) - self.dstar

    def hidden(self) -> float:
        """The largest distance from this level's mid-point to a checked setting's D*: half the
        width for a check whose ends held (its D* is inside the same bracket), the far end of
        the probe's bracket for one whose end flipped."""
        out = 0.5 * (self.hi - self.lo)
        for name, (lo, hi) in self.shifted.items():
            if name in self.explained:  # the joint check held at both ends: its D* is in the bracket
                continue
            if lo is None or hi is None:
                return math.inf
            out = max(out, abs(lo - self.dstar), abs(hi - self.dstar))
        return out

    def to_dict(self) -> dict:
        if self.unclean is not None:
            return dict(protocol=asdict(self.protocol), lo=None, hi=None, dstar=None, flipped=[], shifts={},
                        unclean=self.unclean)
        return dict(protocol=asdict(self.protocol), lo=self.lo, hi=self.hi, dstar=self.dstar, flipped=self.flipped,
                    shifts={k: dict(lo=v[0], hi=v[1], shift=self.shift(k), beyond_tol=self.big(k))
                            for k, v in self.shifted.items()},
                    explained_by_joint_check=list(self.explained), joint_refined=self.joint)


@dataclass
class Verdict:
    status: str  # 'converged', 'push-dependent', 'not-converged' or 'unchecked'
    levels: List[Level]
    err: float
    note: str

    @property
    def final(self) -> Level:
        return self.levels[-1]

    @property
    def checks(self) -> List[Check]:
        return [c for lv in self.levels for c in lv.checks]


SearchFn = Callable[[Protocol, float, float, Dict[float, dict]], Tuple[float, float]]
RunFn = Callable[[Sequence[Tuple[Protocol, float]]], List[dict]]


def converge(search: SearchFn, run: RunFn, protocol: Protocol, guess: float, spread: float, check_strain: float,
             tol: float = 1e-4, verify: bool = True, max_levels: int = MAX_LEVELS, N: int = 0,
             progress: Optional[Callable[[dict], None]] = None) -> Verdict:
    """Search, check both ends, measure the shift of any check that flipped an end, and refine
    and search again while a shift exceeds ``PROBE`` x ``tol``.

    ``search(protocol, guess, spread, seed)`` returns a bracket (lo thick, hi thin) at those
    settings, starting from the runs in ``seed`` (distance -> result) when there are any;
    ``run([(protocol, D), ...])`` runs scenes (several at once) and returns their results.
    ``N`` (the beams' segments) decides whether a refined rate may start after contact
    (WINDOW_MIN_N).
    """
    levels: List[Level] = []
    seed: Dict[float, dict] = {}
    p = protocol
    for level in range(max_levels):
        try:
            lo, hi = search(p, guess, spread, seed)
        except UncleanSwitchError as exc:
            # (a continuation has no push to refine: its outcomes are the push -> 0 limit's already)
            if not verify or level == max_levels - 1 or p.protocol == "quasistatic":
                if levels:
                    raise UncleanSwitchError(f"{exc}, after settings {'; '.join(_describe(lv.protocol) for lv in levels)}"
                                             f"; and at {_describe(p)}") from None
                raise
            levels.append(Level(p, math.nan, math.nan, unclean=str(exc)))
            if progress is not None:
                progress(dict(phase=f"unclean switch at {_describe(p)}: push / {PUSH_FACTOR:g}", level=level, lo=None, hi=None))
            again = len(levels) >= 2 and levels[-2].unclean is not None
            p = refine(p, ["push", "rate"] if again else ["push"], check_strain)
            seed = {}
            continue
        lv = Level(p, lo, hi)
        levels.append(lv)
        w = hi - lo
        if not verify:
            return Verdict("unchecked", levels, 0.5 * w,
                           f"bracket half-width {0.5 * w:.1e}; NOT verified (checks switched off)")
        checked = variants(p, check_strain)
        # (the early check's thick end is the search's own run: a run that ends thick was never
        # decided early, so it is the full run)
        jobs = [(name, value, p if name == "early" and expected == "thick" else q, D, expected)
                for name, value, q in checked for D, expected in ((lo, "thick"), (hi, "thin"))]
        if progress is not None:
            progress(dict(phase="check", level=level, lo=lo, hi=hi, runs=len(jobs)))
        # the rate checks (slower) and the full runs of the early check are the longest: they go to
        # the workers first, so the shorter checks fill in beside them (the order changes no result);
        # the thin side's before the thick side's, and the quasi-static ones longest first (QS_COST)
        order = sorted(range(len(jobs)), key=lambda i: (jobs[i][0] not in ("rate", "early"), jobs[i][4] != "thin",
                                                        QS_COST.get(jobs[i][0], 0)))
        results = [None] * len(jobs)
        for i, r in zip(order, run([(jobs[i][2], jobs[i][3]) for i in order])):
            results[i] = r
        known: Dict[str, Dict[float, dict]] = {}
        for (name, value, _, D, expected), r in zip(jobs, results):
            lv.checks.append(Check(name, float(value), float(D), expected, r["outcome"], level))
            known.setdefault(name, {})[float(D)] = r
        # how far did a flipped check move D*?  One probe run, PROBE x tol beyond the mid-point on
        # the flipped side, tells whether by more than that (refine) or not (and bounds the shift)
        probes = []
        for name, value, q in checked:
            if name not in lv.flipped:
                continue
            lo_held = known[name][lo]["outcome"] == "thick"
            hi_held = known[name][hi]["outcome"] == "thin"
            if lo_held == hi_held:  # both ends flipped: not one shift of the switch; refine
                lv.shifted[name] = (None, lv.dstar) if known[name][lo]["outcome"] == "thin" else (lv.dstar, None)
                continue
            probes.append((name, value, q, lv.dstar + PROBE * tol if lo_held else lv.dstar - PROBE * tol, lo_held))
        if probes:
            if progress is not None:
                progress(dict(phase="probe of " + ", ".join(pr[0] for pr in probes), level=level, lo=lo, hi=hi))
            for (name, value, _, P, up), r in zip(probes, run([(q, P) for _, _, q, P, _ in probes])):
                known[name][float(P)] = r
                lv.checks.append(Check(name, float(value), float(P), "thin" if up else "thick", r["outcome"], level))
                if up:  # D*_q above hi: bracketed by (hi, P) if P is thin
                    lv.shifted[name] = (hi, P) if r["outcome"] == "thin" else (P, None)
                else:  # D*_q below lo: bracketed by (P, lo) if P is thick
                    lv.shifted[name] = (P, lo) if r["outcome"] == "thick" else (None, P)
        # a rate check that moved D* beyond the probe: both ends again at its rate with the
        # imperfection / 10 as well (one round): is the flip the rate's or the imperfection's bias?
        joint = None
        if "rate" in lv.shifted and lv.big("rate") and p.protocol == "dynamic" and p.imperfection > 0:
            joint = _moved({name: q for name, _, q in checked}["rate"], "imperfection", check_strain)
            ends = {lo: "thick", hi: "thin"}
            if progress is not None:
                progress(dict(phase=f"check of {JOINT}", level=level, lo=lo, hi=hi, runs=2))
            for D, r in zip(ends, run([(joint, D) for D in ends])):
                known.setdefault(JOINT, {})[float(D)] = r
                lv.checks.append(Check(JOINT, float(joint.imperfection), float(D), ends[D], r["outcome"], level))
            held = {D: known[JOINT][D]["outcome"] == ends[D] for D in ends}
            if all(held.values()):
                lv.explained.append("rate")  # the rate check's flip is the imperfection's bias
            elif all(held[D] for D in ends if known["rate"][D]["outcome"] != ends[D]):
                lv.joint = True  # the end the rate turned holds with both moved, the other does not
        big = [name for name in lv.flipped if name in lv.shifted and lv.big(name) and name not in lv.explained]
        damped = [name for name in big if name in QS_MEASURED_ONLY]
        if damped:
            return Verdict("damping-dependent", levels, math.inf,
                           "DAMPING-DEPENDENT: the snap's damping moved D* beyond the probe ("
                           + ", ".join(f"{k} {lv.shift(k):+.1e}" for k in damped)
                           + "); the outcome near D* depends on the dynamics of the snap, not only on the path")
        if not big:
            err = 0.5 * w + lv.hidden()
            measured = "; ".join(
                (f"{k} flipped an end, but with the imperfection / {IMPERFECTION_FACTOR:g} as well both ends held "
                 f"(the imperfection's bias at the slower rate, not the rate's)") if k in lv.explained else
                (f"{k} moved D* by {lv.shift(k):+.1e} (bracket [{lv.shifted[k][0]:.6g}, {lv.shifted[k][1]:.6g}])")
                for k in lv.shifted) or "no end flipped"
            return Verdict("converged", levels, err,
                           f"bracket half-width {0.5 * w:.1e} + largest distance to a checked setting's D* "
                           f"{lv.hidden():.1e} ({measured}), with "
                           + (f"the strain step / {RATE_FACTOR:g}, Newton's tolerance / 10, the Hessian's "
                              f"difference step / 10, the step-off / 10, the snap's damping x 2 and / 2"
                              if p.protocol == "quasistatic" else
                              f"push / {PUSH_FACTOR:g}, rate / {RATE_FACTOR:g}, imperfection {checked[2][1]:.2g}")
                           + (f", the rate from contact (not from eps = {p.slow_from:.4g})" if p.slow_window else "")
                           + (", the thin end in full (no early decision)" if p.decide_early else "")
                           + ", measured on this case" + _floor_note(known))
        q = refine(p, big, check_strain)
        if lv.joint:  # the joint move, not the rate's alone, is what moved an end: both are refined
            q = _moved(q, "imperfection", check_strain)
        if (N >= WINDOW_MIN_N and q.protocol == "dynamic" and q.two_rates and _rate_value(q) != _rate_value(p)
                and "window" not in big):
            # the rate was refined: the approach rate goes on after contact up to a strain set
            # from the snaps seen at the bracket's ends, at the refined rate (the rate check's) and
            # at this level's (a faster rate snaps later); these runs are known (no new run)
            q = q.replace(slow_from=slow_from(list(known["rate"].values()) + run([(p, lo), (p, hi)]), p.slow_from))
        # the refined settings' runs are known where they equal one check's settings
        match = [name for name, _, qq in checked + [(JOINT, None, joint)] if qq == q and name in known]
        seed = dict(known[match[0]]) if match else {}
        guess = lv.dstar + max((lv.shift(k) for k in big), key=abs)  # at or beyond the probe
        spread = min(0.1, max(4.0 * w / guess, 2e-3))
        p = q
    clean = [lv for lv in levels if lv.unclean is None]
    last = levels[-1]
    pushes = [lv.protocol.push for lv in clean]
    n_push = sum(1 for a, b in zip(pushes, pushes[1:]) if b < a)
    trend = ", ".join(f"push {lv.protocol.push:.1e}: D* {lv.dstar:.6g}" if lv.unclean is None else
                      f"push {lv.protocol.push:.1e}: no clean switch" for lv in levels)
    spread_d = max(lv.dstar for lv in clean) - min(lv.dstar for lv in clean)
    beyond = max((abs(last.shift(k)) for k in last.shifted), default=0.0)
    err = spread_d + beyond + 0.5 * (last.hi - last.lo)  # a measured spread, not a converged error
    if "push" in last.shifted and last.big("push") and n_push >= PUSH_DEPENDENT_AFTER:
        return Verdict("push-dependent", levels, err,
                       f"PUSH-DEPENDENT: the switch kept moving as the push fell ({trend}; the next push / "
                       f"{PUSH_FACTOR:g} moved it by more than {last.shift('push'):+.1e}); the model's D* here is the "
                       "push -> 0 limit, which these runs do not reach")
    return Verdict("not-converged", levels, err,
                   f"NOT CONVERGED after {len(levels)} settings: checks still move D* by more than {PROBE * tol:g} ("
                   + ", ".join(f"{k} {'beyond ' if last.big(k) else ''}{last.shift(k):+.1e}" for k in last.shifted)
                   + "); D* by settings: "
                   + "; ".join(f"{_describe(lv.protocol)}: " + (f"{lv.dstar:.6g}" if lv.unclean is None else "no clean switch")
                               for lv in levels))


def _floor_note(known: Dict[str, Dict[float, dict]]) -> str:
    """Where the Newton check's runs met the round-off of LAMMPS's forces (their equilibria were
    accepted there, above the tolerance asked for), that check tightened less than ten times."""
    floored = [D for D, r in known.get("newton", {}).items() if (r.get("diagnostics") or {}).get("floored")]
    if not floored:
        return ""
    return ("; at the Newton check's tolerance LAMMPS's forces reached their round-off at "
            + ", ".join(f"D = {D:.6g}" for D in sorted(floored))
            + " (equilibria and implicit stages accepted there: that check tightened Newton only down to the round-off)")


def _describe(p: Protocol) -> str:
    name, value = _rate_value(p)
    if p.protocol == "quasistatic":
        return (f"check_strain {value if value is not None else 'default'}, force_tol {p.force_tol:.1e}, "
                f"fd_step {p.fd_step:.1e}, kick {p.kick:.1e}")
    return (f"push {p.push:.1e}, {name} {value if value is not None else 'default'}, imperfection {p.imperfection:.1e}"
            + (f", rate from eps = {p.slow_from:.4g}" if p.slow_window else ""))
