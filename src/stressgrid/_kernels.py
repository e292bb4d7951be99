"""Compiled accumulation loops (numba). One pass over contacts and one over particles.

The per-cell buffer has ``NT`` tensor slots of 9 components (row-major ``[i, j]``) followed by
``NS`` scalars; see :mod:`stressgrid.sums` for their meaning. Kernels only add into the buffer,
so partial sums over contact chunks or MPI ranks are merged by addition.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# tensor slots
S_IN, S_EX, D_EX, MGA, MA, TROT, FAB, KIN = range(8)
NT = 8
# scalar slots (offsets after the tensors)
C_COUNT, C_SOLID, C_MASS, C_PX, C_PY, C_PZ, C_SIDES, C_INTERNAL, C_EXTERNAL, C_WALL = range(10)
NS = 10
WIDTH = 9 * NT + NS

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _wrap(d, period):
    for a in range(3):
        L = period[a]
        if L > 0.0:
            d[a] -= L * math.floor(d[a] / L + 0.5)


@_jit
def _add_force_torque(F, tau, count, p, d, fx, fy, fz):
    F[p, 0] += fx
    F[p, 1] += fy
    F[p, 2] += fz
    tau[p, 0] += d[1] * fz - d[2] * fy
    tau[p, 1] += d[2] * fx - d[0] * fz
    tau[p, 2] += d[0] * fy - d[1] * fx
    count[p] += 1


@_jit
def force_torque(n, ci, cj, cpoint, cforce, wi, wpoint, wforce, x, period):
    """Sum of contact forces, torques about the centroid and contact counts per particle."""
    F = np.zeros((n, 3))
    tau = np.zeros((n, 3))
    count = np.zeros(n, np.int64)
    force_torque_into(F, tau, count, ci, cj, cpoint, cforce, wi, wpoint, wforce, x, period)
    return F, tau, count


@_jit
def force_torque_into(F, tau, count, ci, cj, cpoint, cforce, wi, wpoint, wforce, x, period):
    """:func:`force_torque` added into given arrays (contacts first, then walls), so chunks of
    contacts summed one after the other give bitwise the sums of one pass."""
    d = np.empty(3)
    for k in range(ci.shape[0]):
        for side in range(2):
            p = ci[k] if side == 0 else cj[k]
            s = 1.0 if side == 0 else -1.0
            for a in range(3):
                d[a] = cpoint[k, a] - x[p, a]
            _wrap(d, period)
            _add_force_torque(F, tau, count, p, d, s * cforce[k, 0], s * cforce[k, 1],
                              s * cforce[k, 2])
    for k in range(wi.shape[0]):
        p = wi[k]
        for a in range(3):
            d[a] = wpoint[k, a] - x[p, a]
        _wrap(d, period)
        _add_force_torque(F, tau, count, p, d, wforce[k, 0], wforce[k, 1], wforce[k, 2])


@_jit
def _add_outer(buf, cell, base, f0, f1, f2, d0, d1, d2, s):
    buf[cell, base + 0] += s * f0 * d0
    buf[cell, base + 1] += s * f0 * d1
    buf[cell, base + 2] += s * f0 * d2
    buf[cell, base + 3] += s * f1 * d0
    buf[cell, base + 4] += s * f1 * d1
    buf[cell, base + 5] += s * f1 * d2
    buf[cell, base + 6] += s * f2 * d0
    buf[cell, base + 7] += s * f2 * d1
    buf[cell, base + 8] += s * f2 * d2


@_jit
def _add_fabric(buf, cell, n0, n1, n2, weight):
    base = 9 * FAB
    _add_outer(buf, cell, base, n0, n1, n2, n0, n1, n2, weight)


@_jit
def _unit(d0, d1, d2):
    dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if dn > 0.0:
        return d0 / dn, d1 / dn, d2 / dn
    return 0.0, 0.0, 0.0


@_jit
def _external_side(buf, cell, x, p, d, f0, f1, f2, s, origin):
    _add_outer(buf, cell, 9 * S_EX, f0, f1, f2, d[0], d[1], d[2], s)
    _add_outer(buf, cell, 9 * D_EX, f0, f1, f2, x[p, 0] + d[0] - origin[0],
               x[p, 1] + d[1] - origin[1], x[p, 2] + d[2] - origin[2], s)


@_jit
def _sides_in(pcell, owned, x, ci, cj, cpoint, cforce, normal, use_normal, wi, wpoint, wforce,
              origin, period, buf, lo, hi):
    """Add every contact side of an owned particle in a cell of ``[lo, hi)`` to that cell's
    sums.

    A particle–particle contact has two sides: (i, f) and (j, -f). A side is *internal* when the
    other particle is in the same cell; its ``f ⊗ (c - x_p)`` goes to ``S_IN`` (the two sides of
    an internal contact add up to ``f ⊗ (x_j - x_i)``, Weber's term). Other sides are external and
    go to ``S_EX`` and, with the contact point measured from the origin, to ``D_EX``. Each side
    adds ``n ⊗ n`` to the fabric sum (``n`` the contact normal, or the direction from the centroid
    to the contact point when no normal is given).

    Each cell's sums are added in contact order whatever ``[lo, hi)`` is, so splitting the cells
    into ranges (one a thread) gives bitwise the sums of one pass over all cells.
    """
    di = np.empty(3)
    dj = np.empty(3)
    sc = 9 * NT
    for k in range(ci.shape[0]):
        i = ci[k]
        j = cj[k]
        celli = pcell[i]
        cellj = pcell[j]
        usei = celli >= lo and celli < hi and owned[i]
        usej = cellj >= lo and cellj < hi and owned[j]
        if not (usei or usej):
            continue
        f0 = cforce[k, 0]
        f1 = cforce[k, 1]
        f2 = cforce[k, 2]
        for a in range(3):
            di[a] = cpoint[k, a] - x[i, a]
            dj[a] = cpoint[k, a] - x[j, a]
        _wrap(di, period)
        _wrap(dj, period)
        if use_normal:
            n0, n1, n2 = normal[k, 0], normal[k, 1], normal[k, 2]
        if celli == cellj and usei and usej:
            # internal, both sides at once: f ⊗ (d_i - d_j) = f ⊗ l
            _add_outer(buf, celli, 9 * S_IN, f0, f1, f2, di[0] - dj[0], di[1] - dj[1],
                       di[2] - dj[2], 1.0)
            buf[celli, sc + C_INTERNAL] += 1.0
            buf[celli, sc + C_SIDES] += 2.0
            if use_normal:
                _add_fabric(buf, celli, n0, n1, n2, 2.0)
            else:
                n0, n1, n2 = _unit(di[0], di[1], di[2])
                _add_fabric(buf, celli, n0, n1, n2, 1.0)
                n0, n1, n2 = _unit(dj[0], dj[1], dj[2])
                _add_fabric(buf, celli, n0, n1, n2, 1.0)
            continue
        if usei:
            if celli == cellj:
                _add_outer(buf, celli, 9 * S_IN, f0, f1, f2, di[0], di[1], di[2], 1.0)
                buf[celli, sc + C_INTERNAL] += 0.5
            else:
                _external_side(buf, celli, x, i, di, f0, f1, f2, 1.0, origin)
                buf[celli, sc + C_EXTERNAL] += 1.0
            buf[celli, sc + C_SIDES] += 1.0
            if not use_normal:
                n0, n1, n2 = _unit(di[0], di[1], di[2])
            _add_fabric(buf, celli, n0, n1, n2, 1.0)
        if usej:
            if celli == cellj:
                _add_outer(buf, cellj, 9 * S_IN, f0, f1, f2, dj[0], dj[1], dj[2], -1.0)
                buf[cellj, sc + C_INTERNAL] += 0.5
            else:
                _external_side(buf, cellj, x, j, dj, f0, f1, f2, -1.0, origin)
                buf[cellj, sc + C_EXTERNAL] += 1.0
            buf[cellj, sc + C_SIDES] += 1.0
            if not use_normal:
                n0, n1, n2 = _unit(dj[0], dj[1], dj[2])
            _add_fabric(buf, cellj, n0, n1, n2, 1.0)
    d = np.empty(3)
    for k in range(wi.shape[0]):
        p = wi[k]
        cell = pcell[p]
        if cell < lo or cell >= hi or not owned[p]:
            continue
        for a in range(3):
            d[a] = wpoint[k, a] - x[p, a]
        _wrap(d, period)
        _external_side(buf, cell, x, p, d, wforce[k, 0], wforce[k, 1], wforce[k, 2], 1.0,
                       origin)
        buf[cell, sc + C_WALL] += 1.0


@_jit
def accumulate_sides(pcell, owned, x, ci, cj, cpoint, cforce, normal, use_normal,
                     wi, wpoint, wforce, origin, period, buf):
    """Add every contact side of an owned particle in a cell to that cell's sums (one thread;
    see :func:`_sides_in`)."""
    _sides_in(pcell, owned, x, ci, cj, cpoint, cforce, normal, use_normal, wi, wpoint, wforce,
              origin, period, buf, 0, buf.shape[0])


@numba.njit(cache=True, nogil=True, parallel=True)
def accumulate_sides_parallel(pcell, owned, x, ci, cj, cpoint, cforce, normal, use_normal,
                              wi, wpoint, wforce, origin, period, buf, parts):
    """:func:`accumulate_sides` on every thread: the cells are split into ``parts`` ranges of
    consecutive cells, and each range's sides are summed by one thread, which scans every
    contact but adds only its own cells' sides. A cell's sums are made by one thread in contact
    order, so the result is bitwise that of the one-thread pass, whatever ``parts`` and the
    number of threads (no atomics, no merging)."""
    n = buf.shape[0]
    for t in numba.prange(parts):
        lo = (n * t) // parts
        hi = (n * (t + 1)) // parts
        _sides_in(pcell, owned, x, ci, cj, cpoint, cforce, normal, use_normal, wi, wpoint,
                  wforce, origin, period, buf, lo, hi)


@_jit
def grid_cells(x, lo, hi, spacing, shape):
    """Flat cell number of each position (half-open cells, last closed), -1 outside."""
    n = x.shape[0]
    out = np.empty(n, np.int64)
    for p in range(n):
        flat = 0
        inside = True
        for a in range(3):
            v = x[p, a]
            if not (v >= lo[a] and v <= hi[a]):
                inside = False
                break
            k = int(math.floor((v - lo[a]) / spacing[a]))
            if k >= shape[a] or v == hi[a]:
                k = shape[a] - 1
            if k < 0:
                k = 0
            flat = flat * shape[a] + k
        out[p] = flat if inside else -1
    return out


@_jit
def accumulate_particles(pcell, owned, x, mass, vol, v, need_kin, acc, need_acc, w, dw, chi,
                         need_rot, g, origin, buf):
    """Add each owned particle's own terms: counts, volume and mass; when asked for, momentum and
    ``m v ⊗ v`` (kinetic term), ``m (x-o) ⊗ (g-a)`` and ``m (x-o) ⊗ a`` (accelerations), and
    Nicot's rotational term ``T``."""
    sc = 9 * NT
    r = np.empty(3)
    T = np.empty((3, 3))
    for p in range(x.shape[0]):
        cell = pcell[p]
        if cell < 0 or not owned[p]:
            continue
        row = buf[cell]
        m = mass[p]
        row[sc + C_COUNT] += 1.0
        row[sc + C_SOLID] += vol[p]
        row[sc + C_MASS] += m
        if need_kin:
            for a in range(3):
                row[sc + C_PX + a] += m * v[p, a]
                for b in range(3):
                    row[9 * KIN + 3 * a + b] += m * v[p, a] * v[p, b]
        if need_acc:
            for a in range(3):
                r[a] = x[p, a] - origin[a]
            for a in range(3):
                for b in range(3):
                    row[9 * MGA + 3 * a + b] += m * r[a] * (g[b] - acc[p, b])
                    row[9 * MA + 3 * a + b] += m * r[a] * acc[p, b]
        if need_rot:
            w2 = w[p, 0] ** 2 + w[p, 1] ** 2 + w[p, 2] ** 2
            for j in range(3):
                # column j: dw x chi[j, :] + w (chi w)_j - |w|^2 chi[:, j]
                u0 = chi[p, j, 0]
                u1 = chi[p, j, 1]
                u2 = chi[p, j, 2]
                cw = u0 * w[p, 0] + u1 * w[p, 1] + u2 * w[p, 2]
                T[0, j] = dw[p, 1] * u2 - dw[p, 2] * u1 + w[p, 0] * cw - w2 * chi[p, 0, j]
                T[1, j] = dw[p, 2] * u0 - dw[p, 0] * u2 + w[p, 1] * cw - w2 * chi[p, 1, j]
                T[2, j] = dw[p, 0] * u1 - dw[p, 1] * u0 + w[p, 2] * cw - w2 * chi[p, 2, j]
            for a in range(3):
                for b in range(3):
                    row[9 * TROT + 3 * a + b] += T[a, b]


