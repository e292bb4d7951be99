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

#: items per block of a slab's scan: blocks that cannot reach a thread's slab are skipped
BLOCK = 256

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


@_inline
def _in_slab(ax_, ay_, az_, lx, ly, lz, k0x, k0y, k0z, px, py, pz, slo, shi):
    """The part [s1, s2] of the path a + s l, s in [0, 1], inside the averaging slab (on the
    averaged axes that are not periodic; a point, l = 0: all or nothing). A path with both
    ends inside is inside, unclipped."""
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
    return s1, s2


@_inline
def _add_particle(out, p, i, wm, wph, v, vol, z, fab):
    """Particle i's sums at point p: ``wm`` its mass times weight times kernel, ``wph`` its
    weight times kernel."""
    out[p, RHO] += wm
    for a in range(3):
        out[p, MOM + a] += wm * v[i, a]
        for b2 in range(3):
            out[p, MVV + 3 * a + b2] += wm * v[i, a] * v[i, b2]
    out[p, NUM] += wph
    out[p, SOLID] += wph * vol[i]
    out[p, COORD] += wph * z[i]
    for a in range(3):
        for b2 in range(3):
            out[p, FABRIC + 3 * a + b2] += wph * fab[i, _SYM[a, b2]]


@_inline
def _primitive(kind, t, c, w, A):
    """∫_0^t phi(u) du of a kernel with one kept axis (t clipped to the support [-c, c])."""
    t = min(max(t, -c), c)
    if kind == LUCY:
        return A * c * _lucy_1d(t / c)
    if kind == GAUSSIAN:
        return A * (w * math.sqrt(0.5 * math.pi) * math.erf(t / (math.sqrt(2.0) * w))
                    - math.exp(-0.5 * c * c / (w * w)) * t)
    return A * t


@_inline
def _along(kind, u, l, s1, s2, c, w, A):
    """∫ phi(u - s l) ds from s1 to s2 with one kept axis (u, l: the components along it);
    :func:`line_integral`'s cases."""
    span = s2 - s1
    if l * l * span * span < 1e-12 * c * c:
        m = 0.5 * (s1 + s2)
        hs = 0.5 * span * _GL
        qa = u - (m - hs) * l
        qb = u - (m + hs) * l
        return 0.5 * span * (phi(kind, qa * qa, c, w, A) + phi(kind, qb * qb, c, w, A))
    za = u - s1 * l
    zb = u - s2 * l
    return (_primitive(kind, za, c, w, A) - _primitive(kind, zb, c, w, A)) / l


@_inline
def _wrapped(d, L):
    """The minimum image of one component (``L`` its period, 0: not periodic)."""
    if L > 0.0:
        return d - L * math.floor(d / L + 0.5)
    return d


@_inline
def _touches(b0, b1, sl0, sl1, nb, per):
    """Whether the bins b0..b1 (unwrapped on a periodic axis) meet the slab [sl0, sl1)."""
    if b1 < b0:
        return False
    if per <= 0.0:
        return b1 >= sl0 and b0 < sl1
    if b1 - b0 + 1 >= nb:
        return True
    w0 = b0 % nb
    w1 = b1 % nb
    if w0 <= w1:
        return w1 >= sl0 and w0 < sl1
    return w0 < sl1 or w1 >= sl0


@numba.njit(cache=True, parallel=True)
def _block_bins(x, ci, cj, cp, wi, wp, prow, crow, wrow, a, c, per, glo, h, nb, centres, B):
    """For each block of ``B`` items (in :func:`_scan`'s order) the bins along axis ``a`` that
    its items may reach: every particle, contact path (x_j', contact point, x_i) and wall path
    within the cutoff of the block's extent along ``a``. A superset of each item's own bins:
    clipping to the averaging slab only narrows them."""
    n_p, n_c, n_w = prow.shape[0], crow.shape[0], wrow.shape[0]
    n_items = n_p + 2 * n_c + 2 * n_w
    nblk = (n_items + B - 1) // B
    blo = np.empty(nblk, np.int64)
    bhi = np.empty(nblk, np.int64)
    for blk in numba.prange(nblk):
        lo = math.inf
        hi = -math.inf
        for item in range(blk * B, min(blk * B + B, n_items)):
            if item < n_p:
                i = prow[item]
                t0 = t1 = x[i, a]
            elif item < n_p + 2 * n_c:
                k = crow[(item - n_p) >> 1]
                i = ci[k]
                xi = x[i, a]
                xj = xi - _wrapped(xi - x[cj[k], a], per)
                xc = xi + _wrapped(cp[k, a] - xi, per)
                t0 = min(xi, xj, xc)
                t1 = max(xi, xj, xc)
            else:
                k = wrow[(item - n_p - 2 * n_c) >> 1]
                i = wi[k]
                xi = x[i, a]
                xc = xi - _wrapped(xi - wp[k, a], per)
                t0 = min(xi, xc)
                t1 = max(xi, xc)
            lo = min(lo, t0)
            hi = max(hi, t1)
        blo[blk], bhi[blk] = _bins(lo - c, hi + c, True, per, glo, h, nb, centres)
    return blo, bhi


