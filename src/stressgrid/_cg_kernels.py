"""Compiled loops of coarse-graining (numba): kernel values, exact line integrals, and the
accumulation of particles, contacts and wall contacts into per-point sums.

The sums of one evaluation point sit in one row of ``out`` (``NSLOT`` float64, the slots
below). Loops only add into ``out``, so sums over particle subsets (MPI ranks), contact chunks
or frames merge by addition. Threads split the evaluation points into slabs along one axis and
each slab's rows are summed in input order, so results do not depend on the number of threads
(bitwise).

Geometry of a kernel evaluation. Only the *kept* axes enter the distance; on an averaged axis a
particle or a path counts with weight ``1 / extent`` while inside the averaging slab
``[slo, shi]`` (the bounds on that axis) and 0 outside. Periodic axes add the images of the
particle or path (every ``k L`` shift that brings it within the cutoff of a point).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._kernels import _wrap    # minimum image on periodic axes, in place

# kernel kinds
LUCY, GAUSSIAN, HEAVISIDE = 0, 1, 2
KINDS = {"lucy": LUCY, "gaussian": GAUSSIAN, "heaviside": HEAVISIDE}

# slots of one point's row
RHO = 0          # mass density
MOM = 1          # momentum density (3)
MVV = 4          # sum of m v v phi (9)
NUM = 13         # number density
SOLID = 14       # solid fraction
COORD = 15       # sum of z phi (contacts per particle, weighted)
FABRIC = 16      # sum over contact sides of n n phi(r - x_p) (9)
CONTACT = 25     # contact stress, particle-particle and wall branches (9)
TRACTION = 34    # wall interaction force density (3)
DIVC = 37        # divergence of the contact stress (3)
FLUX = 40        # divergence of sum m v v phi (3)
MA = 43          # sum of m a phi (3)
NSLOT = 46

_jit = numba.njit(cache=True, nogil=True)
# scalar helpers of the per-point loop, inlined into it
_inline = numba.njit(cache=True, nogil=True, inline="always")
_GL = 1.0 / math.sqrt(3.0)
# a symmetric tensor kept as its 6 components xx, xy, xz, yy, yz, zz
_SYM = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]], np.int64)


@_inline
def phi(kind, q2, c, w, A):
    """The kernel's value at squared distance ``q2`` (cutoff ``c``; ``w`` the Gaussian's
    standard deviation; ``A`` its normalisation)."""
    if q2 >= c * c:
        return 0.0
    if kind == LUCY:
        x = math.sqrt(q2) / c
        return A * (1.0 + x * x * (-6.0 + x * (8.0 - 3.0 * x)))
    if kind == GAUSSIAN:
        return A * (math.exp(-0.5 * q2 / (w * w)) - math.exp(-0.5 * c * c / (w * w)))
    return A


@_inline
def dphi_over_q(kind, q2, c, w, A):
    """``phi'(q) / q``: the gradient of the kernel at ``u`` is this times ``u``."""
    if q2 >= c * c:
        return 0.0
    if kind == LUCY:
        x = math.sqrt(q2) / c
        return A / (c * c) * (-12.0 + x * (24.0 - 12.0 * x))
    if kind == GAUSSIAN:
        return -A / (w * w) * math.exp(-0.5 * q2 / (w * w))
    return 0.0


@_inline
def _lucy_antiderivative(t, d2):
    """∫ (1 - 6 q² + 8 q³ - 3 q⁴) dt with q² = t² + d² (all lengths in units of the cutoff)."""
    t2 = t * t
    q = math.sqrt(t2 + d2)
    j2 = t * (t2 / 3.0 + d2)
    j4 = t * (t2 * t2 / 5.0 + 2.0 * d2 * t2 / 3.0 + d2 * d2)
    j3 = t * (2.0 * t2 + 5.0 * d2) * q / 8.0
    if d2 > 0.0:
        j3 += 0.375 * d2 * d2 * math.asinh(t / math.sqrt(d2))
    return t - 6.0 * j2 + 8.0 * j3 - 3.0 * j4


