"""Geometry of three-axis ellipsoids for contact detection (scalar compiled functions).

An ellipsoid has semi-axes ``a >= b >= c`` along its body axes and an orientation ``q`` (unit
quaternion, scalar first, body to global). Its shape matrix is ``M = R diag(a², b², c²) Rᵀ``,
kept as the six entries ``(m00, m01, m02, m11, m12, m22)``. ``x`` is on the surface when
``(x - x0)ᵀ M⁻¹ (x - x0) = 1``.

Contact of two ellipsoids (Perram & Wertheim 1985). ``F(λ) = λ(1-λ) rᵀ G(λ)⁻¹ r`` with
``G = (1-λ) M_A + λ M_B`` and ``r = x_B - x_A``. It is concave on ``[0, 1]``, and its maximum is
below 1 exactly when the two overlap. It is maximised by Newton's method on ``F'(λ) = 0``, kept
inside a bisection bracket. At the maximum, ``k = G⁻¹ r`` is the common normal of the two
ellipsoids scaled until they just touch. ``k / |k|`` is the starting normal; one Newton step
on the sphere then takes it to the minimum of the support-distance overlap below, the common
normal of the overlapping surfaces (``refine_normal``), from A to B.

The overlap is measured along that normal from the support distances. ``h(n) = sqrt(nᵀ M n)``
is the distance from an ellipsoid's centre to its tangent plane of normal ``n``, so
``d = h_A(n) + h_B(n) - r·n``. The surfaces' points farthest along ``±n`` are
``p_A = x_A + M_A n / h_A`` and ``p_B = x_B - M_B n / h_B``, and the contact point is their
midpoint. For spheres all of this reduces to ``d = r_A + r_B - |r|`` and the usual contact
point.

Hertz radius: at the point with outward normal ``n`` the Gaussian curvature of the ellipsoid is
``K = h(n)⁴ / (a b c)²``. Each body's radius is ``R = K^(-1/2) = a b c / h(n)²`` (``r`` for a
sphere), and the pair's is ``R* = R_A R_B / (R_A + R_B)``; a flat wall has an infinite radius.
"""

import math

from .._numba import njit

# convergence of lambda: Newton's step below this leaves F within about 1e-14 of its maximum
# (it is flat there) and k within about 1e-7, which the refinement to the common normal takes
# out (tests/test_refdem_ellipsoid_geometry.py: the same worst normal and overlap errors as at
# 1e-12, with 2.8-3.0 iterations per call in settled beds instead of 3.5-3.6)
PW_TOL = 1e-7
PW_MAXIT = 50
REFINE = 1              # Newton steps from the Perram–Wertheim normal to the common normal


@njit
def rotation(q0, q1, q2, q3):
    """The rotation matrix (body to global) of a unit quaternion, row by row."""
    return (1.0 - 2.0 * (q2 * q2 + q3 * q3), 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q1 * q1 + q3 * q3), 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2))