@_jit
def extent(x, half):
    """(lo, hi) of the boxes x ± half over all particles."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for p in range(x.shape[0]):
        for a in range(3):
            v = x[p, a] - half[p, a]
            if v < lo[a]:
                lo[a] = v
            v = x[p, a] + half[p, a]
            if v > hi[a]:
                hi[a] = v
    return lo, hi


@_jit
def angular_acceleration(inertia, tau, w):
    """Solve ``I dw = tau - w x (I w)`` per particle (3x3, Cramer's rule)."""
    n = tau.shape[0]
    out = np.empty((n, 3))
    for p in range(n):
        I = inertia[p]
        iw0 = I[0, 0] * w[p, 0] + I[0, 1] * w[p, 1] + I[0, 2] * w[p, 2]
        iw1 = I[1, 0] * w[p, 0] + I[1, 1] * w[p, 1] + I[1, 2] * w[p, 2]
        iw2 = I[2, 0] * w[p, 0] + I[2, 1] * w[p, 1] + I[2, 2] * w[p, 2]
        r0 = tau[p, 0] - (w[p, 1] * iw2 - w[p, 2] * iw1)
        r1 = tau[p, 1] - (w[p, 2] * iw0 - w[p, 0] * iw2)
        r2 = tau[p, 2] - (w[p, 0] * iw1 - w[p, 1] * iw0)
        c00 = I[1, 1] * I[2, 2] - I[1, 2] * I[2, 1]
        c01 = I[0, 2] * I[2, 1] - I[0, 1] * I[2, 2]
        c02 = I[0, 1] * I[1, 2] - I[0, 2] * I[1, 1]
        c10 = I[1, 2] * I[2, 0] - I[1, 0] * I[2, 2]
        c11 = I[0, 0] * I[2, 2] - I[0, 2] * I[2, 0]
        c12 = I[0, 2] * I[1, 0] - I[0, 0] * I[1, 2]
        c20 = I[1, 0] * I[2, 1] - I[1, 1] * I[2, 0]
        c21 = I[0, 1] * I[2, 0] - I[0, 0] * I[2, 1]
        c22 = I[0, 0] * I[1, 1] - I[0, 1] * I[1, 0]
        det = I[0, 0] * c00 + I[0, 1] * c10 + I[0, 2] * c20
        out[p, 0] = (c00 * r0 + c01 * r1 + c02 * r2) / det
        out[p, 1] = (c10 * r0 + c11 * r1 + c12 * r2) / det
        out[p, 2] = (c20 * r0 + c21 * r1 + c22 * r2) / det
    return out


# formula codes, in the order of stressgrid.FORMULAS
WEBER, DRESCHER, BAGI, DESAXCE, NICOT, NICOT2, DESAXCE2 = range(7)


@_jit
def combine(buf, code, volume):
    """``sigma`` per cell, ``(ncell, 3, 3)``, of one formula from the per-cell sums
    (docs/formulas.md):

    weber ``S_in``; drescher ``D_ex``; bagi ``S_in + S_ex``; desaxce ``D_ex^T + MGA - T^T``;
    nicot ``S_in - T``; nicot2 ``S_in + S_ex - T``; desaxce2 ``S_in + S_ex - MA - T^T``;
    each divided by the cell volume.
    """
    n = buf.shape[0]
    out = np.empty((n, 3, 3))
    for c in range(n):
        inv = 1.0 / volume[c]
        for a in range(3):
            for b in range(3):
                ab = 3 * a + b
                ba = 3 * b + a
                s_in = buf[c, 9 * S_IN + ab]
                s_ex = buf[c, 9 * S_EX + ab]
                if code == WEBER:
                    v = s_in
                elif code == DRESCHER:
                    v = buf[c, 9 * D_EX + ab]
                elif code == BAGI:
                    v = s_in + s_ex
                elif code == DESAXCE:
                    v = buf[c, 9 * D_EX + ba] + buf[c, 9 * MGA + ab] - buf[c, 9 * TROT + ba]
                elif code == NICOT:
                    v = s_in - buf[c, 9 * TROT + ab]
                elif code == NICOT2:
                    v = s_in + s_ex - buf[c, 9 * TROT + ab]
                else:
                    v = s_in + s_ex - buf[c, 9 * MA + ab] - buf[c, 9 * TROT + ba]
                out[c, a, b] = v * inv
    return out


@_jit
def farthest_contact_point(rows, points, x, rb, period, limit):
    """The first row whose contact point is more than ``limit`` bounding radii from its
    particle (minimum image), and that distance in radii; (-1, 0) when there is none."""
    d = np.empty(3)
    for k in range(rows.shape[0]):
        p = rows[k]
        for a in range(3):
            d[a] = points[k, a] - x[p, a]
        _wrap(d, period)
        r = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / rb[p]
        if r > limit:
            return k, r
    return -1, 0.0


# --- spatial order: a one-off reordering that makes shuffled frames as fast as ordered ones ---

MORTON_BITS = 20        # per axis: keys of 60 bits
SHIFT = 6               # contacts sorted by groups of 64 consecutive Morton ranks


@_jit
def morton_order(x):
    """Particle rows sorted by the Morton (Z-order) key of their position on a 1024³ lattice
    over the particles' extent; ties keep their row order. Returns ``(order, rank)``: the rows
    in key order, and each row's place in that order."""
    n = x.shape[0]
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for p in range(n):
        for a in range(3):
            v = x[p, a]
            if v < lo[a]:
                lo[a] = v
            if v > hi[a]:
                hi[a] = v
    top = (1 << MORTON_BITS) - 1
    scale = np.zeros(3)
    for a in range(3):
        if hi[a] > lo[a]:
            scale[a] = top / (hi[a] - lo[a])
    key = np.empty(n, np.int64)
    for p in range(n):
        k = 0
        for a in range(3):
            q = int((x[p, a] - lo[a]) * scale[a])
            q = min(max(q, 0), top)
            for b in range(MORTON_BITS):
                k |= ((q >> b) & 1) << (3 * b + a)
        key[p] = k
    order = np.arange(n)
    tmp = np.empty(n, np.int64)
    count = np.empty(1025, np.int64)
    for shift in range(0, 3 * MORTON_BITS, 10):        # LSD radix sort, stable
        count[:] = 0
        for k in range(n):
            count[((key[order[k]] >> shift) & 1023) + 1] += 1
        for b in range(1024):
            count[b + 1] += count[b]
        for k in range(n):
            b = (key[order[k]] >> shift) & 1023
            tmp[count[b]] = order[k]
            count[b] += 1
        order, tmp = tmp, order
    rank = np.empty(n, np.int64)
    for k in range(n):
        rank[order[k]] = k
    return order, rank


@_jit
def scattered(x, ci, samples, far_rows, spacings):
    """Fraction of ``samples`` evenly spread pairs of consecutive contacts whose first particles
    are far apart in memory (more than ``far_rows`` rows) or in space (more than ``spacings``
    mean spacings, ``spacings · n^(-1/3)`` of the particles' extent, along an axis): how randomly the contacts
    visit the particles and the cells."""
    m = ci.shape[0]
    if m < 2:
        return 0.0
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for p in range(x.shape[0]):
        for c in range(3):
            lo[c] = min(lo[c], x[p, c])
            hi[c] = max(hi[c], x[p, c])
    s = min(samples, m - 1)
    root = x.shape[0] ** (1.0 / 3.0)
    hits = 0
    for t in range(s):
        k = (t * (m - 1)) // s
        a = ci[k]
        b = ci[k + 1]
        far = abs(a - b) > far_rows
        for c in range(3):
            if abs(x[a, c] - x[b, c]) * root > spacings * (hi[c] - lo[c]):
                far = True
        if far:
            hits += 1
    return hits / s


@_jit
def spatial_contacts(rank, ci, cj, cpoint, cforce, normal, use_normal):
    """The contacts in the Morton order of their lower particle (a stable counting sort on
    groups of 4 consecutive ranks, whose 256 KiB of counters stay in cache), with their
    particle rows renumbered to Morton ranks: ``(ci, cj, cpoint, cforce, normal)``. The rows are
    read in order and written to their places."""
    m = ci.shape[0]
    nbins = (rank.shape[0] >> SHIFT) + 1
    count = np.zeros(nbins + 1, np.int64)
    ri = np.empty(m, np.int64)
    rj = np.empty(m, np.int64)
    for k in range(m):
        a = rank[ci[k]]
        b = rank[cj[k]]
        ri[k] = a
        rj[k] = b
        count[((a if a < b else b) >> SHIFT) + 1] += 1
    for b in range(nbins):
        count[b + 1] += count[b]
    oi = np.empty(m, np.int64)
    oj = np.empty(m, np.int64)
    op = np.empty((m, 3))
    of = np.empty((m, 3))
    on = np.empty((m if use_normal else 0, 3))
    for k in range(m):
        a = ri[k]
        b = rj[k]
        g = (a if a < b else b) >> SHIFT
        t = count[g]
        count[g] = t + 1
        oi[t] = a
        oj[t] = b
        for c in range(3):
            op[t, c] = cpoint[k, c]
            of[t, c] = cforce[k, c]
            if use_normal:
                on[t, c] = normal[k, c]
    return oi, oj, op, of, on


@_jit
def take_rows(a, order):
    """``a[order]`` for a 2-D array (numba's gather is several times numpy's for rows)."""
    out = np.empty((order.shape[0], a.shape[1]), a.dtype)
    for t in range(order.shape[0]):
        for c in range(a.shape[1]):
            out[t, c] = a[order[t], c]
    return out