@_inline
def _lucy_1d(t):
    """:func:`_lucy_antiderivative` at d = 0."""
    t2 = t * t
    return t * (1.0 + t2 * (-2.0 + 2.0 * abs(t) - 0.6 * t2))


@_inline
def line_integral(kind, nkept, ux, uy, uz, lx, ly, lz, s1, s2, c, w, A):
    """∫ phi(|u0 - s l|) ds from s1 to s2, exactly (u0, l: the kept components; zeros on the
    averaged axes). With no kept axis the kernel is 1. Scalars only: called per point."""
    if s2 <= s1:
        return 0.0
    if nkept == 0:
        return s2 - s1
    lk2 = lx * lx + ly * ly + lz * lz
    span = s2 - s1
    if lk2 * span * span < 1e-12 * c * c:
        # the path hardly moves across the kernel: two-point Gauss–Legendre
        m = 0.5 * (s1 + s2)
        hs = 0.5 * span * _GL
        sa = m - hs
        sb = m + hs
        qa = (ux - sa * lx) ** 2 + (uy - sa * ly) ** 2 + (uz - sa * lz) ** 2
        qb = (ux - sb * lx) ** 2 + (uy - sb * ly) ** 2 + (uz - sb * lz) ** 2
        return 0.5 * span * (phi(kind, qa, c, w, A) + phi(kind, qb, c, w, A))
    if nkept == 1 and kind == LUCY:
        # one kept axis: the path crosses the kernel along it, d = 0
        lk = math.sqrt(lk2)
        s0 = (ux * lx + uy * ly + uz * lz) / lk2
        t1 = max(lk * (s1 - s0), -c)
        t2 = min(lk * (s2 - s0), c)
        if t2 <= t1:
            return 0.0
        return A * c * (_lucy_1d(t2 / c) - _lucy_1d(t1 / c)) / lk
    cx = uy * lz - uz * ly
    cy = uz * lx - ux * lz
    cz = ux * ly - uy * lx
    d2 = (cx * cx + cy * cy + cz * cz) / lk2
    if d2 >= c * c:
        return 0.0
    lk = math.sqrt(lk2)
    s0 = (ux * lx + uy * ly + uz * lz) / lk2
    hh = math.sqrt(c * c - d2)
    t1 = max(lk * (s1 - s0), -hh)
    t2 = min(lk * (s2 - s0), hh)
    if t2 <= t1:
        return 0.0
    if kind == LUCY:
        dd = d2 / (c * c)
        return A * c * (_lucy_antiderivative(t2 / c, dd)
                        - _lucy_antiderivative(t1 / c, dd)) / lk
    if kind == GAUSSIAN:
        r2w = math.sqrt(2.0) * w
        g = (math.exp(-0.5 * d2 / (w * w)) * w * math.sqrt(0.5 * math.pi)
             * (math.erf(t2 / r2w) - math.erf(t1 / r2w))
             - math.exp(-0.5 * c * c / (w * w)) * (t2 - t1))
        return A * g / lk
    return A * (t2 - t1) / lk


@_inline
def _clip(a, l, lo, hi, s1, s2):
    """[s1, s2] narrowed to where a + s l lies in [lo, hi]."""
    if l == 0.0:
        if a < lo or a > hi:
            return 1.0, 0.0
        return s1, s2
    e1 = (lo - a) / l
    e2 = (hi - a) / l
    if e1 > e2:
        e1, e2 = e2, e1
    return max(s1, e1), min(s2, e2)


@_inline
def _bins(lo, hi, kept, per, glo, h, nb, centres):
    """The bins along one axis (unwrapped on a periodic one) that may hold points within reach
    of [lo, hi]: those overlapping it, or with ``centres`` (a mesh: one point at the centre of
    each bin) those whose point is in it."""
    if not kept:
        return 0, 0
    if centres:
        i0 = int(math.ceil((lo - glo) / h - 0.5))
        i1 = int(math.floor((hi - glo) / h - 0.5))
    else:
        i0 = int(math.floor((lo - glo) / h))
        i1 = int(math.floor((hi - glo) / h))
    if per <= 0.0:
        i0 = max(i0, 0)
        i1 = min(i1, nb - 1)
    return i0, i1