@njit
def shape_matrix(q0, q1, q2, q3, a, b, c):
    """``M = R diag(a², b², c²) Rᵀ`` as (m00, m01, m02, m11, m12, m22)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation(q0, q1, q2, q3)
    s0 = a * a
    s1 = b * b
    s2 = c * c
    m00 = r00 * r00 * s0 + r01 * r01 * s1 + r02 * r02 * s2
    m01 = r00 * r10 * s0 + r01 * r11 * s1 + r02 * r12 * s2
    m02 = r00 * r20 * s0 + r01 * r21 * s1 + r02 * r22 * s2
    m11 = r10 * r10 * s0 + r11 * r11 * s1 + r12 * r12 * s2
    m12 = r10 * r20 * s0 + r11 * r21 * s1 + r12 * r22 * s2
    m22 = r20 * r20 * s0 + r21 * r21 * s1 + r22 * r22 * s2
    return m00, m01, m02, m11, m12, m22


@njit
def sym_inverse(g00, g01, g02, g11, g12, g22):
    """The inverse of a symmetric positive definite 3x3 matrix (cofactors), as 6 entries."""
    c00 = g11 * g22 - g12 * g12
    c01 = g02 * g12 - g01 * g22
    c02 = g01 * g12 - g02 * g11
    c11 = g00 * g22 - g02 * g02
    c12 = g01 * g02 - g00 * g12
    c22 = g00 * g11 - g01 * g01
    inv = 1.0 / (g00 * c00 + g01 * c01 + g02 * c02)
    return c00 * inv, c01 * inv, c02 * inv, c11 * inv, c12 * inv, c22 * inv


@njit
def sym_solve(g00, g01, g02, g11, g12, g22, r0, r1, r2):
    """Solve ``G k = r`` for a symmetric positive definite 3x3 ``G``."""
    i00, i01, i02, i11, i12, i22 = sym_inverse(g00, g01, g02, g11, g12, g22)
    return sym_apply(i00, i01, i02, i11, i12, i22, r0, r1, r2)


@njit
def sym_apply(m00, m01, m02, m11, m12, m22, v0, v1, v2):
    return (m00 * v0 + m01 * v1 + m02 * v2,
            m01 * v0 + m11 * v1 + m12 * v2,
            m02 * v0 + m12 * v1 + m22 * v2)


@njit
def perram_wertheim(a00, a01, a02, a11, a12, a22, b00, b01, b02, b11, b12, b22, r0, r1, r2,
                    lam0=0.5, apart_exit=False):
    """Maximise the Perram–Wertheim function from ``lam0``. Returns ``(F_max, k0, k1, k2,
    iterations)``: overlap when ``F_max < 1``; ``k`` is along the contact normal from A to B.
    Each iteration inverts ``G`` once and applies it to ``r`` and to ``D k``.

    With ``apart_exit`` it stops as soon as ``F(lambda) >= 1`` at an iterate: F_max is at least
    that, so the pair is certainly apart, and the value returned is then that ``F(lambda)``,
    not F_max (the overlap decision is the same)."""
    d00 = b00 - a00
    d01 = b01 - a01
    d02 = b02 - a02
    d11 = b11 - a11
    d12 = b12 - a12
    d22 = b22 - a22
    lo = 0.0
    hi = 1.0
    lam = lam0
    it = 0
    k0 = k1 = k2 = 0.0
    rk = 0.0
    for it in range(1, PW_MAXIT + 1):
        u = 1.0 - lam
        i00, i01, i02, i11, i12, i22 = sym_inverse(
            u * a00 + lam * b00, u * a01 + lam * b01, u * a02 + lam * b02,
            u * a11 + lam * b11, u * a12 + lam * b12, u * a22 + lam * b22)
        k0, k1, k2 = sym_apply(i00, i01, i02, i11, i12, i22, r0, r1, r2)
        rk = r0 * k0 + r1 * k1 + r2 * k2
        if apart_exit and lam * u * rk >= 1.0:
            return lam * u * rk, k0, k1, k2, it
        e0, e1, e2 = sym_apply(d00, d01, d02, d11, d12, d22, k0, k1, k2)
        kdk = k0 * e0 + k1 * e1 + k2 * e2
        f1 = (1.0 - 2.0 * lam) * rk - lam * u * kdk
        if f1 > 0.0:
            lo = lam
        else:
            hi = lam
        p0, p1, p2 = sym_apply(i00, i01, i02, i11, i12, i22, e0, e1, e2)
        # k' = -G^-1 D k, so D k . k' = -(e . p)
        f2 = -2.0 * rk - 2.0 * (1.0 - 2.0 * lam) * kdk + 2.0 * lam * u * (e0 * p0 + e1 * p1 +
                                                                              e2 * p2)
        if f2 < 0.0:
            step = f1 / f2
            if abs(step) < PW_TOL:
                break            # F is flat to second order there: k and F stand
            new = lam - step
        else:
            new = 0.5 * (lo + hi)
        if not (lo < new < hi):
            new = 0.5 * (lo + hi)
        lam = new
    fmax = lam * (1.0 - lam) * rk
    return fmax, k0, k1, k2, it


@njit
def refine_normal(n0, n1, n2, a00, a01, a02, a11, a12, a22, b00, b01, b02, b11, b12, b22,
                  r0, r1, r2, iterations):
    """Newton steps on the unit sphere towards the minimum of the support-distance overlap
    ``g(n) = h_A(n) + h_B(n) - r·n``. There the surfaces' farthest points along ``±n`` face each
    other along ``n`` (the common normal), and the force along ``n`` is the gradient of an
    overlap potential, so elastic contacts conserve energy. A step that is not a descent, or
    turns the normal by more than 0.1 rad, is not taken."""
    for _ in range(iterations):
        a0, a1, a2 = sym_apply(a00, a01, a02, a11, a12, a22, n0, n1, n2)
        b0, b1, b2 = sym_apply(b00, b01, b02, b11, b12, b22, n0, n1, n2)
        ha = math.sqrt(n0 * a0 + n1 * a1 + n2 * a2)
        hb = math.sqrt(n0 * b0 + n1 * b1 + n2 * b2)
        g0 = a0 / ha + b0 / hb - r0
        g1 = a1 / ha + b1 / hb - r1
        g2 = a2 / ha + b2 / hb - r2
        gn = g0 * n0 + g1 * n1 + g2 * n2
        # a tangent basis t, s
        if abs(n0) < 0.9:
            t0, t1, t2 = 0.0, n2, -n1
        else:
            t0, t1, t2 = -n2, 0.0, n0
        tl = 1.0 / math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        t0 *= tl
        t1 *= tl
        t2 *= tl
        s0 = n1 * t2 - n2 * t1
        s1 = n2 * t0 - n0 * t2
        s2 = n0 * t1 - n1 * t0
        # Hessian of h at n: (M - (M n)(M n)ᵀ / h²) / h, for both bodies, in the basis t, s
        at_ = a0 * t0 + a1 * t1 + a2 * t2
        as_ = a0 * s0 + a1 * s1 + a2 * s2
        bt_ = b0 * t0 + b1 * t1 + b2 * t2
        bs_ = b0 * s0 + b1 * s1 + b2 * s2
        mt0, mt1, mt2 = sym_apply(a00, a01, a02, a11, a12, a22, t0, t1, t2)
        ms0, ms1, ms2 = sym_apply(a00, a01, a02, a11, a12, a22, s0, s1, s2)
        nt0, nt1, nt2 = sym_apply(b00, b01, b02, b11, b12, b22, t0, t1, t2)
        ns0, ns1, ns2 = sym_apply(b00, b01, b02, b11, b12, b22, s0, s1, s2)
        htt = ((t0 * mt0 + t1 * mt1 + t2 * mt2) - at_ * at_ / (ha * ha)) / ha + \
            ((t0 * nt0 + t1 * nt1 + t2 * nt2) - bt_ * bt_ / (hb * hb)) / hb - gn
        hss = ((s0 * ms0 + s1 * ms1 + s2 * ms2) - as_ * as_ / (ha * ha)) / ha + \
            ((s0 * ns0 + s1 * ns1 + s2 * ns2) - bs_ * bs_ / (hb * hb)) / hb - gn
        hts = ((t0 * ms0 + t1 * ms1 + t2 * ms2) - at_ * as_ / (ha * ha)) / ha + \
            ((t0 * ns0 + t1 * ns1 + t2 * ns2) - bt_ * bs_ / (hb * hb)) / hb
        gt = g0 * t0 + g1 * t1 + g2 * t2
        gs = g0 * s0 + g1 * s1 + g2 * s2
        det = htt * hss - hts * hts
        if not (htt > 0.0 and det > 0.0):
            break
        dt_ = -(hss * gt - hts * gs) / det
        ds_ = -(htt * gs - hts * gt) / det
        if dt_ * dt_ + ds_ * ds_ > 0.01:
            break
        n0 += dt_ * t0 + ds_ * s0
        n1 += dt_ * t1 + ds_ * s1
        n2 += dt_ * t2 + ds_ * s2
        nl = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        n0 *= nl
        n1 *= nl
        n2 *= nl
    return n0, n1, n2


@njit
def pair_geometry(xa0, xa1, xa2, a00, a01, a02, a11, a12, a22, vol_a,
                  xb0, xb1, xb2, b00, b01, b02, b11, b12, b22, vol_b):
    """Contact of two ellipsoids. ``vol_*`` is each one's ``a b c``.

    Returns ``(d, n0, n1, n2, c0, c1, c2, rstar, iterations)``: the overlap (``<= 0``: apart),
    the unit normal from A to B, the contact point and the Hertz radius."""
    r0 = xb0 - xa0
    r1 = xb1 - xa1
    r2 = xb2 - xa2
    # start from the share of the support distances along the centre line (exact for spheres)
    e0, e1, e2 = sym_apply(a00, a01, a02, a11, a12, a22, r0, r1, r2)
    ha = math.sqrt(r0 * e0 + r1 * e1 + r2 * e2)
    e0, e1, e2 = sym_apply(b00, b01, b02, b11, b12, b22, r0, r1, r2)
    hb = math.sqrt(r0 * e0 + r1 * e1 + r2 * e2)
    fmax, k0, k1, k2, it = perram_wertheim(a00, a01, a02, a11, a12, a22,
                                           b00, b01, b02, b11, b12, b22, r0, r1, r2,
                                           ha / (ha + hb), True)
    if fmax >= 1.0:
        return -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, it
    kn = 1.0 / math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
    n0, n1, n2 = refine_normal(k0 * kn, k1 * kn, k2 * kn, a00, a01, a02, a11, a12, a22,
                               b00, b01, b02, b11, b12, b22, r0, r1, r2, REFINE)
    ma0, ma1, ma2 = sym_apply(a00, a01, a02, a11, a12, a22, n0, n1, n2)
    mb0, mb1, mb2 = sym_apply(b00, b01, b02, b11, b12, b22, n0, n1, n2)
    ha = math.sqrt(n0 * ma0 + n1 * ma1 + n2 * ma2)
    hb = math.sqrt(n0 * mb0 + n1 * mb1 + n2 * mb2)
    d = ha + hb - (r0 * n0 + r1 * n1 + r2 * n2)
    c0 = 0.5 * (xa0 + ma0 / ha + xb0 - mb0 / hb)
    c1 = 0.5 * (xa1 + ma1 / ha + xb1 - mb1 / hb)
    c2 = 0.5 * (xa2 + ma2 / ha + xb2 - mb2 / hb)
    ra = vol_a / (ha * ha)
    rb = vol_b / (hb * hb)
    return d, n0, n1, n2, c0, c1, c2, ra * rb / (ra + rb), it


@njit
def wall_geometry(x0, x1, x2, m00, m01, m02, m11, m12, m22, vol, p0, p1, p2, w0, w1, w2):
    """Contact of an ellipsoid with the plane through ``p`` of inward unit normal ``w`` (closed
    form). Returns ``(d, c0, c1, c2, R)``: the overlap, the contact point (midway through the
    overlap, on the deepest point's normal) and the ellipsoid's Hertz radius there."""
    e0, e1, e2 = sym_apply(m00, m01, m02, m11, m12, m22, w0, w1, w2)
    h = math.sqrt(w0 * e0 + w1 * e1 + w2 * e2)
    dist = (x0 - p0) * w0 + (x1 - p1) * w1 + (x2 - p2) * w2
    d = h - dist
    # the deepest point x - M w / h, moved half the overlap back along w
    c0 = x0 - e0 / h + 0.5 * d * w0
    c1 = x1 - e1 / h + 0.5 * d * w1
    c2 = x2 - e2 / h + 0.5 * d * w2
    return d, c0, c1, c2, vol / (h * h)
