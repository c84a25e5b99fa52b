"""lambda_N = D*/(t + T) against the number of segments, and its extrapolation to N -> infinity.

The chain's discretisation error is a power series in 1/N.  The extrapolation fits
lambda_N = lambda_inf + a / N^p for p = 1 and p = 2 (weighted by each D*'s err) over the
largest N measured, and averages the two with weights exp(-chi^2 / 2) (how well each power
describes the points): the quoted uncertainty holds both fits' standard errors and their
spread, so a single model's standard error cannot hide which power the data follow.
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
    """Both power laws over N >= n_min, averaged with weights exp(-chi^2 / 2); the uncertainty
    is the square root of sum w (se^2 + (lambda_p - lambda)^2)."""
    N = np.asarray(Ns, int)
    keep = N >= n_min
    if keep.sum() < 2:
        raise ParameterError("n_min", n_min, f"leaves {int(keep.sum())} values of N (need 2 or more)")
    sel = [np.asarray(x, float)[keep] for x in (Ns, lams, errs)]
    fits = [fit_power(*sel, p=p) for p in (1, 2)]
    dof = int(keep.sum()) - 2
    chi2 = np.array([f["chi2_red"] * dof if dof > 0 else 0.0 for f in fits])
    w = np.exp(-0.5 * (chi2 - chi2.min()))
    w /= w.sum()
    vals = np.array([f["lambda_inf"] for f in fits])
    ses = np.array([f["se"] for f in fits])
    mean = float(w @ vals)
    unc = float(np.sqrt(w @ (ses**2 + (vals - mean) ** 2)))
    for f, wk in zip(fits, w):
        f["weight"] = float(wk)
    return {"lambda_inf": mean, "uncertainty": unc, "fits": fits, "n_min": int(n_min)}