# what an item adds to the points within reach
POINT_MASS, SEGMENT, WALL_POINT = 0, 1, 2


@_jit
def _scan(out, x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp, wf, ww,
          kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start, bin_pts, P,
          split, sl0, sl1, deriv, prow, crow, wrow, mesh_mode, blo, bhi, B):
    """One pass over the items (particles; each contact's two segments, j -> contact point ->
    i; each wall contact's segment, contact point -> i, and its point force), adding what each
    gives to every point of this slab within the kernel's reach. Everything inside is scalar
    arithmetic on the arrays: no per-item calls that take arrays. With ``B`` > 0 the items go
    in blocks of ``B`` whose bins along ``split`` are ``[blo, bhi]`` (:func:`_block_bins`),
    and blocks that cannot reach the slab are skipped."""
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
    n_items = n_p + 2 * n_c + 2 * n_w
    nblk = (n_items + B - 1) // B if B > 0 else 1
    for blk in range(nblk):
        if B > 0 and not _touches(blo[blk], bhi[blk], sl0, sl1, nb[split], period[split]):
            continue
        r0 = blk * B if B > 0 else 0
        r1 = min(r0 + B, n_items) if B > 0 else n_items
        for item in range(r0, r1):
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
            s1, s2 = _in_slab(ax_, ay_, az_, lx, ly, lz, k0x, k0y, k0z, px, py, pz, slo, shi)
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
                            _add_particle(out, p, i, wm, weight * ph, v, vol, z, fab)
                            if deriv:
                                # ∇phi(r - x_i) = g u; the flux divergence m v (v · ∇phi)
                                g = dphi_over_q(kind, q2, c, w, A) if nkept > 0 else 0.0
                                vg = g * (v[i, 0] * ux + v[i, 1] * uy + v[i, 2] * uz)
                                for a in range(3):
                                    out[p, FLUX + a] += mass[i] * weight * v[i, a] * vg
                                    if use_acc:
                                        out[p, MA + a] += wm * acc[i, a]


