"""Scalar and derived measures of stress tensors (docs/formulas.md, RAI).

All accept one tensor ``(3, 3)`` or a stack ``(..., 3, 3)`` in stressgrid's convention (force
index first, tension positive, in Pa) and return one value per tensor. Stresses come back in the
unit they went in; ratios are dimensionless fractions.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .geometry import show

__all__ = ["rai", "asymmetry", "principal", "mean_stress", "deviatoric_stress", "k0",
           "symmetric", "skew"]


def _stack(sigma) -> np.ndarray:
    s = np.asarray(sigma, dtype=np.float64)
    if s.shape[-2:] != (3, 3):
        raise InputError(f"stress tensor: got shape {s.shape}, expected (..., 3, 3)")
    return s


def symmetric(sigma) -> np.ndarray:
    """The symmetric part ``(s + s^T) / 2`` of each tensor, in the unit of ``sigma``."""
    s = _stack(sigma)
    return 0.5 * (s + np.swapaxes(s, -1, -2))


def skew(sigma) -> np.ndarray:
    """The skew-symmetric part ``(s - s^T) / 2`` of each tensor, in the unit of ``sigma``; zero
    for a symmetric formula and, at rest, for Bagi's stress of a whole sample."""
    s = _stack(sigma)
    return 0.5 * (s - np.swapaxes(s, -1, -2))


def _norm2(m) -> np.ndarray:
    """Matrix 2-norm (largest singular value) of each matrix of a stack."""
    return np.linalg.norm(m, ord=2, axis=(-2, -1))


def _ratio(num, den):
    num = np.asarray(num, dtype=np.float64)
    den = np.asarray(den, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num > 0, np.inf, 0.0))
    return out[()] if out.ndim == 0 else out


def rai(sigma):
    """Relative asymmetry index, a fraction (docs/formulas.md, RAI).

    ``RAI = ||skew(s)||_2 / ||offdiag(sym(s))||_2`` with the matrix 2-norm; ``inf`` when the
    denominator is zero and the numerator is not, ``0`` when both are.

    Examples
    --------
    >>> import numpy as np, stressgrid as sg
    >>> weber = np.array([[-188, -9.42, 4.69], [-9.95, -190, -1.05], [5.62, -0.535, -255]])
    >>> round(100 * float(sg.rai(weber)), 1)
    5.2
    """
    s = _stack(sigma)
    off = symmetric(s).copy()
    idx = np.arange(3)
    off[..., idx, idx] = 0.0
    return _ratio(_norm2(skew(s)), _norm2(off))


def asymmetry(sigma):
    """Axis-independent asymmetry ``||skew(s)||_2 / ||s||_2`` (docs/formulas.md, RAI), a fraction."""
    s = _stack(sigma)
    return _ratio(_norm2(skew(s)), _norm2(s))


def principal(sigma):
    """Principal stresses of the symmetric part and their directions.

    Returns ``(values (..., 3), vectors (..., 3, 3))``: values ascending in the unit of
    ``sigma`` (tension positive, so the most compressive comes first), unit directions as the
    columns of ``vectors``."""
    return np.linalg.eigh(symmetric(sigma))


def mean_stress(sigma):
    """Mean stress ``p = -tr(sigma)/3``, in the unit of ``sigma``: note the sign, positive in
    compression as soil mechanics has it (docs/formulas.md, RAI)."""
    s = _stack(sigma)
    return -np.trace(s, axis1=-2, axis2=-1) / 3.0


def deviatoric_stress(sigma):
    """Deviatoric (von Mises) stress ``q = sqrt(3/2 s:s)``, ``s = sym(sigma) + p 1``, in the
    unit of ``sigma``, never negative (docs/formulas.md, RAI)."""
    s = symmetric(sigma)
    p = mean_stress(s)
    dev = s + p[..., None, None] * np.eye(3)
    return np.sqrt(1.5 * np.einsum("...ij,...ij->...", dev, dev))


def k0(sigma, vertical=(0.0, 0.0, 1.0)):
    """Horizontal-to-vertical stress ratio ``K0 = sigma_h / sigma_v``.

    ``sigma_v = n·sym(sigma)·n`` along the unit ``vertical`` n (by default z, or pass ``-g``);
    ``sigma_h`` is the mean of the two normal stresses in the horizontal plane. A
    dimensionless ratio, positive when both are compressive (or both tensile); ``inf`` or
    ``nan`` where ``sigma_v`` is zero.
    """
    s = symmetric(sigma)
    n = np.asarray(vertical, dtype=np.float64)
    if n.shape != (3,) or not np.linalg.norm(n) > 0:
        raise InputError(f"k0: vertical {show(vertical)} must be a non-zero 3-vector")
    n = n / np.linalg.norm(n)
    sv = np.einsum("i,...ij,j->...", n, s, n)
    sh = 0.5 * (np.trace(s, axis1=-2, axis2=-1) - sv)
    with np.errstate(divide="ignore", invalid="ignore"):
        return sh / sv
