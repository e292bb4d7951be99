"""Diagnostics of a snapshot: force balance, rest, branch lengths, contact points and hints
(units, walls). They read a snapshot and its contact force sums; nothing below imports them."""

from __future__ import annotations

import numpy as np

from .kinematics import contact_sums

__all__ = ["self_checks"]


def _held_by_walls(snap, F):
    """Without wall contacts: the share of the missing (unbalanced) force carried by particles
    within 1.5 radii of a face of the particles' extent, when the missing force is at least
    half the total weight; a bed held by walls whose contacts were not given. None otherwise."""
    if snap.n_wall_contacts or not snap.n_particles:
        return None
    weight = float(np.linalg.norm(snap.gravity)) * float(snap.mass.sum())
    res = F + snap.mass[:, None] * snap.gravity
    missing = float(np.linalg.norm(res, axis=1).sum())
    if weight <= 0 or np.linalg.norm(res.sum(axis=0)) < 0.5 * weight:
        return None
    lo, hi = snap.extent()
    r = snap.bounding_radius[:, None]
    near = np.any((snap.x - lo < 1.5 * r) | (hi - snap.x < 1.5 * r), axis=1)
    share = float(np.linalg.norm(res[near], axis=1).sum() / missing) if missing > 0 else 0.0
    return share if share > 0.5 else None


def self_checks(snap, rest_speed=1e-4, rest_force=1e-3) -> dict:
    """Force-balance and rest checks of a snapshot.

    - ``max_unbalanced``: the largest ``|sum f + m g| / (m |g|)`` over the particles (the
      unbalanced force in units of the particle's weight);
    - ``residual`` (when the data has accelerations): the largest
      ``|sum f + m g - m a| / (m |g|)``, how far the data's accelerations are from the forces;
    - ``rms_speed``; ``at_rest``: rms speed below ``rest_speed`` (m/s) and every unbalanced force
      below ``rest_force`` times the weight;
    - ``branch_over_radii_max`` and ``separated_pairs``: the largest branch length over the sum
      of the two (bounding) radii, and how many contacts are between particles that do not
      overlap (a sign of a wrong id mapping);
    - ``contact_point_over_radius`` (spheres): the range of ``|c - x_p| / r_p`` over both sides
      of every contact (about 1 when the contact points are right);
    - ``held_by_walls`` (no wall contacts given): when the unbalanced forces add up to at least
      half the weight and more than half of them sit on particles at the faces of the
      particles' extent, that share: the bed is held by walls whose contacts are missing.
    """
    F, tau, count = contact_sums(snap)
    gnorm = float(np.linalg.norm(snap.gravity))
    scale = snap.mass * (gnorm if gnorm > 0 else 1.0)
    unbalanced = np.linalg.norm(F + snap.mass[:, None] * snap.gravity, axis=1) / scale
    out = {"max_unbalanced": float(unbalanced.max()) if len(unbalanced) else 0.0,
           "rms_speed": float(np.sqrt(np.mean(np.sum(snap.v ** 2, axis=1))))
           if snap.n_particles else 0.0,
           "particles_without_contacts": int(np.sum(count == 0))}
    if snap.data_acceleration is not None:
        res = F + snap.mass[:, None] * (snap.gravity - snap.data_acceleration)
        out["residual"] = float((np.linalg.norm(res, axis=1) / scale).max())
    if snap.n_contacts:
        branch = np.linalg.norm(snap.min_image(snap.x[snap.contact_j] - snap.x[snap.contact_i]),
                                axis=1)
        rb = snap.bounding_radius
        ratio = branch / (rb[snap.contact_i] + rb[snap.contact_j])
        out["branch_over_radii_max"] = float(ratio.max())
        out["separated_pairs"] = int(np.sum(ratio > 1.0 + 1e-9))
        if snap.is_sphere:
            d = np.concatenate([
                np.linalg.norm(snap.min_image(snap.contact_point - snap.x[snap.contact_i]),
                               axis=1) / rb[snap.contact_i],
                np.linalg.norm(snap.min_image(snap.contact_point - snap.x[snap.contact_j]),
                               axis=1) / rb[snap.contact_j]])
            out["contact_point_over_radius"] = [float(d.min()), float(d.max())]
    from .units import units_hint

    hint = units_hint(snap, F)
    if hint is not None:
        out["units_hint"] = hint
    walls_missing = bool(snap.meta.get("walls")) and not snap.has_wall_contacts
    out["walls_missing"] = walls_missing
    held = _held_by_walls(snap, F)
    if held is not None:
        out["held_by_walls"] = held
    out["at_rest"] = bool(out["rms_speed"] < rest_speed and out["max_unbalanced"] < rest_force
                          and not walls_missing)
    out["rest_speed"] = rest_speed
    out["rest_force"] = rest_force
    return out
