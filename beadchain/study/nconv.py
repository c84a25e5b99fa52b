"""lambda_N = D*/(t + T) against the number of segments, and its extrapolation to N -> infinity.

The chain's discretisation error is a power series in 1/N.  The extrapolation fits
lambda_N = lambda_inf + a / N^p for p = 1 and p = 2 (weighted by each D*'s err) over the
largest N measured, and reports both: the spread between them is part of the uncertainty
(a single model's standard error would hide which power the data follow).
"""
from __future__ import annotations

from typing import Dict, Sequence

import numpy as np

from ..errors import ParameterError


def fit_power(Ns: Sequence[int], lams: Sequence[float], errs: Sequence[float], p: int) -> dict:
    """Weighted least squares lambda_N = lambda_inf + a N^-p; se from the weighted residuals
    (scaled by sqrt(chi2_red) when above 1, never below the errs' own)."""
    N = np.asarray(Ns, float)
    y = np.asarray(lams, float)
    e = np.asarray(errs, float)
    if len(N) < 2:
        raise ParameterError("N", list(Ns), "needs at least two values of N to extrapolate")
    if np.any(~np.isfinite(e)) or np.any(e <= 0):
        raise ParameterError("err", list(errs), "must be positive and finite for a weighted fit")
    A = np.column_stack([np.ones_like(N), N ** -float(p)])
    w = 1.0 / e
    coef, *_ = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)
    cov = np.linalg.inv((A * w[:, None]).T @ (A * w[:, None]))
    dof = len(N) - 2
    resid = (y - A @ coef) / e
    chi2_red = float(resid @ resid / dof) if dof > 0 else float("nan")
    scale = max(1.0, chi2_red) if dof > 0 else 1.0
    return {"p": p, "lambda_inf": float(coef[0]), "se": float(np.sqrt(cov[0, 0] * scale)), "a": float(coef[1]),
            "n": int(len(N)), "N_min": int(N.min()), "chi2_red": chi2_red}


def extrapolate(Ns: Sequence[int], lams: Sequence[float], errs: Sequence[float], n_min: int = 16) -> Dict[str, object]:
    """Both power laws over N >= n_min; the quoted value is their mean, its uncertainty the
    larger standard error plus half their difference."""
    N = np.asarray(Ns, int)
    keep = N >= n_min
    if keep.sum() < 2:
        raise ParameterError("n_min", n_min, f"leaves {int(keep.sum())} values of N (need 2 or more)")
    sel = [np.asarray(x, float)[keep] for x in (Ns, lams, errs)]
    fits = [fit_power(*sel, p=p) for p in (1, 2)]
    vals = np.array([f["lambda_inf"] for f in fits])
    unc = max(f["se"] for f in fits) + 0.5 * abs(vals[0] - vals[1])
    return {"lambda_inf": float(vals.mean()), "uncertainty": float(unc), "fits": fits, "n_min": int(n_min)}