@_inline
def _image(i, nb, per):
    """(the wrapped bin index, the shift of its image) of an unwrapped index (no integer
    division off periodic axes)."""
    if per <= 0.0:
        return i, 0.0
    return i % nb, (i // nb) * per


# what an item adds to the points within reach
POINT_MASS, SEGMENT, WALL_POINT = 0, 1, 2


@_jit
def _scan(out, x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp, wf, ww,
          kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start, bin_pts, P,
          split, sl0, sl1, deriv, prow, crow, wrow, mesh_mode):
    """One pass over the items (particles; each contact's two segments, j -> contact point ->
    i; each wall contact's segment, contact point -> i, and its point force), adding what each
    gives to every point of this slab within the kernel's reach. Everything inside is scalar
    arithmetic on the arrays: no per-item calls that take arrays."""
    k0x, k0y, k0z = kept[0], kept[1], kept[2]
    px, py, pz = period[0], period[1], period[2]
    periodic = px > 0.0 or py > 0.0 or pz > 0.0
    centres = mesh_mode
    d = np.empty(3)
    e = np.empty(3)
    n_p = prow.shape[0]
    n_c = crow.shape[0]
    n_w = wrow.shape[0]
    cc = c * c
    for item in range(n_p + 2 * n_c + 2 * n_w):
        what = SEGMENT
        if item < n_p:
            i = prow[item]
            what = POINT_MASS
            ax_, ay_, az_ = x[i, 0], x[i, 1], x[i, 2]
            lx, ly, lz = 0.0, 0.0, 0.0
            weight = pw[i]
        elif item < n_p + 2 * n_c:
            r = item - n_p
            k = crow[r >> 1]
            i = ci[k]
            j = cj[k]
            for a in range(3):
                d[a] = x[i, a] - x[j, a]       # x_i - x_j
                e[a] = cp[k, a] - x[i, a]      # contact point - x_i
            if periodic:
                _wrap(d, period)
                _wrap(e, period)
            if r & 1 == 0:     # x_j' -> contact point
                ax_, ay_, az_ = x[i, 0] - d[0], x[i, 1] - d[1], x[i, 2] - d[2]
                lx, ly, lz = e[0] + d[0], e[1] + d[1], e[2] + d[2]
            else:              # contact point -> x_i
                ax_, ay_, az_ = x[i, 0] + e[0], x[i, 1] + e[1], x[i, 2] + e[2]
                lx, ly, lz = -e[0], -e[1], -e[2]
            fx, fy, fz = cf[k, 0], cf[k, 1], cf[k, 2]
            weight = cw[k]
        else:
            r = item - n_p - 2 * n_c
            k = wrow[r >> 1]
            i = wi[k]
            for a in range(3):
                e[a] = x[i, a] - wp[k, a]
            if periodic:
                _wrap(e, period)
            ax_, ay_, az_ = x[i, 0] - e[0], x[i, 1] - e[1], x[i, 2] - e[2]
            fx, fy, fz = wf[k, 0], wf[k, 1], wf[k, 2]
            weight = ww[k]
            if r & 1 == 0:     # contact point -> x_i
                lx, ly, lz = e[0], e[1], e[2]
            else:              # the force at the contact point
                what = WALL_POINT
                lx, ly, lz = 0.0, 0.0, 0.0
        # the part of the path inside the averaging slab (a point: in it or not); a path with
        # both ends inside is inside
        s1, s2 = 0.0, 1.0
        if not k0x and px <= 0.0 and not (slo[0] <= ax_ <= shi[0]
                                          and slo[0] <= ax_ + lx <= shi[0]):
            s1, s2 = _clip(ax_, lx, slo[0], shi[0], s1, s2)
        if not k0y and py <= 0.0 and not (slo[1] <= ay_ <= shi[1]
                                          and slo[1] <= ay_ + ly <= shi[1]):
            s1, s2 = _clip(ay_, ly, slo[1], shi[1], s1, s2)
        if not k0z and pz <= 0.0 and not (slo[2] <= az_ <= shi[2]
                                          and slo[2] <= az_ + lz <= shi[2]):
            s1, s2 = _clip(az_, lz, slo[2], shi[2], s1, s2)
        if s2 < s1 or (what == SEGMENT and s2 == s1):
            continue
        bx0, bx1 = min(ax_ + s1 * lx, ax_ + s2 * lx), max(ax_ + s1 * lx, ax_ + s2 * lx)
        by0, by1 = min(ay_ + s1 * ly, ay_ + s2 * ly), max(ay_ + s1 * ly, ay_ + s2 * ly)
        bz0, bz1 = min(az_ + s1 * lz, az_ + s2 * lz), max(az_ + s1 * lz, az_ + s2 * lz)
        i0, i1 = _bins(bx0 - c, bx1 + c, k0x, px, glo[0], h[0], nb[0], centres)
        j0, j1 = _bins(by0 - c, by1 + c, k0y, py, glo[1], h[1], nb[1], centres)
        q0, q1 = _bins(bz0 - c, bz1 + c, k0z, pz, glo[2], h[2], nb[2], centres)
        lkx = lx if k0x else 0.0
        lky = ly if k0y else 0.0
        lkz = lz if k0z else 0.0
        for ii in range(i0, i1 + 1):
            iw, sx = _image(ii, nb[0], px)
            if split == 0 and (iw < sl0 or iw >= sl1):
                continue
            for jj in range(j0, j1 + 1):
                jw, sy = _image(jj, nb[1], py)
                if split == 1 and (jw < sl0 or jw >= sl1):
                    continue
                for kk in range(q0, q1 + 1):
                    kw, sz = _image(kk, nb[2], pz)
                    if split == 2 and (kw < sl0 or kw >= sl1):
                        continue
                    b = (iw * nb[1] + jw) * nb[2] + kw
                    for m in range(bin_start[b], bin_start[b + 1]):
                        p = bin_pts[m]
                        ux = (P[p, 0] + sx - ax_) if k0x else 0.0
                        uy = (P[p, 1] + sy - ay_) if k0y else 0.0
                        uz = (P[p, 2] + sz - az_) if k0z else 0.0
                        if what == SEGMENT:
                            val = line_integral(kind, nkept, ux, uy, uz, lkx, lky, lkz, s1,
                                                s2, c, w, A)
                            if val != 0.0:
                                val *= -weight
                                out[p, CONTACT + 0] += val * fx * lx
                                out[p, CONTACT + 1] += val * fx * ly
                                out[p, CONTACT + 2] += val * fx * lz
                                out[p, CONTACT + 3] += val * fy * lx
                                out[p, CONTACT + 4] += val * fy * ly
                                out[p, CONTACT + 5] += val * fy * lz
                                out[p, CONTACT + 6] += val * fz * lx
                                out[p, CONTACT + 7] += val * fz * ly
                                out[p, CONTACT + 8] += val * fz * lz
                            if deriv:
                                # the divergence: f (phi(r - end) - phi(r - start))
                                qe = ((ux - s2 * lkx) ** 2 + (uy - s2 * lky) ** 2
                                      + (uz - s2 * lkz) ** 2)
                                qs = ((ux - s1 * lkx) ** 2 + (uy - s1 * lky) ** 2
                                      + (uz - s1 * lkz) ** 2)
                                dif = (phi(kind, qe, c, w, A) - phi(kind, qs, c, w, A)
                                       if nkept > 0 else 0.0)
                                out[p, DIVC + 0] += weight * fx * dif
                                out[p, DIVC + 1] += weight * fy * dif
                                out[p, DIVC + 2] += weight * fz * dif
                            continue
                        q2 = ux * ux + uy * uy + uz * uz
                        if nkept > 0 and q2 >= cc:
                            continue
                        ph = phi(kind, q2, c, w, A) if nkept > 0 else 1.0
                        if what == WALL_POINT:
                            out[p, TRACTION + 0] += weight * ph * fx
                            out[p, TRACTION + 1] += weight * ph * fy
                            out[p, TRACTION + 2] += weight * ph * fz
                            continue
                        wm = mass[i] * weight * ph
                        out[p, RHO] += wm
                        for a in range(3):
                            out[p, MOM + a] += wm * v[i, a]
                            for b2 in range(3):
                                out[p, MVV + 3 * a + b2] += wm * v[i, a] * v[i, b2]
                        out[p, NUM] += weight * ph
                        out[p, SOLID] += weight * vol[i] * ph
                        out[p, COORD] += weight * z[i] * ph
                        for a in range(3):
                            for b2 in range(3):
                                out[p, FABRIC + 3 * a + b2] += weight * fab[i, _SYM[a, b2]] * ph
                        if deriv:
                            # ∇phi(r - x_i) = g u; the flux divergence m v (v · ∇phi)
                            g = dphi_over_q(kind, q2, c, w, A) if nkept > 0 else 0.0
                            vg = g * (v[i, 0] * ux + v[i, 1] * uy + v[i, 2] * uz)
                            for a in range(3):
                                out[p, FLUX + a] += mass[i] * weight * v[i, a] * vg
                                if use_acc:
                                    out[p, MA + a] += wm * acc[i, a]


@numba.njit(cache=True, parallel=True)
def accumulate(out, x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp, wf,
               ww, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start,
               bin_pts, P, split, cuts, deriv, prow, crow, wrow, mesh_mode, nchunks):
    """Every particle, contact and wall contact into ``out``.

    ``nchunks = 0``: one thread per slab of bins ``[cuts[t], cuts[t + 1])`` along axis
    ``split``, each reading every item. ``nchunks > 0`` (a small ``out``): the items split into
    that many fixed chunks, each summed into its own copy of ``out`` by whichever thread takes
    it, the copies then added in chunk order. Either way each point's sum is made in one order
    whatever the number of threads. ``prow``/``crow``/``wrow`` list the particles, contacts and
    wall contacts to add (the rows whose weight is not 0, in an order that keeps neighbours
    together, so the buffer rows they touch stay in cache); ``mesh_mode``: each bin is one
    mesh point at its centre."""
    if nchunks == 0:
        for t in numba.prange(cuts.shape[0] - 1):
            _scan(out, x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp,
                  wf, ww, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start,
                  bin_pts, P, split, cuts[t], cuts[t + 1], deriv, prow, crow, wrow, mesh_mode)
        return
    parts = np.zeros((nchunks,) + out.shape)
    n_p, n_c, n_w = prow.shape[0], crow.shape[0], wrow.shape[0]
    for t in numba.prange(nchunks):
        p0, p1 = (n_p * t) // nchunks, (n_p * (t + 1)) // nchunks
        c0, c1 = (n_c * t) // nchunks, (n_c * (t + 1)) // nchunks
        w0, w1 = (n_w * t) // nchunks, (n_w * (t + 1)) // nchunks
        _scan(parts[t], x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp,
              wf, ww, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start,
              bin_pts, P, split, 0, nb[split], deriv, prow[p0:p1], crow[c0:c1], wrow[w0:w1],
              mesh_mode)
    for t in range(nchunks):
        out += parts[t]


@_jit
def particle_contact_terms(n, ci, cj, cp, normal, use_normal, x, period):
    """Per particle: its number of contacts ``z`` and its sum of ``n ⊗ n`` over them (``n``
    the unit normal, or the direction from the centroid to the contact point), as the 6
    components of a symmetric tensor (:data:`_SYM`)."""
    z = np.zeros(n)
    fab = np.zeros((n, 6))
    d = np.empty(3)
    for k in range(ci.shape[0]):
        for side in range(2):
            p = ci[k] if side == 0 else cj[k]
            if use_normal:
                for a in range(3):
                    d[a] = normal[k, a]
            else:
                for a in range(3):
                    d[a] = cp[k, a] - x[p, a]
                _wrap(d, period)
            dn2 = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
            if dn2 == 0.0:
                continue
            z[p] += 1.0
            for a in range(3):
                for b in range(a, 3):
                    fab[p, _SYM[a, b]] += d[a] * d[b] / dn2
    return z, fab
