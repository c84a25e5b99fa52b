"""The outcome criterion in Python, the same rule the LAMMPS input applies.

A beam counts as flipped once its mean deflection is past half the mean
deflection of a freely buckled beam at that strain, sqrt(eps - eps_b)/pi,
with eps - eps_b floored at a tenth of eps_b, on the side opposite to where
it started (thin starts at +x, thick at -x).  State codes: 0 undecided,
1 thick snapped, 2 thin snapped, 3 apart.  Used to re-derive a run's outcome
from its trajectory (beadchain.analysis.trajectory), independently of LAMMPS's variables.
"""
from __future__ import annotations

import numpy as np


def threshold(eps, eb: float, floor: float):
    excess = np.asarray(eps, dtype=float) - eb
    return 0.5 * np.sqrt(np.where(excess > floor, excess, floor)) / np.pi


def state(eps, dthin, dthick, num: dict):
    """State code per sample (arrays), from the thresholds of the run's numerics."""
    dthin = np.asarray(dthin, dtype=float)
    dthick = np.asarray(dthick, dtype=float)
    return code(dthin, dthick, threshold(eps, num["eb_thin"], num["floor_thin"]),
                threshold(eps, num["eb_thick"], num["floor_thick"]))


def code(dthin, dthick, thin_threshold, thick_threshold):
    """The state code from the deflections and the thresholds at their strain (arrays, or one
    sample as numbers: a snap's, whose strain and so thresholds stay put)."""
    thick_flipped = dthick > thick_threshold
    thin_flipped = dthin < -thin_threshold
    both = thin_flipped & thick_flipped
    return np.where(both, 3, np.where(thin_flipped & (dthick < 0), 2, np.where(thick_flipped & (dthin > 0), 1, 0)))