@_jit
def _scan_profile(out, ka, x, mass, vol, v, z, fab, pw, ci, cj, cp, cf, cw, wi, wp, wf, ww,
                  kind, kept, c, w, A, period, slo, shi, glo, h, nb, P, prow, crow, wrow):
    """:func:`_scan` for a mesh with one kept axis ``ka`` (a profile) and no derivatives: the
    same sums, with each contact's two segments in one pass over the points they reach and
    each line integral the difference of the kernel's primitive at the two ends."""
    k0x, k0y, k0z = kept[0], kept[1], kept[2]
    px, py, pz = period[0], period[1], period[2]
    per = period[ka]
    nbk = nb[ka]
    gk = glo[ka]
    hk = h[ka]
    cc = c * c
    for r in range(prow.shape[0]):
        i = prow[r]
        s1, s2 = _in_slab(x[i, 0], x[i, 1], x[i, 2], 0.0, 0.0, 0.0, k0x, k0y, k0z, px, py, pz,
                          slo, shi)
        if s2 < s1:
            continue
        xk = x[i, ka]
        i0, i1 = _bins(xk - c, xk + c, True, per, gk, hk, nbk, True)
        weight = pw[i]
        for ii in range(i0, i1 + 1):
            p, sh = _image(ii, nbk, per)
            u = P[p, ka] + sh - xk
            q2 = u * u
            if q2 >= cc:
                continue
            ph = phi(kind, q2, c, w, A)
            _add_particle(out, p, i, mass[i] * weight * ph, weight * ph, v, vol, z, fab)
    for r in range(crow.shape[0]):
        k = crow[r]
        i = ci[k]
        j = cj[k]
        dx = _wrapped(x[i, 0] - x[j, 0], px)      # x_i - x_j
        dy = _wrapped(x[i, 1] - x[j, 1], py)
        dz = _wrapped(x[i, 2] - x[j, 2], pz)
        ex = _wrapped(cp[k, 0] - x[i, 0], px)     # contact point - x_i
        ey = _wrapped(cp[k, 1] - x[i, 1], py)
        ez = _wrapped(cp[k, 2] - x[i, 2], pz)
        # segment 1: x_j' -> contact point (start b, direction l); 2: contact point -> x_i
        bx, by, bz = x[i, 0] - dx, x[i, 1] - dy, x[i, 2] - dz
        l1x, l1y, l1z = ex + dx, ey + dy, ez + dz
        cx, cy, cz = x[i, 0] + ex, x[i, 1] + ey, x[i, 2] + ez
        a1, b1 = _in_slab(bx, by, bz, l1x, l1y, l1z, k0x, k0y, k0z, px, py, pz, slo, shi)
        a2, b2 = _in_slab(cx, cy, cz, -ex, -ey, -ez, k0x, k0y, k0z, px, py, pz, slo, shi)
        use1 = b1 > a1
        use2 = b2 > a2
        if not (use1 or use2):
            continue
        # along the kept axis
        bk = bx if ka == 0 else (by if ka == 1 else bz)
        l1 = l1x if ka == 0 else (l1y if ka == 1 else l1z)
        ck = cx if ka == 0 else (cy if ka == 1 else cz)
        l2 = -(ex if ka == 0 else (ey if ka == 1 else ez))
        lo_ = math.inf
        hi_ = -math.inf
        if use1:
            lo_ = min(lo_, bk + a1 * l1, bk + b1 * l1)
            hi_ = max(hi_, bk + a1 * l1, bk + b1 * l1)
        if use2:
            lo_ = min(lo_, ck + a2 * l2, ck + b2 * l2)
            hi_ = max(hi_, ck + a2 * l2, ck + b2 * l2)
        i0, i1 = _bins(lo_ - c, hi_ + c, True, per, gk, hk, nbk, True)
        mw = -cw[k]
        fx, fy, fz = mw * cf[k, 0], mw * cf[k, 1], mw * cf[k, 2]
        for ii in range(i0, i1 + 1):
            p, sh = _image(ii, nbk, per)
            pk = P[p, ka] + sh
            g1 = _along(kind, pk - bk, l1, a1, b1, c, w, A) if use1 else 0.0
            g2 = _along(kind, pk - ck, l2, a2, b2, c, w, A) if use2 else 0.0
            if g1 == 0.0 and g2 == 0.0:
                continue
            tx = g1 * l1x - g2 * ex
            ty = g1 * l1y - g2 * ey
            tz = g1 * l1z - g2 * ez
            out[p, CONTACT + 0] += fx * tx
            out[p, CONTACT + 1] += fx * ty
            out[p, CONTACT + 2] += fx * tz
            out[p, CONTACT + 3] += fy * tx
            out[p, CONTACT + 4] += fy * ty
            out[p, CONTACT + 5] += fy * tz
            out[p, CONTACT + 6] += fz * tx
            out[p, CONTACT + 7] += fz * ty
            out[p, CONTACT + 8] += fz * tz
    for r in range(wrow.shape[0]):
        k = wrow[r]
        i = wi[k]
        ex = _wrapped(x[i, 0] - wp[k, 0], px)     # x_i - contact point
        ey = _wrapped(x[i, 1] - wp[k, 1], py)
        ez = _wrapped(x[i, 2] - wp[k, 2], pz)
        cx, cy, cz = x[i, 0] - ex, x[i, 1] - ey, x[i, 2] - ez
        a1, b1 = _in_slab(cx, cy, cz, ex, ey, ez, k0x, k0y, k0z, px, py, pz, slo, shi)
        pa, pb = _in_slab(cx, cy, cz, 0.0, 0.0, 0.0, k0x, k0y, k0z, px, py, pz, slo, shi)
        use1 = b1 > a1
        usep = pb >= pa
        ck = cx if ka == 0 else (cy if ka == 1 else cz)
        lk = ex if ka == 0 else (ey if ka == 1 else ez)
        if not (use1 or usep):
            continue
        # the points within reach of the contact point and of the clipped segment
        lo_ = hi_ = ck
        if use1:
            lo_ = min(lo_, ck + a1 * lk, ck + b1 * lk)
            hi_ = max(hi_, ck + a1 * lk, ck + b1 * lk)
        i0, i1 = _bins(lo_ - c, hi_ + c, True, per, gk, hk, nbk, True)
        weight = ww[k]
        fx, fy, fz = wf[k, 0], wf[k, 1], wf[k, 2]
        for ii in range(i0, i1 + 1):
            p, sh = _image(ii, nbk, per)
            pk = P[p, ka] + sh
            if use1:
                g = -weight * _along(kind, pk - ck, lk, a1, b1, c, w, A)
                if g != 0.0:
                    out[p, CONTACT + 0] += g * fx * ex
                    out[p, CONTACT + 1] += g * fx * ey
                    out[p, CONTACT + 2] += g * fx * ez
                    out[p, CONTACT + 3] += g * fy * ex
                    out[p, CONTACT + 4] += g * fy * ey
                    out[p, CONTACT + 5] += g * fy * ez
                    out[p, CONTACT + 6] += g * fz * ex
                    out[p, CONTACT + 7] += g * fz * ey
                    out[p, CONTACT + 8] += g * fz * ez
            u = pk - ck
            if usep and u * u < cc:
                ph = weight * phi(kind, u * u, c, w, A)
                out[p, TRACTION + 0] += ph * fx
                out[p, TRACTION + 1] += ph * fy
                out[p, TRACTION + 2] += ph * fz


