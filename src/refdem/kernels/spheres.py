"""Compiled loops for spheres: cell list, Verlet pair list, contact forces with history, walls,
integration, on one rank's local arrays.

Local arrays hold the ``nown`` particles this rank owns first, then its ghosts (copies of other
ranks' particles near its block); with one rank there are no ghosts. Pairs closer than
``r_i + r_j + skin`` with at least one owned particle are listed in CSR rows of the particle with
the lower global id ``gid`` (``row_start``, ``nb_j``), each pair's tangential spring beside it
(``nb_s``). The list is rebuilt when a particle has moved more than half the skin.

Canonical order, so that a trajectory does not depend on how the domain is split: every pair is
computed in lower-gid-first orientation, and each particle sums its pair forces in the order of
its partners' global ids (compiled without reassociation, so that the order is kept), then its
wall forces in wall order. The pair contact law runs over blocks of touching pairs, each pair
by the same SIMD instructions wherever it falls in a block (``pair_forces``). A pair that
spans two ranks is computed identically by both owners. Springs survive rebuilds and
migrations through per-particle slots (partner gid, spring) filled by ``list_to_slots`` and
read back by ``slots_to_list``.
"""

import math
from collections import namedtuple

import numpy as np

from .._numba import exact_njit, njit
from ..physics.hertz_mindlin import contact, rolling

# status codes
OK, OVERFLOW, LEFT_DOMAIN, NOT_FINITE, REBUILD, SLOTS_FULL = range(6)

# per-run scalar parameters (a float64 array, indices below)
(P_DT, P_ESTAR, P_GSTAR, P_ESTAR_W, P_GSTAR_W, P_MU, P_MU_W, P_XI, P_XIT, P_LIMIT, P_SKIN, P_RT,
 P_RT_W, P_RSTAR, P_XIR, P_LOCAL, P_MUR, P_ETAR) = range(18)
# P_RSTAR > 0: a fixed Hertz radius for every ellipsoid contact (a test option);
# P_XIR: the rolling damping ratio of ellipsoid contacts (0: none, docs/refdem.md#the-contact-law
# as written); P_LOCAL: Cundall's local damping coefficient (0: none); P_MUR, P_ETAR: the
# coefficient of rolling resistance of sphere contacts (0: none) and its damping ratio
NPARAM = 18
# energy accumulators
E_DAMP, E_FRIC, E_ELASTIC = range(3)
# counts: touching pairs, wall contacts, status, particle, cross-rank touching pairs
C_PAIRS, C_WALLS, C_STATUS, C_PARTICLE, C_CROSS = range(5)
NCOUNTS = 5

# the contacts of a recorded step, one row each (numba takes the named tuple as it is):
# ``a``, ``b`` the particle rows (pairs) or the particle row and the wall index (walls), the
# contact ``point`` and the ``force`` on ``a``
Record = namedtuple("Record", "a b point force")

# the six box walls, in ``state.WALL_AXES`` order (a named tuple of arrays, as numba takes it):
# ``p`` a point and ``n`` the inward unit normal of each plane, ``on`` which are walls; their
# motion: ``speed`` along ``n`` now (m/s), ``mode`` (FIXED, MOVING: ``speed`` from the table
# (``tt``, ``tv``, ``tn`` points) of time; SERVO: the table gives the target normal stress and
# the speed follows it), the servo's ``gain``, ``vmax`` and the ``integral`` part of its speed;
# ``travel`` since the last list build; ``sums`` of this step's wall contacts: the force on the
# particles (3), the normal force one step at unit speed adds (``wall_sum``), their count, and
# the normal force
# ``kind``: PLANE, or CYLINDER (a vertical cylinder of radius ``rad`` about the axis through
# ``p``, its inward normal towards the axis)
WallArrays = namedtuple(
    "WallArrays", "p n on speed mode tt tv tn gain vmax integral travel sums kind rad")
PLANE, CYLINDER = range(2)
# the servo's integral gain, as a share of its proportional gain
SERVO_INTEGRAL = 0.1
FIXED, MOVING, SERVO = range(3)
W_FX, W_FY, W_FZ, W_STIFF, W_COUNT, W_FN = range(6)

# the forward half-shell of neighbour cells (row 0 unused: the cell itself)
SHELL = np.array([(0, 0, 0)] + [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                                for dz in (-1, 0, 1) if (dx, dy, dz) > (0, 0, 0)], np.int64)


@njit
def build_cells(x, n, lo, inv_cell, dims, start, order, cell_of):
    """Counting sort of the first ``n`` particles into cells: particles of cell c are
    ``order[start[c]:start[c + 1]]``. Returns False when a particle is outside the grid."""
    ncell = dims[0] * dims[1] * dims[2]
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        cx = int(math.floor((x[i, 0] - lo[0]) * inv_cell[0]))
        cy = int(math.floor((x[i, 1] - lo[1]) * inv_cell[1]))
        cz = int(math.floor((x[i, 2] - lo[2]) * inv_cell[2]))
        if cx < 0 or cy < 0 or cz < 0 or cx >= dims[0] or cy >= dims[1] or cz >= dims[2]:
            cell_of[i] = -1
            return False
        c = (cz * dims[1] + cy) * dims[0] + cx        # x fastest, like a lattice's particles
        cell_of[i] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:ncell].copy()
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return True


