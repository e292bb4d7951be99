"""Compiled loops of a periodic cell: wrapping the owned particles into it, the periodic images
near its faces, its deformation and the servo that holds its stress.

A periodic axis ``a`` of the cell spans ``[lo_a, lo_a + L_a)``. A particle leaving it re-enters
at the opposite face, and each particle within a pair reach of a face has images, copies
shifted by ``k_a L_a`` (``k`` in {-1, 0, 1} per axis, the image ``code``), that the pair list
sees as ghosts. An image holds its particle's own position and velocity, and its shift in a
row of ``shift`` (``k L``, and in a deforming cell ``k L_dot`` for the velocity,
``L_dot = rate L``; zero for every other particle). The pair kernels add the difference of the
two shifts to the second particle: a contact across a face is then computed from the same
numbers by both of its particles' owners (``x_j + (k L) - x_i`` either way), so the two keep
the same spring, and a trajectory does not depend on the rank count.

A deforming axis changes its length at the true strain ``rate`` (1/s, positive: extension)
about its centre. The particles' velocities are their whole velocities: when the rate changes
by ``dr``, every particle's velocity gains the mean field's change ``dr (x_a - c_a)``, so the
cell's deformation is homogeneous from the first step (as YADE's homogeneous deformation of its
periodic cell does), and a particle that wraps changes its velocity by the image's ``-k L_dot``.

A stress-controlled axis (``SERVO``) holds the normal stress of its table (Pa, compression
positive): its rate follows a proportional-integral law on the error, scaled by the contacts'
stiffness along the axis (``cell_sums``), as the servo walls of ``kernels.spheres`` do.
"""

import math
from collections import namedtuple

import numpy as np

from .._numba import exact_njit, njit
from .spheres import FIXED, MOVING, P_DT, P_ESTAR, P_XI, SERVO_INTEGRAL, table_value

# the cell (a named tuple of arrays, as numba takes it), per axis: ``lo`` and ``length`` now,
# ``on`` (periodic or not), the true strain ``rate`` now (1/s), its ``mode`` (FIXED, MOVING:
# the table (``tt``, ``tv``, ``tn``) gives the rate; SERVO: the table gives the normal stress
# (Pa, compression positive) and the rate follows it, within ``vmax`` (1/s), correcting ``gain``
# of the error per step, plus an ``integral`` part), ``travel`` (the length's change since the
# last list build) and ``sums`` of this step's contacts (CELL_VIRIAL: sum of f_a l_a, Pa m^3;
# CELL_STIFF: the stress-times-volume one step at unit strain rate adds)
Cell = namedtuple("Cell", "lo length on rate mode tt tv tn gain vmax integral travel sums")
CELL_VIRIAL, CELL_STIFF = range(2)


@exact_njit
def wrap(x, v, nown, cell):
    """The owned particles that have left the cell on a periodic axis, back in through the
    opposite face (a deforming axis also changes their velocity by the image's). Returns True
    when one wrapped."""
    moved = False
    for a in range(3):
        if not cell.on[a]:
            continue
        lo = cell.lo[a]
        L = cell.length[a]
        ldot = cell.rate[a] * L
        for i in range(nown):
            if x[i, a] >= lo + L:
                x[i, a] = x[i, a] - L
                v[i, a] = v[i, a] - ldot
                moved = True
            elif x[i, a] < lo:
                x[i, a] = x[i, a] + L
                v[i, a] = v[i, a] + ldot
                moved = True
    return moved


@njit
def image_shifts(code, shift, first, cell):
    """The shifts of the particles ``first`` on from their image codes, for the cell now:
    ``k L`` (columns 0-2) and ``k rate L`` (3-5)."""
    for g in range(first, code.shape[0]):
        for a in range(3):
            L = cell.length[a]
            shift[g, a] = code[g, a] * L
            shift[g, 3 + a] = code[g, a] * (cell.rate[a] * L)


@njit
def local_images(src, x, v, w, first):
    """This rank's own images (rows ``first`` on) from their particles ``src`` now (their own
    positions and velocities: the shifts say where the images are)."""
    for r in range(src.shape[0]):
        i = src[r]
        g = first + r
        for a in range(3):
            x[g, a] = x[i, a]
            v[g, a] = v[i, a]
            w[g, a] = w[i, a]


@njit
def copy_rows(src, first, a, b):
    """Rows ``first + r`` of ``a`` and ``b`` from rows ``src[r]`` (an ellipsoid image's
    orientation and shape matrix)."""
    for r in range(src.shape[0]):
        for k in range(a.shape[1]):
            a[first + r, k] = a[src[r], k]
        for k in range(b.shape[1]):
            b[first + r, k] = b[src[r], k]


@njit
def deform(cell, wa_p, dt):
    """One step of the deforming axes (about their centres; the box planes of the periodic
    axes, ``wa_p``, follow). Returns the largest change of a length since the last list
    build."""
    most = 0.0
    for a in range(3):
        r = cell.rate[a]
        if r != 0.0:
            L = cell.length[a]
            grown = L + r * L * dt
            cell.lo[a] += 0.5 * (L - grown)
            cell.length[a] = grown
            cell.travel[a] += abs(grown - L)
            wa_p[2 * a, a] = cell.lo[a]
            wa_p[2 * a + 1, a] = cell.lo[a] + grown
        most = max(most, cell.travel[a])
    return most


