"""Hertz normal + Mindlin tangential contact law with history, Coulomb friction and normal and
tangential damping (docs/refdem.md#the-contact-law), for one contact.

Notation: ``n`` is the unit normal from body i to body j, ``d > 0`` the overlap, ``vrel`` the
velocity of j's contact point relative to i's, ``spring`` the accumulated tangential displacement
of j relative to i (3-vector, kept in the tangent plane). The returned force acts on i; j gets its
negative.
"""

import math

from .._numba import inline_njit


@inline_njit
def in_plane(s0, s1, s2, n0, n1, n2):
    """A spring vector turned into the plane normal to ``n``, with its length kept (branch
    free, so that it vectorises in the contact law)."""
    sn = s0 * n0 + s1 * n1 + s2 * n2
    old2 = s0 * s0 + s1 * s1 + s2 * s2
    s0 -= sn * n0
    s1 -= sn * n1
    s2 -= sn * n2
    new2 = s0 * s0 + s1 * s1 + s2 * s2
    rotated = new2 > 0.0
    scale = math.sqrt(old2 / (new2 if rotated else 1.0))
    scale = scale if rotated else 1.0
    return s0 * scale, s1 * scale, s2 * scale


@inline_njit
def contact(d, n0, n1, n2, v0, v1, v2, s0, s1, s2, rstar, estar, gstar, rt, mstar, mu, xi,
            xit, dt, limit, want_energy):
    """One Hertz–Mindlin contact.

    ``rt = sqrt(4 G*/E*)`` is the constant ratio ``sqrt(k_t/k_n)`` of the pair's materials.
    Returns ``(f0, f1, f2, s0, s1, s2, fn, e_damp, e_fric, e_elastic)``: the force on i, the
    updated spring, the normal force magnitude, the energy dissipated this step by damping and by
    friction, and (when ``want_energy``) the elastic energy stored in the contact.

    Written without branches (both the sliding and the sticking force are computed, then one is
    selected), so that a loop of this law over a block of contacts compiles to SIMD instructions.
    """
    vn_rel = v0 * n0 + v1 * n1 + v2 * n2      # > 0: separating
    sq = math.sqrt(rstar * d)
    kn = 2.0 * estar * sq
    fel = 4.0 / 3.0 * estar * sq * d
    mk = 2.0 * math.sqrt(mstar * kn)          # 2 sqrt(m* k_n)
    fn = fel - xi * mk * vn_rel
    fn = max(fn, 0.0) if limit else fn
    # tangential relative velocity
    t0 = v0 - vn_rel * n0
    t1 = v1 - vn_rel * n1
    t2 = v2 - vn_rel * n2
    # keep the spring in the current tangent plane, with its length
    s0, s1, s2 = in_plane(s0, s1, s2, n0, n1, n2)
    s0 = s0 + t0 * dt
    s1 = s1 + t1 * dt
    s2 = s2 + t2 * dt
    kt = 8.0 * gstar * sq
    ct = xit * mk * rt                         # xi_t 2 sqrt(m* k_t)
    e0 = kt * s0
    e1 = kt * s1
    e2 = kt * s2
    cap = mu * max(fn, 0.0)
    emag2 = e0 * e0 + e1 * e1 + e2 * e2
    # work of the damping part actually applied (the clamp may have cut it)
    e_damp = (fn - fel) * (-vn_rel) * dt
    # sliding: the spring is cut back to Coulomb's limit, no tangential damping
    slide = emag2 > cap * cap
    emag = math.sqrt(emag2 if slide else 1.0)
    r = cap / emag
    r = r if slide else 1.0
    # Coulomb's force times the slip it allows
    e_fric = cap * (emag - cap) / kt
    e_fric = e_fric if slide else 0.0
    e0 *= r
    e1 *= r
    e2 *= r
    s0 *= r
    s1 *= r
    s2 *= r
    # sticking: elastic plus viscous force, capped by Coulomb's law
    ft0 = e0 + ct * t0
    ft1 = e1 + ct * t1
    ft2 = e2 + ct * t2
    fmag2 = ft0 * ft0 + ft1 * ft1 + ft2 * ft2
    over = fmag2 > cap * cap
    rc = cap / math.sqrt(fmag2 if over else 1.0)
    rc = rc if over else 1.0
    ft0 = e0 if slide else ft0 * rc
    ft1 = e1 if slide else ft1 * rc
    ft2 = e2 if slide else ft2 * rc
    # work of the viscous part of the applied tangential force against the sliding velocity
    e_damp += ((ft0 - e0) * t0 + (ft1 - e1) * t1 + (ft2 - e2) * t2) * dt
    # force on i: repulsion along -n, tangential force along j's relative motion
    f0 = -fn * n0 + ft0
    f1 = -fn * n1 + ft1
    f2 = -fn * n2 + ft2
    e_el = 0.4 * fel * d + (e0 * e0 + e1 * e1 + e2 * e2) / (2.0 * kt)
    e_el = e_el if want_energy else 0.0
    return f0, f1, f2, s0, s1, s2, fn, e_damp, e_fric, e_el


