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
_GL = 1.0 / math.sqrt(3.0)


@_jit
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


@_jit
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


@_jit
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


@_jit
def line_integral(kind, nkept, u0, l, s1, s2, c, w, A):
    """∫ phi(|u0 - s l|) ds from s1 to s2, exactly (u0, l: the kept components; zeros on the
    averaged axes). With no kept axis the kernel is 1."""
    if s2 <= s1:
        return 0.0
    if nkept == 0:
        return s2 - s1
    lk2 = l[0] * l[0] + l[1] * l[1] + l[2] * l[2]
    span = s2 - s1
    if lk2 * span * span < 1e-12 * c * c:
        # the path hardly moves across the kernel: two-point Gauss–Legendre
        m = 0.5 * (s1 + s2)
        hs = 0.5 * span * _GL
        tot = 0.0
        for s in (m - hs, m + hs):
            q2 = ((u0[0] - s * l[0]) ** 2 + (u0[1] - s * l[1]) ** 2
                  + (u0[2] - s * l[2]) ** 2)
            tot += phi(kind, q2, c, w, A)
        return 0.5 * span * tot
    cx = u0[1] * l[2] - u0[2] * l[1]
    cy = u0[2] * l[0] - u0[0] * l[2]
    cz = u0[0] * l[1] - u0[1] * l[0]
    d2 = (cx * cx + cy * cy + cz * cz) / lk2
    if d2 >= c * c:
        return 0.0
    lk = math.sqrt(lk2)
    s0 = (u0[0] * l[0] + u0[1] * l[1] + u0[2] * l[2]) / lk2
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


@_jit
def _slab_range(a, l, kept, slo, shi, period):
    """The part [s1, s2] of s in [0, 1] where a + s l is inside the averaging slab on every
    averaged, non-periodic axis."""
    s1 = 0.0
    s2 = 1.0
    for ax in range(3):
        if kept[ax] or period[ax] > 0.0:
            continue
        if l[ax] == 0.0:
            if a[ax] < slo[ax] or a[ax] > shi[ax]:
                return 1.0, 0.0
            continue
        e1 = (slo[ax] - a[ax]) / l[ax]
        e2 = (shi[ax] - a[ax]) / l[ax]
        if e1 > e2:
            e1, e2 = e2, e1
        s1 = max(s1, e1)
        s2 = min(s2, e2)
    return s1, s2


@_jit
def _inside_slab(x, kept, slo, shi, period):
    for ax in range(3):
        if not kept[ax] and period[ax] <= 0.0 and (x[ax] < slo[ax] or x[ax] > shi[ax]):
            return False
    return True


@_jit
def _bin_range(lo_ax, hi_ax, ax, kept, period, glo, h, nb):
    """Bins (unwrapped indices on periodic axes) that may hold points within reach."""
    if not kept[ax]:
        return 0, 0
    i0 = int(math.floor((lo_ax - glo[ax]) / h[ax]))
    i1 = int(math.floor((hi_ax - glo[ax]) / h[ax]))
    if period[ax] <= 0.0:
        i0 = max(i0, 0)
        i1 = min(i1, nb[ax] - 1)
    return i0, i1