@numba.njit(cache=True, parallel=True)
def accumulate(out, x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp, wf,
               ww, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start,
               bin_pts, P, split, cuts, deriv, prow, crow, wrow, mesh_mode, nchunks, profile):
    """Every particle, contact and wall contact into ``out``.

    ``nchunks = 0``: one thread per slab of bins ``[cuts[t], cuts[t + 1])`` along axis
    ``split``, each reading every item. ``nchunks > 0`` (a small ``out``): the items split into
    that many fixed chunks, each summed into its own copy of ``out`` by whichever thread takes
    it, the copies then added in chunk order. Either way each point's sum is made in one order
    whatever the number of threads. ``prow``/``crow``/``wrow`` list the particles, contacts and
    wall contacts to add (the rows whose weight is not 0, in an order that keeps neighbours
    together, so the buffer rows they touch stay in cache); ``mesh_mode``: each bin is one
    mesh point at its centre. ``profile`` >= 0 (with ``nchunks``: a mesh with that one kept
    axis, no derivatives) takes :func:`_scan_profile`."""
    if nchunks == 0:
        nslab = cuts.shape[0] - 1
        B = BLOCK if nslab > 1 else 0
        if B > 0:
            blo, bhi = _block_bins(x, ci, cj, cp, wi, wp, prow, crow, wrow, split, c,
                                   period[split], glo[split], h[split], nb[split], mesh_mode, B)
        else:
            blo = bhi = np.zeros(0, np.int64)
        for t in numba.prange(nslab):
            _scan(out, x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp,
                  wf, ww, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start,
                  bin_pts, P, split, cuts[t], cuts[t + 1], deriv, prow, crow, wrow, mesh_mode,
                  blo, bhi, B)
        return
    parts = np.zeros((nchunks,) + out.shape)
    n_p, n_c, n_w = prow.shape[0], crow.shape[0], wrow.shape[0]
    for t in numba.prange(nchunks):
        p0, p1 = (n_p * t) // nchunks, (n_p * (t + 1)) // nchunks
        c0, c1 = (n_c * t) // nchunks, (n_c * (t + 1)) // nchunks
        w0, w1 = (n_w * t) // nchunks, (n_w * (t + 1)) // nchunks
        if profile >= 0:
            _scan_profile(parts[t], profile, x, mass, vol, v, z, fab, pw, ci, cj, cp, cf, cw,
                          wi, wp, wf, ww, kind, kept, c, w, A, period, slo, shi, glo, h, nb,
                          P, prow[p0:p1], crow[c0:c1], wrow[w0:w1])
            continue
        _scan(parts[t], x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp,
              wf, ww, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start,
              bin_pts, P, split, 0, nb[split], deriv, prow[p0:p1], crow[c0:c1], wrow[w0:w1],
              mesh_mode, np.zeros(0, np.int64), np.zeros(0, np.int64), 0)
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
