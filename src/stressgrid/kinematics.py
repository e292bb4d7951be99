"""Accelerations and angular accelerations of the particles, from the data or from the forces
(docs/formulas.md)."""

from __future__ import annotations

import numpy as np

from . import _kernels
from .blocks import Tree, snapshot_blocks
from .errors import InputError

__all__ = ["contact_sums", "kinematics", "KINEMATICS_MODES"]

KINEMATICS_MODES = ("auto", "data", "derived")
_EMPTY_I = np.zeros(0, np.int64)
_EMPTY_V = np.zeros((0, 3))


def force_leaf(n, block, x, period):
    """A block's per-particle force, torque and contact-count sums, from zero (zeros for
    ``block=None``)."""
    leaf = [np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, np.int64)]
    if block is not None:
        add_forces(leaf, block, x, period)
    return leaf


def add_forces(leaf, block, x, period):
    """Add a piece of a block's contacts into its per-particle sums (in row order, so pieces
    give bitwise the sums of the whole block)."""
    F, tau, count = leaf
    _kernels.force_torque_into(F, tau, count, block.contact_i, block.contact_j,
                               block.contact_point, block.contact_force,
                               _EMPTY_I, _EMPTY_V, _EMPTY_V, x, period)


def finish_force_sums(total, snap):
    """The contacts' per-particle sums (the total of the block tree, or None) with the wall
    contacts added: ``(F, tau, count)``."""
    n = snap.n_particles
    if total is None:
        total = [np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, np.int64)]
    F, tau, count = total
    _kernels.force_torque_into(F, tau, count, _EMPTY_I, _EMPTY_I, _EMPTY_V, _EMPTY_V, snap.wall_i,
                               snap.wall_point, snap.wall_force, snap.x, snap.period)
    return F, tau, count


def contact_sums(snap):
    """Per particle: total contact force (n, 3), torque about the centroid (n, 3), contact count.

    Summed block by block in the fixed order of :mod:`stressgrid.blocks` (one block for frames
    of up to ``BLOCK_ROWS`` contacts), then the wall contacts."""
    def make():
        tree = Tree()
        for block in snapshot_blocks(snap):
            tree.add(block.index, force_leaf(snap.n_particles, block, snap.x, snap.period))
        return finish_force_sums(tree.total(), snap)

    return snap.memo("contact_sums", make)


def _check_walls_known(snap):
    if snap.meta.get("walls") and not snap.has_wall_contacts:
        hint = snap.meta.get("source", {}).get("walls_hint")
        raise InputError(
            "derived kinematics need every force on each particle, but this system has walls "
            "and no wall contacts were given (give wall contacts, infer them with walls='infer', "
            "or use kinematics='data')" + (f"; {hint}" if hint else ""))


def kinematics(snap, mode: str = "auto"):
    """Return ``(a, dw, source)``: accelerations (n, 3) in m/s^2, angular accelerations (n, 3)
    in rad/s^2, and a dict saying where each came from ("data" or "derived").

    ``derived`` uses ``m a = sum f + m g`` and ``I dw = tau - w x (I w)``; a particle with no
    contacts then falls at ``a = g``. ``auto`` takes each quantity from the data when its columns
    are there and derives it otherwise.
    """
    if mode not in KINEMATICS_MODES:
        raise InputError(f"kinematics: got {mode!r}, expected one of {', '.join(KINEMATICS_MODES)}")
    return snap.memo(("kinematics", mode), lambda: _kinematics(snap, mode))


def _kinematics(snap, mode):
    if mode == "data":
        missing = [n for n, arr in (("ax ay az", snap.data_acceleration),
                                    ("dwx dwy dwz", snap.data_angular_acceleration))
                   if arr is None]
        if missing:
            raise InputError(
                f"kinematics='data': the particle table has no {' and no '.join(missing)} "
                f"columns (use kinematics='derived' or 'auto')")
    src = {}
    a = snap.data_acceleration if mode != "derived" else None
    dw = snap.data_angular_acceleration if mode != "derived" else None
    if a is None or dw is None:
        _check_walls_known(snap)
        F, tau, _ = contact_sums(snap)
        if a is None:
            a = snap.gravity + F / snap.mass[:, None]
        if dw is None:
            if snap.rot is None and snap.is_sphere:
                # isotropic inertia (2/5) m r^2: the gyroscopic term w x (I w) vanishes
                dw = tau / (0.4 * snap.mass * snap.semi[:, 0] ** 2)[:, None]
            else:
                dw = _kernels.angular_acceleration(np.ascontiguousarray(snap.inertia), tau,
                                                   snap.w)
    src["acceleration"] = "data" if (a is snap.data_acceleration) else "derived"
    src["angular_acceleration"] = "data" if (dw is snap.data_angular_acceleration) else "derived"
    return a, dw, src
