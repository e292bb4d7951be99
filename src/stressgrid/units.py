"""LAMMPS unit styles (those granular models use) and a check of which style a dump's force
balance closes in (a dump read in the wrong units gives stresses off by powers of ten)."""

from __future__ import annotations

import numpy as np

__all__ = ["UNIT_STYLES", "dimensions", "units_hint"]

# base factors (length, mass, time) to SI
UNIT_STYLES = {"si": (1.0, 1.0, 1.0), "cgs": (1e-2, 1e-3, 1.0), "micro": (1e-6, 1e-15, 1e-6),
               "nano": (1e-9, 1e-21, 1e-9)}


def dimensions(style) -> dict:
    """Factors to SI of the quantities a dump holds, for a LAMMPS unit style."""
    L, M, T = UNIT_STYLES[style]
    return {"length": L, "mass": M, "time": T, "velocity": L / T, "angvel": 1 / T,
            "force": M * L / T ** 2, "torque": M * L * L / T ** 2, "density": M / L ** 3,
            "angmom": M * L * L / T}


def units_hint(snap, force_sum, closes=0.05, fails=0.5):
    """If the force balance of a static bed fails in the units it was read in but closes in
    another LAMMPS style, say so: ``None`` or a one-line hint.

    Read in style u, a force becomes ``F_u`` and a weight ``m_u g``; had the file been in style
    v, the ratio of force to weight would be ``F_u / (m_u g)`` times ``(L_v / T_v^2) / (L_u /
    T_u^2)``. The balance is judged by the median unbalanced force over the particles.
    """
    src = dict(snap.meta).get("source") or {}
    style = src.get("units")
    g = np.asarray(snap.gravity)
    gn = float(np.linalg.norm(g))
    if style not in UNIT_STYLES or gn == 0 or snap.n_particles == 0:
        return None
    w = snap.mass[:, None] * g

    def median_unbalanced(ratio):
        return float(np.median(np.linalg.norm(force_sum * ratio + w, axis=1)
                               / (snap.mass * gn)))

    L, _, T = UNIT_STYLES[style]
    here = median_unbalanced(1.0)
    if here < fails:
        return None
    for other, (Lv, _, Tv) in UNIT_STYLES.items():
        if other != style and median_unbalanced((Lv / Tv ** 2) / (L / T ** 2)) < closes:
            return (f"the force balance fails in units '{style}' (median unbalanced force "
                    f"{here:.3g} x weight) but closes in units '{other}': is the dump in "
                    f"'{other}' units (--units {other})?")
    return None