@inline_njit
def rolling(n0, n1, n2, w0, w1, w2, m0, m1, m2, kn, fn, rr, ir, mur, etar, dt, want_energy):
    """Rolling resistance of one contact: the elastic-plastic spring-dashpot of Ai, Chen, Rotter
    and Ooi (2011, Powder Technology 206, "Assessment of rolling resistance models in discrete
    element simulations", model C).

    ``w`` is the relative angular velocity (w_i - w_j; w_i for a wall) and ``m`` the rolling
    spring: the relative rotation (rad, a vector in the tangent plane) it holds, turned with the
    plane as the normal turns. ``kn`` is the normal stiffness, ``fn`` the normal force, ``rr``
    the rolling radius (R*), ``ir`` the pair's moment of inertia about the contact
    (``1 / (1 / (I_i + m_i r_i^2) + 1 / (I_j + m_j r_j^2))``), ``mur`` the coefficient of
    rolling resistance and ``etar`` the damping ratio. The spring's torque on i is ``-k_r m``
    with ``k_r = 2.25 k_n mur^2 rr^2``, capped at ``mur rr fn`` (the spring then slips back to
    the cap); a viscous torque ``-eta_r 2 sqrt(ir k_r) w_t`` acts while the spring is below the
    cap. Twisting (the normal part of w) is not resisted. Returns
    ``(t0, t1, t2, m0, m1, m2, e_damp, e_fric, e_el)``: the torque on i (j gets its negative),
    the new spring and the energies of the step: a slip dissipates the spring energy the cut
    takes, ``(|k_r m|^2 - cap^2) / (2 k_r)``."""
    wn = w0 * n0 + w1 * n1 + w2 * n2
    u0 = w0 - wn * n0
    u1 = w1 - wn * n1
    u2 = w2 - wn * n2
    # the spring turned into the current tangent plane, with its length
    m0, m1, m2 = in_plane(m0, m1, m2, n0, n1, n2)
    m0 += u0 * dt
    m1 += u1 * dt
    m2 += u2 * dt
    kr = 2.25 * kn * mur * mur * rr * rr
    e0 = -kr * m0
    e1 = -kr * m1
    e2 = -kr * m2
    cap = mur * rr * max(fn, 0.0)
    mag = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    e_damp = 0.0
    e_fric = 0.0
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    if mag > cap:                      # full mobilisation: the spring slips to the cap, the
        # energy it gives up dissipated (as a cap that falls with the normal force also takes)
        e_fric = (mag * mag - cap * cap) / (2.0 * kr)
        r = cap / mag
        m0 *= r
        m1 *= r
        m2 *= r
        e0 *= r
        e1 *= r
        e2 *= r
    else:                              # elastic: the dashpot acts too
        cr = etar * 2.0 * math.sqrt(ir * kr)
        t0 = -cr * u0
        t1 = -cr * u1
        t2 = -cr * u2
        e_damp = cr * (u0 * u0 + u1 * u1 + u2 * u2) * dt
    e_el = 0.5 * kr * (m0 * m0 + m1 * m1 + m2 * m2) if want_energy else 0.0
    return e0 + t0, e1 + t1, e2 + t2, m0, m1, m2, e_damp, e_fric, e_el