@njit
def box_volume(wa_p):
    """The volume of the box the planes ``wa_p`` (walls, and the cell's faces) enclose now."""
    vol = 1.0
    for a in range(3):
        vol *= wa_p[2 * a + 1, a] - wa_p[2 * a, a]
    return vol


@njit
def cell_sums(rec, npair, rec_w, nwall, x, shift, radius, mass, nown, prm, s):
    """This step's sums of the recorded contacts whose first particle is owned (each contact
    once over the ranks): per axis, ``sum f_a l_a`` (the branch ``l`` from the first particle to
    the second, or to the wall contact point) and the stress-times-volume that one step at unit
    strain rate adds: ``sum (k_n dt + c_n) n_a^2 l_a^2`` over pairs, with the Hertz stiffness
    ``k_n`` of the pair's normal force (from its bounding radii: exact for spheres) and
    ``c_n = 2 xi sqrt(m* k_n)``; into ``s`` (3, 2: CELL_VIRIAL, CELL_STIFF per axis)."""
    s[:, :] = 0.0
    dt = prm[P_DT]
    estar = prm[P_ESTAR]
    xi = prm[P_XI]
    for k in range(npair):
        i = rec.a[k]
        if i >= nown:
            continue
        j = rec.b[k]
        b0 = x[j, 0] + (shift[j, 0] - shift[i, 0]) - x[i, 0]
        b1 = x[j, 1] + (shift[j, 1] - shift[i, 1]) - x[i, 1]
        b2 = x[j, 2] + (shift[j, 2] - shift[i, 2]) - x[i, 2]
        f0 = rec.force[k, 0]
        f1 = rec.force[k, 1]
        f2 = rec.force[k, 2]
        s[0, CELL_VIRIAL] += f0 * b0
        s[1, CELL_VIRIAL] += f1 * b1
        s[2, CELL_VIRIAL] += f2 * b2
        dist2 = b0 * b0 + b1 * b1 + b2 * b2
        fn = -(f0 * b0 + f1 * b1 + f2 * b2) / math.sqrt(dist2)
        if fn <= 0.0:
            continue
        rstar = radius[i] * radius[j] / (radius[i] + radius[j])
        # Hertz: fn = 4/3 E* sqrt(R*) d^1.5, k_n = 2 E* sqrt(R* d) = 2 (E*^2 R* 3 fn / 4)^(1/3)
        kn = 2.0 * (estar * estar * rstar * 0.75 * fn) ** (1.0 / 3.0)
        mstar = mass[i] * mass[j] / (mass[i] + mass[j])
        resp = kn * dt + 2.0 * xi * math.sqrt(mstar * kn)
        s[0, CELL_STIFF] += resp * b0 * b0 * b0 * b0 / dist2
        s[1, CELL_STIFF] += resp * b1 * b1 * b1 * b1 / dist2
        s[2, CELL_STIFF] += resp * b2 * b2 * b2 * b2 / dist2
    for k in range(nwall):
        i = rec_w.a[k]
        for a in range(3):
            s[a, CELL_VIRIAL] += rec_w.force[k, a] * (rec_w.point[k, a] - x[i, a])


@njit
def cell_rates(cell, wa_p, t, x, v, nown):
    """Each deforming axis's strain rate for the next step (a MOVING axis's from its table at
    time ``t``; a SERVO axis's towards its target stress, by a proportional-integral law on the
    error ``e`` (stress now - target, compression positive; the stress is ``-sum f_a l_a / V``
    of this step's ``sums``): ``r_e = e V / S`` (``S``: CELL_STIFF, every rank's), the rate that
    would correct the whole error in one step; the rate is ``gain r_e`` plus an integral of
    ``SERVO_INTEGRAL gain r_e``, within ``vmax``; at ``vmax`` in compression while no contact
    bears). The owned particles' velocities gain the mean field's change."""
    vol = box_volume(wa_p)
    for a in range(3):
        mode = cell.mode[a]
        if mode == FIXED:
            continue
        old = cell.rate[a]
        if mode == MOVING:
            new = table_value(t, cell.tt[a], cell.tv[a], cell.tn[a])
        else:
            target = table_value(t, cell.tt[a], cell.tv[a], cell.tn[a])
            stiff = cell.sums[a, CELL_STIFF]
            vmax = cell.vmax[a]
            if stiff > 0.0:
                stress = -cell.sums[a, CELL_VIRIAL] / vol
                re = (stress - target) * vol / stiff
                cell.integral[a] = min(max(cell.integral[a] + SERVO_INTEGRAL * cell.gain[a] * re,
                                           -vmax), vmax)
                new = cell.integral[a] + cell.gain[a] * re
            else:
                cell.integral[a] = 0.0
                new = -vmax if target > 0.0 else 0.0
            new = min(max(new, -vmax), vmax)
        cell.rate[a] = new
        dr = new - old
        if dr != 0.0:
            c = cell.lo[a] + 0.5 * cell.length[a]
            for i in range(nown):
                v[i, a] += dr * (x[i, a] - c)


def new_cell(lo, hi, on, width=8):
    """A cell of the box (lo, hi) with the periodic axes ``on``, fixed."""
    lo = np.asarray(lo, float)
    return Cell(lo.copy(), np.asarray(hi, float) - lo, np.asarray(on, np.bool_),
                np.zeros(3), np.zeros(3, np.int64), np.zeros((3, width)), np.zeros((3, width)),
                np.ones(3, np.int64), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                np.zeros((3, 2)))