@njit
def build_pairs(x, radius, gid, nown, nloc, skin, lo, inv_cell, dims, start, order, cell_of,
                pa, pb):
    """Every pair closer than ``r_i + r_j + skin`` with at least one owned particle, oriented
    lower gid first, into ``pa``, ``pb``. Cells must be at least ``2 r_max + skin`` wide.

    Returns the number of pairs, -1 when a particle is outside the cell grid, or -2 - needed
    when the capacity is too small.
    """
    cap = pa.shape[0]
    if not build_cells(x, nloc, lo, inv_cell, dims, start, order, cell_of):
        return -1
    nx = dims[0]
    ny = dims[1]
    nz = dims[2]
    m = 0
    for c in range(nx * ny * nz):
        c0 = start[c]
        c1 = start[c + 1]
        if c0 == c1:
            continue
        cz = c // (nx * ny)
        cy = (c // nx) % ny
        cx = c % nx
        for o in range(14):
            if o == 0:
                ax, ay, az = cx, cy, cz
            else:
                ax = cx + SHELL[o, 0]
                ay = cy + SHELL[o, 1]
                az = cz + SHELL[o, 2]
                if ax < 0 or ay < 0 or az < 0 or ax >= nx or ay >= ny or az >= nz:
                    continue
            cn = (az * ny + ay) * nx + ax
            for m1 in range(c0, c1):
                p = order[m1]
                first = start[cn]
                if o == 0:
                    first = m1 + 1
                for m2 in range(first, start[cn + 1]):
                    q = order[m2]
                    if p >= nown and q >= nown:
                        continue
                    b0 = x[q, 0] - x[p, 0]
                    b1 = x[q, 1] - x[p, 1]
                    b2 = x[q, 2] - x[p, 2]
                    reach = radius[p] + radius[q] + skin
                    if b0 * b0 + b1 * b1 + b2 * b2 >= reach * reach:
                        continue
                    if m < cap:
                        if gid[p] < gid[q]:
                            pa[m] = p
                            pb[m] = q
                        else:
                            pa[m] = q
                            pb[m] = p
                    m += 1
    if m > cap:
        return -2 - m
    return m


@njit
def pair_rows(pa, pb, m, nloc, row_start, nb_j, gid):
    """CSR rows of the first particle of each pair (a counting sort), each row sorted by the
    partner's gid."""
    for i in range(nloc + 1):
        row_start[i] = 0
    for k in range(m):
        row_start[pa[k] + 1] += 1
    for i in range(nloc):
        row_start[i + 1] += row_start[i]
    fill = row_start[:nloc].copy()
    for k in range(m):
        a = pa[k]
        nb_j[fill[a]] = pb[k]
        fill[a] += 1
    for a in range(nloc):
        for q in range(row_start[a] + 1, row_start[a + 1]):
            j = nb_j[q]
            g = gid[j]
            r = q - 1
            while r >= row_start[a] and gid[nb_j[r]] > g:
                nb_j[r + 1] = nb_j[r]
                r -= 1
            nb_j[r + 1] = j


@njit
def list_to_slots(nown, gid, row_start, nb_j, nb_s, nb_r, hist_n, hist_gid, hist_s):
    """Copy every non-zero spring of the list (tangential ``nb_s`` and rolling ``nb_r``) to the
    slots of its owned particles (partner gid and the six components, in the pair's
    lower-gid-first orientation). Returns False when a particle has more springs than
    slots."""
    nslot = hist_gid.shape[1]
    for i in range(nown):
        hist_n[i] = 0
    nloc = row_start.shape[0] - 1
    for a in range(nloc):
        for k in range(row_start[a], row_start[a + 1]):
            if nb_s[k, 0] == 0.0 and nb_s[k, 1] == 0.0 and nb_s[k, 2] == 0.0 and \
                    nb_r[k, 0] == 0.0 and nb_r[k, 1] == 0.0 and nb_r[k, 2] == 0.0:
                continue
            b = nb_j[k]
            for side in range(2):
                o = a if side == 0 else b
                if o >= nown:
                    continue
                h = hist_n[o]
                if h >= nslot:
                    return False
                hist_gid[o, h] = gid[b] if side == 0 else gid[a]
                for c in range(3):
                    hist_s[o, h, c] = nb_s[k, c]
                    hist_s[o, h, 3 + c] = nb_r[k, c]
                hist_n[o] = h + 1
    return True


@njit
def slots_to_list(nown, gid, row_start, nb_j, nb_s, nb_r, hist_n, hist_gid, hist_s):
    """The springs of a new list, from the slots of the pair's owned particle."""
    nloc = row_start.shape[0] - 1
    for a in range(nloc):
        for k in range(row_start[a], row_start[a + 1]):
            b = nb_j[k]
            o = a if a < nown else b
            partner = gid[b] if o == a else gid[a]
            for c in range(3):
                nb_s[k, c] = 0.0
                nb_r[k, c] = 0.0
            for h in range(hist_n[o]):
                if hist_gid[o, h] == partner:
                    for c in range(3):
                        nb_s[k, c] = hist_s[o, h, c]
                        nb_r[k, c] = hist_s[o, h, 3 + c]
                    break


@njit
def wall_masks(x, radius, nown, skin, wa, near):
    """For each owned particle, the walls it can reach before the next rebuild (a bit mask):
    within the skin, which particles and walls each use up to half of before a rebuild."""
    walls_p, walls_n = wa.p, wa.n
    for i in range(nown):
        mask = 0
        for k in range(walls_p.shape[0]):
            if wa.on[k]:
                if wa.kind[k] == CYLINDER:
                    q0, q1, q2, m0, m1, m2 = cylinder_plane(wa, k, x[i, 0], x[i, 1], x[i, 2])
                    dist = (x[i, 0] - q0) * m0 + (x[i, 1] - q1) * m1 + (x[i, 2] - q2) * m2
                else:
                    dist = (x[i, 0] - walls_p[k, 0]) * walls_n[k, 0] + \
                        (x[i, 1] - walls_p[k, 1]) * walls_n[k, 1] + \
                        (x[i, 2] - walls_p[k, 2]) * walls_n[k, 2]
                if dist < radius[i] + skin:
                    mask |= 1 << k
        near[i] = mask


@njit
def record_contact(rec, n, a, b, c0, c1, c2, f0, f1, f2):
    """Row ``n`` of a contact :data:`Record`: the two indices (particles, or particle and wall),
    the contact point and the force on the first."""
    rec.a[n] = a
    rec.b[n] = b
    rec.point[n, 0] = c0
    rec.point[n, 1] = c1
    rec.point[n, 2] = c2
    rec.force[n, 0] = f0
    rec.force[n, 1] = f1
    rec.force[n, 2] = f2


@njit
def add_pair_force(F, i, j, f0, f1, f2):
    """The force f on particle i and its reaction -f on particle j."""
    F[i, 0] += f0
    F[i, 1] += f1
    F[i, 2] += f2
    F[j, 0] -= f0
    F[j, 1] -= f1
    F[j, 2] -= f2


@njit
def weights(F, T, mass, gravity, nloc):
    """Every local particle's force set to its weight and its torque to zero: the start of the
    canonical sum."""
    for i in range(nloc):
        F[i, 0] = mass[i] * gravity[0]
        F[i, 1] = mass[i] * gravity[1]
        F[i, 2] = mass[i] * gravity[2]
        T[i, 0] = 0.0
        T[i, 1] = 0.0
        T[i, 2] = 0.0


# Pair contacts are computed in blocks of BLOCK touching pairs: a distance pass puts each
# touching pair's centre line, spring and indices into the next lane of the block's input rows
# (field f of lane c at ``inb[f * BLOCK + c]``), a gather adds its velocities, radii and masses,
# the contact law runs over the whole block in one branch-free loop that compiles to SIMD
# instructions, and a scatter adds the results to the particles in the canonical order.
BLOCK = 128
(I_B0, I_B1, I_B2, I_DV0, I_DV1, I_DV2, I_WI0, I_WI1, I_WI2, I_WJ0, I_WJ1, I_WJ2, I_RI, I_RJ,
 I_MI, I_MJ, I_S0, I_S1, I_S2) = range(19)
NIN = 19
(O_F0, O_F1, O_F2, O_TI0, O_TI1, O_TI2, O_TJ0, O_TJ1, O_TJ2, O_S0, O_S1, O_S2, O_ED, O_EF, O_EE,
 O_A0, O_A1, O_A2) = range(18)
NOUT = 18
S_CROSS = 3          # the cross-rank pair count's place in a block's sums, after the energies


@njit
def contact_block(inb, outb, estar, gstar, rt, mu, xi, xit, dt, limit, want_energy):
    """The contact law for every lane of a block (all BLOCK lanes, whatever is in the unused
    ones, so that each pair is computed by the same instructions wherever it falls): the force
    on the first particle, both torques, the new spring, the energies and the first particle's
    arm (contact point minus its centre)."""
    for c in range(BLOCK):
        b0 = inb[I_B0 * BLOCK + c]
        b1 = inb[I_B1 * BLOCK + c]
        b2 = inb[I_B2 * BLOCK + c]
        ri = inb[I_RI * BLOCK + c]
        rj = inb[I_RJ * BLOCK + c]
        mi = inb[I_MI * BLOCK + c]
        mj = inb[I_MJ * BLOCK + c]
        rsum = ri + rj
        dist = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        inv = 1.0 / dist
        d = rsum - dist
        n0 = b0 * inv
        n1 = b1 * inv
        n2 = b2 * inv
        li = ri - 0.5 * d
        lj = rj - 0.5 * d
        # velocity of j's contact point relative to i's: dv - (li w_i + lj w_j) x n
        a0 = li * inb[I_WI0 * BLOCK + c] + lj * inb[I_WJ0 * BLOCK + c]
        a1 = li * inb[I_WI1 * BLOCK + c] + lj * inb[I_WJ1 * BLOCK + c]
        a2 = li * inb[I_WI2 * BLOCK + c] + lj * inb[I_WJ2 * BLOCK + c]
        f0, f1, f2, s0, s1, s2, fn, ed, ef, ee = contact(
            d, n0, n1, n2, inb[I_DV0 * BLOCK + c] - (a1 * n2 - a2 * n1),
            inb[I_DV1 * BLOCK + c] - (a2 * n0 - a0 * n2),
            inb[I_DV2 * BLOCK + c] - (a0 * n1 - a1 * n0), inb[I_S0 * BLOCK + c],
            inb[I_S1 * BLOCK + c], inb[I_S2 * BLOCK + c], ri * rj / rsum, estar, gstar, rt,
            mi * mj / (mi + mj), mu, xi, xit, dt, limit, want_energy)
        # torques: (c - x_i) x f  and  (c - x_j) x (-f)
        c0 = n1 * f2 - n2 * f1
        c1 = n2 * f0 - n0 * f2
        c2 = n0 * f1 - n1 * f0
        outb[O_F0 * BLOCK + c] = f0
        outb[O_F1 * BLOCK + c] = f1
        outb[O_F2 * BLOCK + c] = f2
        outb[O_TI0 * BLOCK + c] = li * c0
        outb[O_TI1 * BLOCK + c] = li * c1
        outb[O_TI2 * BLOCK + c] = li * c2
        outb[O_TJ0 * BLOCK + c] = lj * c0
        outb[O_TJ1 * BLOCK + c] = lj * c1
        outb[O_TJ2 * BLOCK + c] = lj * c2
        outb[O_S0 * BLOCK + c] = s0
        outb[O_S1 * BLOCK + c] = s1
        outb[O_S2 * BLOCK + c] = s2
        outb[O_ED * BLOCK + c] = ed
        outb[O_EF * BLOCK + c] = ef
        outb[O_EE * BLOCK + c] = ee
        outb[O_A0 * BLOCK + c] = li * n0
        outb[O_A1 * BLOCK + c] = li * n1
        outb[O_A2 * BLOCK + c] = li * n2


@njit
def gather_block(inb, nc, lane_i, lane_j, v, w, radius, mass, shift):
    """The rest of the first ``nc`` lanes' input (velocities, radii, masses) from their
    particles; in a periodic run (``shift`` has rows) an image's velocity with its shift."""
    shifted = shift.shape[0] > 0
    for c in range(nc):
        i = np.uint64(lane_i[c])              # unsigned: no negative-index wraparound code
        j = np.uint64(lane_j[c])
        if shifted:
            inb[I_DV0 * BLOCK + c] = v[j, 0] + (shift[j, 3] - shift[i, 3]) - v[i, 0]
            inb[I_DV1 * BLOCK + c] = v[j, 1] + (shift[j, 4] - shift[i, 4]) - v[i, 1]
            inb[I_DV2 * BLOCK + c] = v[j, 2] + (shift[j, 5] - shift[i, 5]) - v[i, 2]
        else:
            inb[I_DV0 * BLOCK + c] = v[j, 0] - v[i, 0]
            inb[I_DV1 * BLOCK + c] = v[j, 1] - v[i, 1]
            inb[I_DV2 * BLOCK + c] = v[j, 2] - v[i, 2]
        inb[I_WI0 * BLOCK + c] = w[i, 0]
        inb[I_WI1 * BLOCK + c] = w[i, 1]
        inb[I_WI2 * BLOCK + c] = w[i, 2]
        inb[I_WJ0 * BLOCK + c] = w[j, 0]
        inb[I_WJ1 * BLOCK + c] = w[j, 1]
        inb[I_WJ2 * BLOCK + c] = w[j, 2]
        inb[I_RI * BLOCK + c] = radius[i]
        inb[I_RJ * BLOCK + c] = radius[j]
        inb[I_MI * BLOCK + c] = mass[i]
        inb[I_MJ * BLOCK + c] = mass[j]


@njit
def rolling_block(inb, outb, nc, lane_k, lane_i, lane_j, inertia, nb_r, prm, want_energy):
    """The rolling resistance of the first ``nc`` lanes of a computed block
    (``physics.hertz_mindlin.rolling``): its torques and energies added to the lanes' outputs,
    the rolling springs ``nb_r`` updated."""
    estar = prm[P_ESTAR]
    mur = prm[P_MUR]
    etar = prm[P_ETAR]
    dt = prm[P_DT]
    for c in range(nc):
        i = lane_i[c]
        j = lane_j[c]
        k = lane_k[c]
        b0 = inb[I_B0 * BLOCK + c]
        b1 = inb[I_B1 * BLOCK + c]
        b2 = inb[I_B2 * BLOCK + c]
        ri = inb[I_RI * BLOCK + c]
        rj = inb[I_RJ * BLOCK + c]
        mi = inb[I_MI * BLOCK + c]
        mj = inb[I_MJ * BLOCK + c]
        dist = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        n0 = b0 / dist
        n1 = b1 / dist
        n2 = b2 / dist
        rsum = ri + rj
        rstar = ri * rj / rsum
        kn = 2.0 * estar * math.sqrt(rstar * (rsum - dist))
        fn = -(outb[O_F0 * BLOCK + c] * n0 + outb[O_F1 * BLOCK + c] * n1 +
               outb[O_F2 * BLOCK + c] * n2)
        ir = 1.0 / (1.0 / (inertia[i] + mi * ri * ri) + 1.0 / (inertia[j] + mj * rj * rj))
        t0, t1, t2, m0, m1, m2, ed, ef, ee = rolling(
            n0, n1, n2, inb[I_WI0 * BLOCK + c] - inb[I_WJ0 * BLOCK + c],
            inb[I_WI1 * BLOCK + c] - inb[I_WJ1 * BLOCK + c],
            inb[I_WI2 * BLOCK + c] - inb[I_WJ2 * BLOCK + c], nb_r[k, 0], nb_r[k, 1], nb_r[k, 2],
            kn, fn, rstar, ir, mur, etar, dt, want_energy)
        nb_r[k, 0] = m0
        nb_r[k, 1] = m1
        nb_r[k, 2] = m2
        outb[O_TI0 * BLOCK + c] += t0
        outb[O_TI1 * BLOCK + c] += t1
        outb[O_TI2 * BLOCK + c] += t2
        outb[O_TJ0 * BLOCK + c] -= t0
        outb[O_TJ1 * BLOCK + c] -= t1
        outb[O_TJ2 * BLOCK + c] -= t2
        outb[O_ED * BLOCK + c] += ed
        outb[O_EF * BLOCK + c] += ef
        outb[O_EE * BLOCK + c] += ee


@njit
def scatter_block(outb, nc, lane_k, lane_i, lane_j, x, nown, nb_s, F, T, sums, record, rec,
                  first):
    """The first ``nc`` lanes of a computed block added to their particles in lane order (the
    canonical order), their springs stored, energies and cross-rank pairs summed into ``sums``
    (E_DAMP, E_FRIC, E_ELASTIC, S_CROSS), contacts recorded from row ``first`` on."""
    for c in range(nc):
        ii = lane_i[c]
        jj = lane_j[c]
        i = np.uint64(ii)                     # unsigned: no negative-index wraparound code
        j = np.uint64(jj)
        f0 = outb[O_F0 * BLOCK + c]
        f1 = outb[O_F1 * BLOCK + c]
        f2 = outb[O_F2 * BLOCK + c]
        add_pair_force(F, i, j, f0, f1, f2)
        T[i, 0] += outb[O_TI0 * BLOCK + c]
        T[i, 1] += outb[O_TI1 * BLOCK + c]
        T[i, 2] += outb[O_TI2 * BLOCK + c]
        T[j, 0] += outb[O_TJ0 * BLOCK + c]
        T[j, 1] += outb[O_TJ1 * BLOCK + c]
        T[j, 2] += outb[O_TJ2 * BLOCK + c]
        k = np.uint64(lane_k[c])
        nb_s[k, 0] = outb[O_S0 * BLOCK + c]
        nb_s[k, 1] = outb[O_S1 * BLOCK + c]
        nb_s[k, 2] = outb[O_S2 * BLOCK + c]
        mine = ii < nown
        if mine:
            sums[E_DAMP] += outb[O_ED * BLOCK + c]
            sums[E_FRIC] += outb[O_EF * BLOCK + c]
            sums[E_ELASTIC] += outb[O_EE * BLOCK + c]
        if mine != (jj < nown):
            sums[S_CROSS] += 1.0
        if record:
            record_contact(rec, first + c, ii, jj,
                           x[i, 0] + outb[O_A0 * BLOCK + c], x[i, 1] + outb[O_A1 * BLOCK + c],
                           x[i, 2] + outb[O_A2 * BLOCK + c], f0, f1, f2)


@njit
def pair_forces(x, v, w, radius, mass, inertia, gravity, nown, proc, row_start, nb_j, nb_s, nb_r,
                F, T, prm, energy, record, rec, counts, shift):
    """Weights, then every listed pair's force and torques added to both particles, springs
    updated.

    ``proc`` lists the local particles in gid order and each row is sorted by partner gid, so
    every particle gets its weight, then its pairs in its partners' gid order: the partners of
    lower gid as their rows are processed, then its own row. That order is the same whatever the
    local layout or the rank count. The touching pairs are gathered in that order into blocks
    (without branches: every entry is written to the next free lane, which only a touching pair
    keeps), each block's contact law is computed at once, and its lanes are added in order.
    Energies are counted by the rank that owns the pair's first particle. With ``record`` every
    touching pair's local indices, contact point and force on the first particle are written to
    the ``rec_*`` arrays. With rolling resistance (``prm[P_MUR] > 0``) each block's rolling
    torques are added before the scatter (``rolling_block``; rolling springs ``nb_r``). In a
    periodic run the second particle's position and velocity get the difference of the two
    particles' image shifts (``kernels.cell``).
    """
    nloc = row_start.shape[0] - 1
    dt = prm[P_DT]
    limit = prm[P_LIMIT] > 0.5
    estar = prm[P_ESTAR]
    gstar = prm[P_GSTAR]
    rt = prm[P_RT]
    mu = prm[P_MU]
    xi = prm[P_XI]
    xit = prm[P_XIT]
    rolls = prm[P_MUR] > 0.0
    shifted = shift.shape[0] > 0
    weights(F, T, mass, gravity, nloc)
    # every lane that is read has been written first: no need to clear the buffers
    inb = np.empty(NIN * BLOCK)
    outb = np.empty(NOUT * BLOCK)
    lane_k = np.empty(BLOCK, np.int64)
    lane_i = np.empty(BLOCK, np.int64)
    lane_j = np.empty(BLOCK, np.int64)
    sums = np.zeros(4)
    # the distance pass's input rows, indexed unsigned (no negative-index wraparound code)
    in_b0 = inb[I_B0 * BLOCK:(I_B0 + 1) * BLOCK]
    in_b1 = inb[I_B1 * BLOCK:(I_B1 + 1) * BLOCK]
    in_b2 = inb[I_B2 * BLOCK:(I_B2 + 1) * BLOCK]
    in_s0 = inb[I_S0 * BLOCK:(I_S0 + 1) * BLOCK]
    in_s1 = inb[I_S1 * BLOCK:(I_S1 + 1) * BLOCK]
    in_s2 = inb[I_S2 * BLOCK:(I_S2 + 1) * BLOCK]
    npair = 0
    c = 0
    for p in range(nloc):
        i = np.uint64(proc[p])
        k0 = row_start[i]
        k1 = row_start[i + np.uint64(1)]
        if k0 == k1:
            continue
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ri = radius[i]
        for kk in range(k0, k1):
            k = np.uint64(kk)                 # unsigned: no negative-index wraparound code
            j = np.uint64(nb_j[k])
            if shifted:
                b0 = x[j, 0] + (shift[j, 0] - shift[i, 0]) - xi0
                b1 = x[j, 1] + (shift[j, 1] - shift[i, 1]) - xi1
                b2 = x[j, 2] + (shift[j, 2] - shift[i, 2]) - xi2
            else:
                b0 = x[j, 0] - xi0
                b1 = x[j, 1] - xi1
                b2 = x[j, 2] - xi2
            rsum = ri + radius[j]
            touch = b0 * b0 + b1 * b1 + b2 * b2 < rsum * rsum
            u = np.uint64(c)
            in_b0[u] = b0
            in_b1[u] = b1
            in_b2[u] = b2
            s0 = nb_s[k, 0]
            s1 = nb_s[k, 1]
            s2 = nb_s[k, 2]
            in_s0[u] = s0
            in_s1[u] = s1
            in_s2[u] = s2
            # a pair apart loses its spring; a touching pair's is rewritten by the scatter
            nb_s[k, 0] = s0 if touch else 0.0
            nb_s[k, 1] = s1 if touch else 0.0
            nb_s[k, 2] = s2 if touch else 0.0
            if rolls and not touch:
                nb_r[k, 0] = 0.0
                nb_r[k, 1] = 0.0
                nb_r[k, 2] = 0.0
            lane_k[u] = k
            lane_i[u] = i
            lane_j[u] = j
            c += 1 if touch else 0
            if c == BLOCK:
                gather_block(inb, c, lane_i, lane_j, v, w, radius, mass, shift)
                contact_block(inb, outb, estar, gstar, rt, mu, xi, xit, dt, limit, record)
                if rolls:
                    rolling_block(inb, outb, c, lane_k, lane_i, lane_j, inertia, nb_r, prm,
                                  record)
                scatter_block(outb, c, lane_k, lane_i, lane_j, x, nown, nb_s, F, T, sums,
                              record, rec, npair)
                npair += c
                c = 0
    if c:
        gather_block(inb, c, lane_i, lane_j, v, w, radius, mass, shift)
        contact_block(inb, outb, estar, gstar, rt, mu, xi, xit, dt, limit, record)
        if rolls:
            rolling_block(inb, outb, c, lane_k, lane_i, lane_j, inertia, nb_r, prm, record)
        scatter_block(outb, c, lane_k, lane_i, lane_j, x, nown, nb_s, F, T, sums, record,
                      rec, npair)
        npair += c
    energy[E_DAMP] += sums[E_DAMP]
    energy[E_FRIC] += sums[E_FRIC]
    if record:
        energy[E_ELASTIC] = sums[E_ELASTIC]
    counts[C_PAIRS] = npair
    counts[C_CROSS] = int(sums[S_CROSS])


@njit
def wall_rolling(whist, T, i, k, n0, n1, n2, w, kn, fn, rr, ir, prm, want_energy):
    """The rolling resistance of particle i's contact with wall k (normal n, from the particle
    to the wall; rolling radius ``rr``, moment of inertia about the contact ``ir``): its couple
    added to ``T[i]``, its spring ``whist[i, k, 3:6]`` updated. Returns the step's energies
    (damping, friction, elastic)."""
    t0, t1, t2, r0, r1, r2, ed, ef, ee = rolling(
        n0, n1, n2, w[i, 0], w[i, 1], w[i, 2], whist[i, k, 3], whist[i, k, 4], whist[i, k, 5],
        kn, fn, rr, ir, prm[P_MUR], prm[P_ETAR], prm[P_DT], want_energy)
    whist[i, k, 3] = r0
    whist[i, k, 4] = r1
    whist[i, k, 5] = r2
    T[i, 0] += t0
    T[i, 1] += t1
    T[i, 2] += t2
    return ed, ef, ee


@njit
def wall_forces(x, v, w, radius, mass, inertia, nown, near, whist, wa, F, T, prm, energy, record,
                rec_w, counts):
    """Contacts of the owned particles with the walls in their masks, added in wall order; a
    moving wall's speed enters the contacts' relative velocity; ``wa.sums`` gets each wall's
    sums of this step. ``whist[i, k]`` holds the contact's tangential spring (0-2) and rolling
    spring (3-5, with rolling resistance)."""
    walls_p, walls_n, sums = wa.p, wa.n, wa.sums
    sums[:] = 0.0
    estar_w = prm[P_ESTAR_W]
    dt = prm[P_DT]
    limit = prm[P_LIMIT] > 0.5
    nwall = 0
    nw = walls_p.shape[0]
    e_el = 0.0
    e_damp = 0.0
    e_fric = 0.0
    rolls = prm[P_MUR] > 0.0
    for i in range(nown):
        mask = near[i]
        if mask == 0:
            continue
        for k in range(nw):
            if not (mask >> k) & 1:
                continue
            # inward unit normal m; the contact normal from the particle to the wall is -m
            if wa.kind[k] == CYLINDER:           # the tangent plane at the particle's azimuth
                q0, q1, q2, m0, m1, m2 = cylinder_plane(wa, k, x[i, 0], x[i, 1], x[i, 2])
                dist = (x[i, 0] - q0) * m0 + (x[i, 1] - q1) * m1 + (x[i, 2] - q2) * m2
            else:
                m0 = walls_n[k, 0]
                m1 = walls_n[k, 1]
                m2 = walls_n[k, 2]
                dist = (x[i, 0] - walls_p[k, 0]) * m0 + (x[i, 1] - walls_p[k, 1]) * m1 + \
                    (x[i, 2] - walls_p[k, 2]) * m2
            d = radius[i] - dist
            if d <= 0.0:
                for c in range(6):
                    whist[i, k, c] = 0.0
                continue
            n0 = -m0
            n1 = -m1
            n2 = -m2
            li = radius[i] - 0.5 * d
            vi0 = v[i, 0] + (w[i, 1] * n2 - w[i, 2] * n1) * li
            vi1 = v[i, 1] + (w[i, 2] * n0 - w[i, 0] * n2) * li
            vi2 = v[i, 2] + (w[i, 0] * n1 - w[i, 1] * n0) * li
            u0 = -vi0
            u1 = -vi1
            u2 = -vi2
            if wa.speed[k] != 0.0:               # the wall's velocity, along its normal m
                u0 += wa.speed[k] * m0
                u1 += wa.speed[k] * m1
                u2 += wa.speed[k] * m2
            f0, f1, f2, s0, s1, s2, fn, ed, ef, ee = contact(
                d, n0, n1, n2, u0, u1, u2, whist[i, k, 0], whist[i, k, 1],
                whist[i, k, 2], radius[i], prm[P_ESTAR_W], prm[P_GSTAR_W], prm[P_RT_W], mass[i],
                prm[P_MU_W], prm[P_XI], prm[P_XIT], dt, limit, record)
            whist[i, k, 0] = s0
            whist[i, k, 1] = s1
            whist[i, k, 2] = s2
            e_damp += ed
            e_fric += ef
            e_el += ee
            F[i, 0] += f0
            F[i, 1] += f1
            F[i, 2] += f2
            T[i, 0] += li * (n1 * f2 - n2 * f1)
            T[i, 1] += li * (n2 * f0 - n0 * f2)
            T[i, 2] += li * (n0 * f1 - n1 * f0)
            kn = 2.0 * estar_w * math.sqrt(radius[i] * d)
            if rolls:
                ed, ef, ee = wall_rolling(whist, T, i, k, n0, n1, n2, w, kn, fn, radius[i],
                                          inertia[i] + mass[i] * radius[i] ** 2, prm, record)
                e_damp += ed
                e_fric += ef
                e_el += ee
            wall_sum(sums, k, f0, f1, f2, m0, m1, m2, kn, mass[i], prm[P_XI], dt)
            if record:
                record_contact(rec_w, nwall, i, k, x[i, 0] + li * n0,
                               x[i, 1] + li * n1, x[i, 2] + li * n2, f0, f1, f2)
            nwall += 1
    energy[E_DAMP] += e_damp
    energy[E_FRIC] += e_fric
    if record:
        energy[E_ELASTIC] += e_el
    counts[C_WALLS] = nwall


@njit
def wall_sum(sums, k, f0, f1, f2, m0, m1, m2, kn, mass, xi, dt):
    """One wall contact into its wall's sums: the force on the particle, its normal part along
    the wall's inward normal ``m`` there, and the normal force that one step of the wall at unit
    speed adds to it: ``k_n dt`` by the overlap (``k_n`` the stiffness dF/d(overlap)) plus
    ``c_n`` by the damping (``c_n = 2 xi sqrt(m k_n)``)."""
    sums[k, W_FX] += f0
    sums[k, W_FY] += f1
    sums[k, W_FZ] += f2
    sums[k, W_FN] += f0 * m0 + f1 * m1 + f2 * m2
    sums[k, W_STIFF] += kn * dt + 2.0 * xi * math.sqrt(mass * kn)
    sums[k, W_COUNT] += 1.0


@njit
def cylinder_plane(wa, k, x0, x1, x2):
    """The tangent plane of cylinder wall ``k`` at the azimuth of the point x: a point of it
    (on the cylinder, at x's height) and its inward unit normal (towards the axis)."""
    d0 = x0 - wa.p[k, 0]
    d1 = x1 - wa.p[k, 1]
    rho = math.sqrt(d0 * d0 + d1 * d1)
    if rho > 0.0:
        u0 = d0 / rho
        u1 = d1 / rho
    else:
        u0 = 1.0
        u1 = 0.0
    r = wa.rad[k]
    return wa.p[k, 0] + r * u0, wa.p[k, 1] + r * u1, x2, -u0, -u1, 0.0


@njit
def table_value(t, tt, tv, n):
    """A piecewise-linear table of ``n`` points (``tt`` times, ascending; ``tv`` values) at
    time ``t``: held at its first and last value outside them."""
    if t <= tt[0] or n == 1:
        return tv[0]
    for m in range(1, n):
        if t < tt[m]:
            f = (t - tt[m - 1]) / (tt[m] - tt[m - 1])
            return tv[m - 1] + f * (tv[m] - tv[m - 1])
    return tv[n - 1]


@njit
def wall_area(p, k, kind, rad):
    """The area of wall ``k`` now: a box face's is the product of the box's extents (from the
    walls' current positions) along the two other axes; a cylinder's, its circumference times
    the height between the floor and lid planes."""
    if kind[k] == CYLINDER:
        return 2.0 * math.pi * rad[k] * (p[5, 2] - p[4, 2])
    a = k // 2
    area = 1.0
    for b in range(3):
        if b != a:
            area *= p[2 * b + 1, b] - p[2 * b, b]
    return area


@njit
def wall_stress(wa, k):
    """The normal stress wall ``k`` applies now (Pa, compression positive): the normal force
    of its contacts on the particles over its area."""
    return wa.sums[k, W_FN] / wall_area(wa.p, k, wa.kind, wa.rad)


@njit
def wall_speeds(wa, t, dt):
    """The speed of each moving wall for the next step: a MOVING wall's from its table at time
    ``t``; a SERVO wall's towards its target stress (the table at ``t``), by a
    proportional-integral law on the stress error ``e`` (target - stress now): with
    ``u_e = e A / S``, the speed that would correct the whole error in one step (``S``, the
    contacts' ``W_STIFF`` sum: the normal force one step at unit speed adds), the speed is
    ``gain u_e`` plus an integral of ``SERVO_INTEGRAL gain u_e`` over the steps, which removes
    the lasting error a proportional law leaves while the sample moves (a triaxial sample
    bulging against its side walls). Within ``vmax`` (the integral too); at ``vmax`` towards
    the sample while the wall has no contact."""
    for k in range(wa.p.shape[0]):
        if wa.mode[k] == MOVING:
            wa.speed[k] = table_value(t, wa.tt[k], wa.tv[k], wa.tn[k])
        elif wa.mode[k] == SERVO:
            target = table_value(t, wa.tt[k], wa.tv[k], wa.tn[k])
            stiff = wa.sums[k, W_STIFF]
            vmax = wa.vmax[k]
            if stiff > 0.0:
                ue = (target - wall_stress(wa, k)) * wall_area(wa.p, k, wa.kind, wa.rad) / stiff
                wa.integral[k] = min(max(wa.integral[k] + SERVO_INTEGRAL * wa.gain[k] * ue,
                                         -vmax), vmax)
                u = wa.integral[k] + wa.gain[k] * ue
            else:
                wa.integral[k] = 0.0
                u = vmax if target > 0.0 else 0.0
            wa.speed[k] = min(max(u, -vmax), vmax)


@njit
def move_walls(wa, dt):
    """Each moving wall one step along its normal; returns the largest travel of a wall since
    the last list build."""
    most = 0.0
    for k in range(wa.p.shape[0]):
        u = wa.speed[k]
        if u != 0.0:
            for a in range(3):
                wa.p[k, a] += u * dt * wa.n[k, a]
            wa.travel[k] += abs(u) * dt
        most = max(most, wa.travel[k])
    return most


@njit
def check_finite(F, T, nown, counts):
    """Status OK, or NOT_FINITE naming the first owned particle with a non-finite force or
    torque."""
    for i in range(nown):
        for a in range(3):
            if not (math.isfinite(F[i, a]) and math.isfinite(T[i, a])):
                counts[C_STATUS] = NOT_FINITE
                counts[C_PARTICLE] = i
                return
    counts[C_STATUS] = OK


@njit
def force_step(x, v, w, radius, mass, inertia, gravity, nown, proc, row_start, nb_j, nb_s, nb_r,
               near, whist, wa, F, T, prm, energy, record, rec, rec_w, counts, shift):
    """All forces and torques of the owned particles (gravity, pairs, walls); the status in
    ``counts[C_STATUS]`` (NOT_FINITE names the particle in ``counts[C_PARTICLE]``)."""
    pair_forces(x, v, w, radius, mass, inertia, gravity, nown, proc, row_start, nb_j, nb_s, nb_r,
                F, T, prm, energy, record, rec, counts, shift)
    wall_forces(x, v, w, radius, mass, inertia, nown, near, whist, wa, F, T, prm, energy, record,
                rec_w, counts)
    check_finite(F, T, nown, counts)


@exact_njit
def damped(f, v, alpha):
    """Cundall's local non-viscous damping of one component of a particle's total force (or
    torque) ``f`` against its velocity (angular velocity) ``v``: ``f (1 - alpha sign(f v))``,
    so the force is weakened while it does work and strengthened while it brakes; unchanged
    when ``f`` or ``v`` is zero (a particle at rest, or one in free flight)."""
    s = f * v
    if s > 0.0:
        return f * (1.0 - alpha)
    if s < 0.0:
        return f * (1.0 + alpha)
    return f


@exact_njit
def damped_pair(f, t, v, w, alpha, h):
    """One component of a particle's force ``f`` and torque ``t`` as a kick of ``h`` uses them:
    with local damping ``alpha > 0``, each :func:`damped` against its velocity ``v`` (angular
    velocity ``w``); and the work the damping removes, ``alpha (|f v| + |t w|) h``."""
    if alpha > 0.0:
        return damped(f, v, alpha), damped(t, w, alpha), \
            alpha * (abs(f * v) + abs(t * w)) * h
    return f, t, 0.0


@exact_njit
def kick(v, w, F, T, mass, inertia, nown, h, alpha, energy):
    """Half (or whole) kick of the owned particles: v += F/m h, w += T/I h (spheres: no
    gyroscopic term). With local damping ``alpha > 0`` each component of F and T is
    :func:`damped` first and the work it removes (``alpha |f v| h``) is added to
    ``energy[E_DAMP]``."""
    e = 0.0
    for i in range(nown):
        im = h / mass[i]
        ii = h / inertia[i]
        for a in range(3):
            f, t, work = damped_pair(F[i, a], T[i, a], v[i, a], w[i, a], alpha, h)
            e += work
            v[i, a] += f * im
            w[i, a] += t * ii
    energy[E_DAMP] += e


@exact_njit
def kick_drift(x, v, w, F, T, mass, inertia, nown, h, dt, x_ref, half2, alpha, energy):
    """A half kick (as :func:`kick`) then a drift of the owned particles, in one pass. Returns
    True when one has moved more than half the skin (``half2`` is its square) since the last
    rebuild."""
    far = False
    e = 0.0
    for i in range(nown):
        im = h / mass[i]
        ii = h / inertia[i]
        for a in range(3):
            f, t, work = damped_pair(F[i, a], T[i, a], v[i, a], w[i, a], alpha, h)
            e += work
            v[i, a] += f * im
            w[i, a] += t * ii
            x[i, a] += v[i, a] * dt
        d0 = x[i, 0] - x_ref[i, 0]
        d1 = x[i, 1] - x_ref[i, 1]
        d2 = x[i, 2] - x_ref[i, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > half2:
            far = True
    energy[E_DAMP] += e
    return far


@njit
def rest_sums(v, F, mass, nown, gravity):
    """(sum of |v|^2, largest |sum of forces| / (m |g|)) over the owned particles."""
    g = math.sqrt(gravity[0] ** 2 + gravity[1] ** 2 + gravity[2] ** 2)
    if g == 0.0:
        g = 1.0
    s = 0.0
    worst = 0.0
    for i in range(nown):
        s += v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2
        f = math.sqrt(F[i, 0] ** 2 + F[i, 1] ** 2 + F[i, 2] ** 2) / (mass[i] * g)
        if f > worst:
            worst = f
    return s, worst


@njit
def pack_state(idx, x, v, w, out):
    """Rows (x, v, w) of the particles ``idx`` into ``out`` (the per-step ghost message)."""
    for r in range(idx.shape[0]):
        i = idx[r]
        for a in range(3):
            out[r, a] = x[i, a]
            out[r, 3 + a] = v[i, a]
            out[r, 6 + a] = w[i, a]


@njit
def unpack_state(rows, x, v, w, first):
    """Received rows (x, v, w) into the ghosts from local index ``first`` on."""
    for r in range(rows.shape[0]):
        i = first + r
        for a in range(3):
            x[i, a] = rows[r, a]
            v[i, a] = rows[r, 3 + a]
            w[i, a] = rows[r, 6 + a]