@_jit
def _candidates(lo, hi, kept, period, glo, h, nb, bin_start, bin_pts, split, sl0, sl1, cand,
                shift):
    """The points of the bins that may lie within reach of the box ``[lo, hi]`` and belong to
    the slab ``[sl0, sl1)`` along ``split``, each with the shift of its periodic image, into
    ``cand``/``shift``. Returns how many there are (more than ``len(cand)``: call again with
    larger arrays)."""
    i0, i1 = _bin_range(lo[0], hi[0], 0, kept, period, glo, h, nb)
    j0, j1 = _bin_range(lo[1], hi[1], 1, kept, period, glo, h, nb)
    k0, k1 = _bin_range(lo[2], hi[2], 2, kept, period, glo, h, nb)
    n = 0
    cap = cand.shape[0]
    for i in range(i0, i1 + 1):
        iw = i % nb[0]
        if split == 0 and (iw < sl0 or iw >= sl1):
            continue
        sx = (i // nb[0]) * period[0] if period[0] > 0.0 else 0.0
        for j in range(j0, j1 + 1):
            jw = j % nb[1]
            if split == 1 and (jw < sl0 or jw >= sl1):
                continue
            sy = (j // nb[1]) * period[1] if period[1] > 0.0 else 0.0
            for k in range(k0, k1 + 1):
                kw = k % nb[2]
                if split == 2 and (kw < sl0 or kw >= sl1):
                    continue
                sz = (k // nb[2]) * period[2] if period[2] > 0.0 else 0.0
                b = (iw * nb[1] + jw) * nb[2] + kw
                for m in range(bin_start[b], bin_start[b + 1]):
                    if n < cap:
                        cand[n] = bin_pts[m]
                        shift[n, 0] = sx
                        shift[n, 1] = sy
                        shift[n, 2] = sz
                    n += 1
    return n


@_jit
def _add_outer(out, p, base, f, l, s):
    for a in range(3):
        for b in range(3):
            out[p, base + 3 * a + b] += s * f[a] * l[b]


@_jit
def _reach(lo, hi, kept, period, glo, h, nb, bin_start, bin_pts, split, sl0, sl1, cand,
           shift):
    """:func:`_candidates`, with larger arrays when the given ones are too short: returns
    ``(n, cand, shift)``."""
    n = _candidates(lo, hi, kept, period, glo, h, nb, bin_start, bin_pts, split, sl0, sl1,
                    cand, shift)
    if n > cand.shape[0]:
        cand = np.empty(2 * n, np.int64)
        shift = np.empty((2 * n, 3))
        n = _candidates(lo, hi, kept, period, glo, h, nb, bin_start, bin_pts, split, sl0, sl1,
                        cand, shift)
    return n, cand, shift


@_jit
def _offset(u, P, p, shift, m, y, kept):
    """``u = r_p + shift - y`` on the kept axes, 0 on the averaged ones; returns ``|u|²``."""
    for ax in range(3):
        u[ax] = (P[p, ax] + shift[m, ax] - y[ax]) if kept[ax] else 0.0
    return u[0] * u[0] + u[1] * u[1] + u[2] * u[2]


@_jit
def _segment(out, a, l, f, weight, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb,
             bin_start, bin_pts, P, split, sl0, sl1, deriv, cand, shift):
    """Add ``-weight f ⊗ l ∫ phi ds`` of the path ``a + s l`` (s in [0, 1]) to every point of
    the slab ``[sl0, sl1)`` of bins along ``split``; with ``deriv``, also its divergence
    ``weight f (phi(r - end) - phi(r - start))`` (the derivative of the line integral, exact)."""
    s1, s2 = _slab_range(a, l, kept, slo, shi, period)
    if s2 <= s1:
        return cand, shift
    lo = np.empty(3)
    hi = np.empty(3)
    lk = np.empty(3)
    u0 = np.empty(3)
    for ax in range(3):
        e1 = a[ax] + s1 * l[ax]
        e2 = a[ax] + s2 * l[ax]
        lo[ax] = min(e1, e2) - c
        hi[ax] = max(e1, e2) + c
        lk[ax] = l[ax] if kept[ax] else 0.0
    n, cand, shift = _reach(lo, hi, kept, period, glo, h, nb, bin_start, bin_pts, split, sl0,
                            sl1, cand, shift)
    for m in range(n):
        p = cand[m]
        _offset(u0, P, p, shift, m, a, kept)
        val = line_integral(kind, nkept, u0, lk, s1, s2, c, w, A)
        if val != 0.0:
            _add_outer(out, p, CONTACT, f, l, -weight * val)
        if deriv:
            e2 = _phi_on_path(kind, nkept, u0, lk, s2, c, w, A)
            e1 = _phi_on_path(kind, nkept, u0, lk, s1, c, w, A)
            for ax in range(3):
                out[p, DIVC + ax] += weight * f[ax] * (e2 - e1)
    return cand, shift


@_jit
def _phi_on_path(kind, nkept, u0, lk, s, c, w, A):
    if nkept == 0:
        return 1.0
    q2 = ((u0[0] - s * lk[0]) ** 2 + (u0[1] - s * lk[1]) ** 2 + (u0[2] - s * lk[2]) ** 2)
    return phi(kind, q2, c, w, A)


@_jit
def _min_image(d, period):
    for ax in range(3):
        L = period[ax]
        if L > 0.0:
            d[ax] -= L * math.floor(d[ax] / L + 0.5)


@_jit
def _box_of(y, c, lo, hi):
    for ax in range(3):
        lo[ax] = y[ax] - c
        hi[ax] = y[ax] + c


@_jit
def _contacts_slab(out, x, ci, cj, cp, cf, cw, wi, wp, wf, ww, kind, nkept, kept, c, w, A,
                   period, slo, shi, glo, h, nb, bin_start, bin_pts, P, split, sl0, sl1, deriv,
                   rows, wrows):
    l = np.empty(3)
    a = np.empty(3)
    f = np.empty(3)
    li = np.empty(3)
    cand = np.empty(256, np.int64)
    shift = np.empty((256, 3))
    for r in range(rows.shape[0]):
        k = rows[r]
        i = ci[k]
        j = cj[k]
        for ax in range(3):
            li[ax] = x[i, ax] - x[j, ax]
            l[ax] = cp[k, ax] - x[i, ax]
            f[ax] = cf[k, ax]
        _min_image(li, period)
        _min_image(l, period)
        # the path x_j' -> c -> x_i with x_j' = x_i - li and c = x_i + l
        for ax in range(3):
            a[ax] = x[i, ax] - li[ax]
            l[ax] = l[ax] + li[ax]      # from x_j' to the contact point
        cand, shift = _segment(out, a, l, f, cw[k], kind, nkept, kept, c, w, A, period, slo,
                               shi, glo, h, nb, bin_start, bin_pts, P, split, sl0, sl1, deriv,
                               cand, shift)
        for ax in range(3):
            a[ax] = a[ax] + l[ax]       # the contact point
            l[ax] = x[i, ax] - a[ax]    # from it to x_i
        cand, shift = _segment(out, a, l, f, cw[k], kind, nkept, kept, c, w, A, period, slo,
                               shi, glo, h, nb, bin_start, bin_pts, P, split, sl0, sl1, deriv,
                               cand, shift)
    lo = np.empty(3)
    hi = np.empty(3)
    u = np.empty(3)
    for r in range(wrows.shape[0]):
        k = wrows[r]
        i = wi[k]
        for ax in range(3):
            l[ax] = x[i, ax] - wp[k, ax]
            f[ax] = wf[k, ax]
        _min_image(l, period)
        for ax in range(3):
            a[ax] = x[i, ax] - l[ax]    # the wall's contact point
        cand, shift = _segment(out, a, l, f, ww[k], kind, nkept, kept, c, w, A, period, slo,
                               shi, glo, h, nb, bin_start, bin_pts, P, split, sl0, sl1, deriv,
                               cand, shift)
        # the interaction force density at the wall: f phi(r - contact point)
        if not _inside_slab(a, kept, slo, shi, period):
            continue
        _box_of(a, c, lo, hi)
        n, cand, shift = _reach(lo, hi, kept, period, glo, h, nb, bin_start, bin_pts, split,
                                sl0, sl1, cand, shift)
        for m in range(n):
            p = cand[m]
            q2 = _offset(u, P, p, shift, m, a, kept)
            v = phi(kind, q2, c, w, A) if nkept > 0 else 1.0
            for ax in range(3):
                out[p, TRACTION + ax] += ww[k] * v * f[ax]


@_jit
def _particles_slab(out, x, mass, vol, v, acc, use_acc, z, fab, pw, kind, nkept, kept, c, w, A,
                    period, slo, shi, glo, h, nb, bin_start, bin_pts, P, split, sl0, sl1, deriv):
    u = np.empty(3)
    lo = np.empty(3)
    hi = np.empty(3)
    cand = np.empty(256, np.int64)
    shift = np.empty((256, 3))
    for i in range(x.shape[0]):
        if pw[i] == 0.0 or not _inside_slab(x[i], kept, slo, shi, period):
            continue
        _box_of(x[i], c, lo, hi)
        n, cand, shift = _reach(lo, hi, kept, period, glo, h, nb, bin_start, bin_pts, split,
                                sl0, sl1, cand, shift)
        m_i = mass[i] * pw[i]
        for m in range(n):
            p = cand[m]
            q2 = _offset(u, P, p, shift, m, x[i], kept)
            ph = phi(kind, q2, c, w, A) if nkept > 0 else 1.0
            if ph == 0.0:
                continue
            wm = m_i * ph
            out[p, RHO] += wm
            for a in range(3):
                out[p, MOM + a] += wm * v[i, a]
                for b in range(3):
                    out[p, MVV + 3 * a + b] += wm * v[i, a] * v[i, b]
            out[p, NUM] += pw[i] * ph
            out[p, SOLID] += pw[i] * vol[i] * ph
            out[p, COORD] += pw[i] * z[i] * ph
            for a in range(9):
                out[p, FABRIC + a] += pw[i] * fab[i, a] * ph
            if deriv:
                # the gradient of phi(r - x_i) is g u; the flux divergence m v (v · ∇phi)
                g = dphi_over_q(kind, q2, c, w, A) if nkept > 0 else 0.0
                vg = g * (v[i, 0] * u[0] + v[i, 1] * u[1] + v[i, 2] * u[2])
                for a in range(3):
                    out[p, FLUX + a] += m_i * v[i, a] * vg
                    if use_acc:
                        out[p, MA + a] += wm * acc[i, a]


@numba.njit(cache=True, parallel=True)
def accumulate(out, x, mass, vol, v, acc, use_acc, z, fab, pw, ci, cj, cp, cf, cw, wi, wp, wf,
               ww, kind, nkept, kept, c, w, A, period, slo, shi, glo, h, nb, bin_start,
               bin_pts, P, split, cuts, deriv, crow, wrow):
    """Every particle, contact and wall contact into ``out``, one thread per slab of bins
    ``[cuts[t], cuts[t + 1])`` along axis ``split``; ``crow``/``wrow`` list the contacts and
    wall contacts to add (the rows whose weight is not 0)."""
    for t in numba.prange(cuts.shape[0] - 1):
        _particles_slab(out, x, mass, vol, v, acc, use_acc, z, fab, pw, kind, nkept, kept, c, w,
                        A, period, slo, shi, glo, h, nb, bin_start, bin_pts, P, split, cuts[t],
                        cuts[t + 1], deriv)
        _contacts_slab(out, x, ci, cj, cp, cf, cw, wi, wp, wf, ww, kind, nkept, kept, c, w, A,
                       period, slo, shi, glo, h, nb, bin_start, bin_pts, P, split, cuts[t],
                       cuts[t + 1], deriv, crow, wrow)


@_jit
def particle_contact_terms(n, ci, cj, cp, normal, use_normal, x, period):
    """Per particle: its number of contacts ``z`` and its sum of ``n ⊗ n`` over them (``n``
    the unit normal, or the direction from the centroid to the contact point)."""
    z = np.zeros(n)
    fab = np.zeros((n, 9))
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
                _min_image(d, period)
            dn2 = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
            if dn2 == 0.0:
                continue
            z[p] += 1.0
            for a in range(3):
                for b in range(3):
                    fab[p, 3 * a + b] += d[a] * d[b] / dn2
    return z, fab
