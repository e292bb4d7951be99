"""Reconstruct wall contacts that a dump does not carry, from each particle's force balance.

For every particle, the wall force is what the particle contacts leave unbalanced:

    F_wall = m a - m g - sum_c f_c

with ``m a`` from the dump's total force or acceleration when it has one (LAMMPS/LIGGGHTS ``fx fy
fz`` is the total force), and ``a = 0`` (rest) otherwise; the result says which it used. The force
is put on the nearest plane wall that the particle touches (its surface within ``tolerance``
radii of the plane), at the foot of the perpendicular from the centroid on that plane.

Approximation: a particle touching two walls (an edge or a corner of the box) gets its whole
unbalanced force on the nearest one. Its force sum is right (so the force balance and Drescher's
boundary sum are unaffected); the split between the walls, and so the contact point and the torque,
are not. Such particles are counted in ``meta['walls_inferred']['multi_wall']``.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .kinematics import contact_sums
from .snapshot import Snapshot

__all__ = ["infer_walls", "box_planes"]

FACES = ("xlo", "xhi", "ylo", "yhi", "zlo", "zhi")


def box_planes(lo, hi, faces=("xlo", "xhi", "ylo", "yhi", "zlo")):
    """Planes ``(name, point, inward unit normal)`` of the faces of a box container
    ``[lo, hi]`` (in m): by default every face but ``zhi`` (an open top)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    out = []
    for face in faces:
        if face not in FACES:
            raise InputError(f"walls: unknown box face {face!r}, expected some of "
                             f"{', '.join(FACES)}")
        axis = "xyz".index(face[0])
        n = np.zeros(3)
        n[axis] = 1.0 if face.endswith("lo") else -1.0
        point = lo.copy() if face.endswith("lo") else hi.copy()
        out.append((face, point, n))
    return out


def _planes(planes):
    out = []
    for k, spec in enumerate(planes):
        if len(spec) == 3:
            name, point, normal = spec
        elif len(spec) == 2:
            (point, normal), name = spec, f"wall{k}"
        else:
            raise InputError(f"walls: plane {k} must be (point, normal) or (name, point, normal)")
        p = np.asarray(point, dtype=np.float64)
        n = np.asarray(normal, dtype=np.float64)
        if p.shape != (3,) or n.shape != (3,) or not np.linalg.norm(n) > 0:
            raise InputError(f"walls: plane {k} needs a 3-vector point and a non-zero normal")
        out.append((str(name), p, n / np.linalg.norm(n)))
    if not out:
        raise InputError("walls: no planes given")
    return out


def infer_walls(snap, planes=None, box=None, faces=("xlo", "xhi", "ylo", "yhi", "zlo"),
                tolerance=1e-3, min_force=1e-9):
    """A new Snapshot with wall contacts reconstructed on plane walls.

    Parameters
    ----------
    snap : Snapshot
        Its wall contacts, if any, are replaced.
    planes : list of (point, normal) or (name, point, normal), optional
        Normals point into the container (towards the particles).
    box : (lo, hi), optional
        A box container instead of planes, with the given ``faces``.
    tolerance : float
        A particle touches a plane when its surface is within ``tolerance`` radii of it.
    min_force : float
        Unbalanced forces below ``min_force`` times the particle's weight are left out.
    """
    if (planes is None) == (box is None):
        raise InputError("walls='infer' needs planes=[(point, normal), ...] or box=(lo, hi)")
    plist = _planes(planes) if planes is not None else box_planes(*box, faces=faces)
    F, _, _ = contact_sums(_without_walls(snap))
    m = snap.mass[:, None]
    if snap.data_acceleration is not None:
        source = "total force (m a) from the dump"
        ma = m * snap.data_acceleration
    else:
        source = "rest assumed (a = 0): the dump has no total force or acceleration"
        ma = np.zeros_like(F)
    residual = ma - m * snap.gravity - F
    weight = snap.mass * max(np.linalg.norm(snap.gravity), 1e-300)
    # support distance of each particle along each plane normal, and its gap to the plane
    gaps = np.empty((snap.n_particles, len(plist)))
    for k, (_, point, n) in enumerate(plist):
        if snap.rot is None:
            support = snap.semi[:, 0]
        else:
            local = np.einsum("nji,j->ni", snap.rot, n)         # normal in the body frame
            support = np.sqrt(np.sum((snap.semi * local) ** 2, axis=1))
        dist = (snap.x - point) @ n
        gaps[:, k] = (dist - support) / snap.bounding_radius
    touching = gaps <= tolerance
    needs = np.linalg.norm(residual, axis=1) > min_force * weight
    nearest = np.argmin(np.where(touching, gaps, np.inf), axis=1)
    has = touching.any(axis=1) & needs
    rows = np.flatnonzero(has)
    k_of = nearest[rows]
    normals = np.array([n for _, _, n in plist])
    points = np.array([p for _, p, _ in plist])
    dist = np.einsum("ni,ni->n", snap.x[rows] - points[k_of], normals[k_of])
    cpoint = snap.x[rows] - dist[:, None] * normals[k_of]
    f = residual[rows]
    names = np.array([name for name, _, _ in plist], dtype=object)
    walls = {"i": snap.ids[rows], "wall": names[k_of], "cx": cpoint[:, 0], "cy": cpoint[:, 1],
             "cz": cpoint[:, 2], "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]}
    meta = dict(snap.meta)
    meta["walls"] = True
    meta["walls_inferred"] = {
        "from": source, "contacts": int(len(rows)),
        "multi_wall": int(np.sum(touching[rows].sum(axis=1) > 1)),
        "unbalanced_without_wall": int(np.sum(needs & ~touching.any(axis=1))),
    }
    return Snapshot(snap.particles, snap.contacts, walls, gravity=snap.gravity, **meta)


def _without_walls(snap):
    """The particle-contact sums only (wall contacts are being replaced)."""
    if snap.n_wall_contacts == 0:
        return snap
    return Snapshot(snap.particles, snap.contacts, None, gravity=snap.gravity,
                    **{k: v for k, v in snap.meta.items() if k != "walls"})
