"""Compiled loops for three-axis ellipsoids, beside the sphere loops they share the list with.

The pair list, its rebuilds, the spring slots and the canonical order are the sphere kernels'
(``kernels.spheres``): the broad phase uses each ellipsoid's bounding sphere (``radius`` is its
largest semi-axis ``a``), which does not change as it turns, so the skin criterion on the
centres stays valid. Per particle, beside the sphere arrays: semi-axes ``semi (n, 3)``,
orientation ``q (n, 4)`` (unit quaternion, scalar first, body to global), angular momentum
``L (n, 3)`` (global frame), principal moments ``ib (n, 3)``, and the derived shape matrices
``M (n, 6)``, ``a b c`` (``vol``) and global angular velocity ``w = R I⁻¹ Rᵀ L``.

Rotation (Euler's equations with the gyroscopic term): a half kick adds ``T dt/2`` to ``L``;
the drift turns the body freely for ``dt`` by the symmetric splitting of Dullweber, Leimkuhler
and McLachlan (1997, "NO_SQUISH"). It makes exact rotations about the body axes 1, 2, 3, 2, 1
for dt/2, dt/2, dt, dt/2, dt/2. It keeps |L| and the quaternion's norm (renormalised each step),
and it is time-reversible.

Rolling damping (optional, ``[material] rolling_damping``): a smooth convex body rocking on
another rolls without slip, and the contact law (docs/refdem.md#the-contact-law) then dissipates
almost nothing. A lone ellipsoid
rocks on a floor for seconds, and a bed never reaches rest. With a rolling damping ratio ``xi_r``,
each contact adds the couple ``-eta (w_i - w_j)`` on i (and its opposite on j), with
``eta = xi_r 2 sqrt(k_n R*² I*)``. Here ``k_n = 2 E* sqrt(R* d)``, and ``I*`` is the pair's
effective moment of inertia, from each body's mean principal moment. It only opposes relative
rotation and vanishes at rest, so static states and their stress are the undamped law's.

Rolling resistance (optional, ``[material] rolling_resistance``): the spheres' elastic–plastic
couple (``physics.hertz_mindlin.rolling``) with the contact's Hertz radius as rolling radius and
each body's moment of inertia about the contact point; its springs are ``nb_r`` (pairs) and
``whist[..., 3:6]`` (walls), as for spheres.
"""

import math

from .._numba import njit
from ..physics.ellipsoid import pair_geometry, rotation, shape_matrix, wall_geometry
from ..physics.hertz_mindlin import contact, rolling
from .spheres import (C_CROSS, C_PAIRS, C_WALLS, E_DAMP, E_ELASTIC, E_FRIC, P_DT,
                      P_ESTAR, P_ESTAR_W, P_ETAR, P_GSTAR, P_GSTAR_W, P_LIMIT, P_MU, P_MU_W,
                      P_MUR, P_RSTAR, P_RT, P_RT_W, P_XI, P_XIR, P_XIT, add_pair_force,
                      CYLINDER, check_finite, cylinder_plane, damped_pair,
                      record_contact, unpack_state, wall_rolling, wall_sum, weights)


@njit
def derive(first, last, q, L, ib, semi, w, M, with_w, with_m=True):
    """Shape matrices (``with_m``) and angular velocities (``with_w``) of particles
    first..last-1."""
    for i in range(first, last):
        if with_m:
            m = shape_matrix(q[i, 0], q[i, 1], q[i, 2], q[i, 3], semi[i, 0], semi[i, 1],
                             semi[i, 2])
            for k in range(6):
                M[i, k] = m[k]
        if with_w:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation(q[i, 0], q[i, 1], q[i, 2],
                                                                  q[i, 3])
            # body angular momentum, then omega_body = pi / I, then to the global frame
            p0 = (r00 * L[i, 0] + r10 * L[i, 1] + r20 * L[i, 2]) / ib[i, 0]
            p1 = (r01 * L[i, 0] + r11 * L[i, 1] + r21 * L[i, 2]) / ib[i, 1]
            p2 = (r02 * L[i, 0] + r12 * L[i, 1] + r22 * L[i, 2]) / ib[i, 2]
            w[i, 0] = r00 * p0 + r01 * p1 + r02 * p2
            w[i, 1] = r10 * p0 + r11 * p1 + r12 * p2
            w[i, 2] = r20 * p0 + r21 * p1 + r22 * p2


@njit
def _turn(q, pi_, axis, phi):
    """Rotate the body by ``phi`` about its own axis ``axis``: q <- q (cos phi/2, sin phi/2 e);
    the body components of the fixed angular momentum turn by -phi."""
    c = math.cos(0.5 * phi)
    s = math.sin(0.5 * phi)
    q0, q1, q2, q3 = q
    if axis == 0:
        q = (q0 * c - q1 * s, q1 * c + q0 * s, q2 * c + q3 * s, q3 * c - q2 * s)
    elif axis == 1:
        q = (q0 * c - q2 * s, q1 * c - q3 * s, q2 * c + q0 * s, q3 * c + q1 * s)
    else:
        q = (q0 * c - q3 * s, q1 * c + q2 * s, q2 * c - q1 * s, q3 * c + q0 * s)
    cp = c * c - s * s          # cos(phi) and sin(phi) from the half angle's
    sp = 2.0 * s * c
    p0, p1, p2 = pi_
    if axis == 0:
        pi_ = (p0, cp * p1 + sp * p2, -sp * p1 + cp * p2)
    elif axis == 1:
        pi_ = (cp * p0 - sp * p2, p1, sp * p0 + cp * p2)
    else:
        pi_ = (cp * p0 + sp * p1, -sp * p0 + cp * p1, p2)
    return q, pi_


@njit
def free_rotation(q, L, ib, i, dt):
    """Turn particle i freely for ``dt`` (NO_SQUISH splitting 1, 2, 3, 2, 1)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
    pi_ = (r00 * L[i, 0] + r10 * L[i, 1] + r20 * L[i, 2],
           r01 * L[i, 0] + r11 * L[i, 1] + r21 * L[i, 2],
           r02 * L[i, 0] + r12 * L[i, 1] + r22 * L[i, 2])
    qq = (q[i, 0], q[i, 1], q[i, 2], q[i, 3])
    h = 0.5 * dt
    qq, pi_ = _turn(qq, pi_, 0, pi_[0] / ib[i, 0] * h)
    qq, pi_ = _turn(qq, pi_, 1, pi_[1] / ib[i, 1] * h)
    qq, pi_ = _turn(qq, pi_, 2, pi_[2] / ib[i, 2] * dt)
    qq, pi_ = _turn(qq, pi_, 1, pi_[1] / ib[i, 1] * h)
    qq, pi_ = _turn(qq, pi_, 0, pi_[0] / ib[i, 0] * h)
    norm = 1.0 / math.sqrt(qq[0] ** 2 + qq[1] ** 2 + qq[2] ** 2 + qq[3] ** 2)
    for k in range(4):
        q[i, k] = qq[k] * norm


@njit
def kick(v, L, w, F, T, mass, q, ib, semi, M, nown, h, alpha, energy):
    """Half kick of the owned particles (v and L), then their angular velocities. With local
    damping ``alpha > 0`` each component of F and T (global frame) is ``spheres.damped``
    against v and w first, its work added to ``energy[E_DAMP]``."""
    e = 0.0
    for i in range(nown):
        im = h / mass[i]
        for a in range(3):
            f, t, work = damped_pair(F[i, a], T[i, a], v[i, a], w[i, a], alpha, h)
            e += work
            v[i, a] += f * im
            L[i, a] += t * h
    energy[E_DAMP] += e
    derive(0, nown, q, L, ib, semi, w, M, True, False)     # q, so M, unchanged


@njit
def kick_drift(x, v, L, w, F, T, mass, q, ib, semi, M, nown, h, dt, x_ref, half2, alpha, energy):
    """Half kick (as :func:`kick`), drift and free rotation of the owned particles, then their
    shape matrices and angular velocities. Returns True when one has moved more than half the
    skin."""
    far = False
    e = 0.0
    for i in range(nown):
        im = h / mass[i]
        for a in range(3):
            f, t, work = damped_pair(F[i, a], T[i, a], v[i, a], w[i, a], alpha, h)
            e += work
            v[i, a] += f * im
            L[i, a] += t * h
            x[i, a] += v[i, a] * dt
        free_rotation(q, L, ib, i, dt)
        d0 = x[i, 0] - x_ref[i, 0]
        d1 = x[i, 1] - x_ref[i, 1]
        d2 = x[i, 2] - x_ref[i, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > half2:
            far = True
    energy[E_DAMP] += e
    derive(0, nown, q, L, ib, semi, w, M, True)
    return far


@njit
def _apart(nb_s, nb_r, k, rolls):
    """Pair k is not in contact: its springs are cleared."""
    for a in range(3):
        nb_s[k, a] = 0.0
        if rolls:
            nb_r[k, a] = 0.0


@njit
def pair_forces(x, v, w, M, semi, radius, mass, inertia, gravity, nown, proc, row_start, nb_j,
                nb_s, nb_r, F, T, prm, energy, record, rec, counts, stats, shift):
    """The ellipsoid version of ``spheres.pair_forces`` (same canonical order; in a periodic
    run the second particle's position and velocity with the two image shifts' difference).
    ``stats`` accumulates (narrow-phase calls, Newton iterations). With rolling resistance
    (``prm[P_MUR] > 0``) the rolling springs are ``nb_r``."""
    nloc = row_start.shape[0] - 1
    dt = prm[P_DT]
    limit = prm[P_LIMIT] > 0.5
    fixed_r = prm[P_RSTAR]
    xir = prm[P_XIR]
    rolls = prm[P_MUR] > 0.0
    shifted = shift.shape[0] > 0
    weights(F, T, mass, gravity, nloc)
    npair = 0
    ncross = 0
    e_el = 0.0
    e_damp = 0.0
    e_fric = 0.0
    for p in range(nloc):
        i = proc[p]
        k0 = row_start[i]
        k1 = row_start[i + 1]
        if k0 == k1:
            continue
        mine = i < nown
        vol_i = semi[i, 0] * semi[i, 1] * semi[i, 2]
        for k in range(k0, k1):
            j = nb_j[k]
            xj0 = x[j, 0]
            xj1 = x[j, 1]
            xj2 = x[j, 2]
            vj0 = v[j, 0]
            vj1 = v[j, 1]
            vj2 = v[j, 2]
            if shifted:
                xj0 += shift[j, 0] - shift[i, 0]
                xj1 += shift[j, 1] - shift[i, 1]
                xj2 += shift[j, 2] - shift[i, 2]
                vj0 += shift[j, 3] - shift[i, 3]
                vj1 += shift[j, 4] - shift[i, 4]
                vj2 += shift[j, 5] - shift[i, 5]
            b0 = xj0 - x[i, 0]
            b1 = xj1 - x[i, 1]
            b2 = xj2 - x[i, 2]
            rsum = radius[i] + radius[j]
            dist2 = b0 * b0 + b1 * b1 + b2 * b2
            if dist2 >= rsum * rsum:
                _apart(nb_s, nb_r, k, rolls)
                continue
            # separating-axis test along the centre line: apart when the centres are further
            # apart than the two support distances along it (cheap; spares the narrow phase)
            ha2 = (M[i, 0] * b0 * b0 + M[i, 3] * b1 * b1 + M[i, 5] * b2 * b2 +
                   2.0 * (M[i, 1] * b0 * b1 + M[i, 2] * b0 * b2 + M[i, 4] * b1 * b2))
            hb2 = (M[j, 0] * b0 * b0 + M[j, 3] * b1 * b1 + M[j, 5] * b2 * b2 +
                   2.0 * (M[j, 1] * b0 * b1 + M[j, 2] * b0 * b2 + M[j, 4] * b1 * b2))
            # h_A(u) + h_B(u) <= |r| with u = r/|r|  <=>  sqrt(ha2) + sqrt(hb2) <= |r|²
            if math.sqrt(ha2) + math.sqrt(hb2) <= dist2:
                _apart(nb_s, nb_r, k, rolls)
                continue
            d, n0, n1, n2, c0, c1, c2, rstar, it = pair_geometry(
                x[i, 0], x[i, 1], x[i, 2], M[i, 0], M[i, 1], M[i, 2], M[i, 3], M[i, 4], M[i, 5],
                vol_i, xj0, xj1, xj2, M[j, 0], M[j, 1], M[j, 2], M[j, 3], M[j, 4],
                M[j, 5], semi[j, 0] * semi[j, 1] * semi[j, 2])
            stats[0] += 1
            stats[1] += it
            if d <= 0.0:
                _apart(nb_s, nb_r, k, rolls)
                continue
            if fixed_r > 0.0:
                rstar = fixed_r
            # lever arms and the velocity of j's contact point relative to i's
            la0 = c0 - x[i, 0]
            la1 = c1 - x[i, 1]
            la2 = c2 - x[i, 2]
            lb0 = c0 - xj0
            lb1 = c1 - xj1
            lb2 = c2 - xj2
            u0 = vj0 + w[j, 1] * lb2 - w[j, 2] * lb1 - (v[i, 0] + w[i, 1] * la2 - w[i, 2] * la1)
            u1 = vj1 + w[j, 2] * lb0 - w[j, 0] * lb2 - (v[i, 1] + w[i, 2] * la0 - w[i, 0] * la2)
            u2 = vj2 + w[j, 0] * lb1 - w[j, 1] * lb0 - (v[i, 2] + w[i, 0] * la1 - w[i, 1] * la0)
            mi = mass[i]
            mj = mass[j]
            f0, f1, f2, s0, s1, s2, fn, ed, ef, ee = contact(
                d, n0, n1, n2, u0, u1, u2, nb_s[k, 0], nb_s[k, 1], nb_s[k, 2], rstar,
                prm[P_ESTAR], prm[P_GSTAR], prm[P_RT], mi * mj / (mi + mj), prm[P_MU], prm[P_XI],
                prm[P_XIT], dt, limit, record)
            nb_s[k, 0] = s0
            nb_s[k, 1] = s1
            nb_s[k, 2] = s2
            if mine:
                e_damp += ed
                e_fric += ef
                e_el += ee
            if mine != (j < nown):
                ncross += 1
            add_pair_force(F, i, j, f0, f1, f2)
            T[i, 0] += la1 * f2 - la2 * f1
            T[i, 1] += la2 * f0 - la0 * f2
            T[i, 2] += la0 * f1 - la1 * f0
            T[j, 0] -= lb1 * f2 - lb2 * f1
            T[j, 1] -= lb2 * f0 - lb0 * f2
            T[j, 2] -= lb0 * f1 - lb1 * f0
            if xir > 0.0:
                ii = inertia[i]
                ij = inertia[j]
                eta = xir * 2.0 * math.sqrt(2.0 * prm[P_ESTAR] * math.sqrt(rstar * d) *
                                            rstar * rstar * ii * ij / (ii + ij))
                r0 = w[i, 0] - w[j, 0]
                r1 = w[i, 1] - w[j, 1]
                r2 = w[i, 2] - w[j, 2]
                T[i, 0] -= eta * r0
                T[i, 1] -= eta * r1
                T[i, 2] -= eta * r2
                T[j, 0] += eta * r0
                T[j, 1] += eta * r1
                T[j, 2] += eta * r2
                if mine:
                    e_damp += eta * (r0 * r0 + r1 * r1 + r2 * r2) * dt
            if rolls:
                # the pair's moment of inertia about the contact, from each body's mean
                # principal moment and its lever arm to the contact point
                ir = 1.0 / (1.0 / (inertia[i] + mi * (la0 * la0 + la1 * la1 + la2 * la2))
                            + 1.0 / (inertia[j] + mj * (lb0 * lb0 + lb1 * lb1 + lb2 * lb2)))
                t0, t1, t2, r0, r1, r2, ed, ef, ee = rolling(
                    n0, n1, n2, w[i, 0] - w[j, 0], w[i, 1] - w[j, 1], w[i, 2] - w[j, 2],
                    nb_r[k, 0], nb_r[k, 1], nb_r[k, 2],
                    2.0 * prm[P_ESTAR] * math.sqrt(rstar * d), fn, rstar, ir, prm[P_MUR],
                    prm[P_ETAR], dt, record)
                nb_r[k, 0] = r0
                nb_r[k, 1] = r1
                nb_r[k, 2] = r2
                add_pair_force(T, i, j, t0, t1, t2)       # the couple on i, its reaction on j
                if mine:
                    e_damp += ed
                    e_fric += ef
                    e_el += ee
            if record:
                record_contact(rec, npair, i, j, c0, c1, c2, f0, f1, f2)
            npair += 1
    energy[E_DAMP] += e_damp
    energy[E_FRIC] += e_fric
    if record:
        energy[E_ELASTIC] = e_el
    counts[C_PAIRS] = npair
    counts[C_CROSS] = ncross


@njit
def wall_forces(x, v, w, M, semi, mass, inertia, nown, near, whist, wa, F, T, prm, energy,
                record, rec_w, counts):
    """Contacts of the owned ellipsoids with the walls in their masks (closed form); moving
    walls and the walls' sums as in ``spheres.wall_forces``."""
    walls_p, walls_n, sums = wa.p, wa.n, wa.sums
    sums[:] = 0.0
    estar_w = prm[P_ESTAR_W]
    dt = prm[P_DT]
    limit = prm[P_LIMIT] > 0.5
    fixed_r = prm[P_RSTAR]
    xir = prm[P_XIR]
    rolls = prm[P_MUR] > 0.0
    nwall = 0
    e_el = 0.0
    e_damp = 0.0
    e_fric = 0.0
    for i in range(nown):
        mask = near[i]
        if mask == 0:
            continue
        for k in range(walls_p.shape[0]):
            if not (mask >> k) & 1:
                continue
            if wa.kind[k] == CYLINDER:      # the tangent plane at the centre's azimuth
                q0, q1, q2, m0, m1, m2 = cylinder_plane(wa, k, x[i, 0], x[i, 1], x[i, 2])
            else:
                q0 = walls_p[k, 0]
                q1 = walls_p[k, 1]
                q2 = walls_p[k, 2]
                m0 = walls_n[k, 0]
                m1 = walls_n[k, 1]
                m2 = walls_n[k, 2]
            d, c0, c1, c2, rad = wall_geometry(
                x[i, 0], x[i, 1], x[i, 2], M[i, 0], M[i, 1], M[i, 2], M[i, 3], M[i, 4], M[i, 5],
                semi[i, 0] * semi[i, 1] * semi[i, 2], q0, q1, q2, m0, m1, m2)
            if d <= 0.0:
                for c in range(whist.shape[2]):
                    whist[i, k, c] = 0.0
                continue
            if fixed_r > 0.0:
                rad = fixed_r
            la0 = c0 - x[i, 0]
            la1 = c1 - x[i, 1]
            la2 = c2 - x[i, 2]
            u0 = -(v[i, 0] + w[i, 1] * la2 - w[i, 2] * la1)
            u1 = -(v[i, 1] + w[i, 2] * la0 - w[i, 0] * la2)
            u2 = -(v[i, 2] + w[i, 0] * la1 - w[i, 1] * la0)
            if wa.speed[k] != 0.0:               # the wall's velocity, along its normal m
                u0 += wa.speed[k] * m0
                u1 += wa.speed[k] * m1
                u2 += wa.speed[k] * m2
            f0, f1, f2, s0, s1, s2, fn, ed, ef, ee = contact(
                d, -m0, -m1, -m2, u0, u1, u2, whist[i, k, 0], whist[i, k, 1], whist[i, k, 2],
                rad, prm[P_ESTAR_W], prm[P_GSTAR_W], prm[P_RT_W], mass[i], prm[P_MU_W],
                prm[P_XI], prm[P_XIT], dt, limit, record)
            whist[i, k, 0] = s0
            whist[i, k, 1] = s1
            whist[i, k, 2] = s2
            e_damp += ed
            e_fric += ef
            e_el += ee
            F[i, 0] += f0
            F[i, 1] += f1
            F[i, 2] += f2
            T[i, 0] += la1 * f2 - la2 * f1
            T[i, 1] += la2 * f0 - la0 * f2
            T[i, 2] += la0 * f1 - la1 * f0
            kn = 2.0 * estar_w * math.sqrt(rad * d)
            wall_sum(sums, k, f0, f1, f2, m0, m1, m2, kn, mass[i], prm[P_XI], dt)
            if xir > 0.0:
                eta = xir * 2.0 * math.sqrt(2.0 * prm[P_ESTAR_W] * math.sqrt(rad * d) * rad * rad *
                                            inertia[i])
                T[i, 0] -= eta * w[i, 0]
                T[i, 1] -= eta * w[i, 1]
                T[i, 2] -= eta * w[i, 2]
                e_damp += eta * (w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2) * dt
            if rolls:
                ed, ef, ee = wall_rolling(
                    whist, T, i, k, -m0, -m1, -m2, w, kn, fn, rad,
                    inertia[i] + mass[i] * (la0 * la0 + la1 * la1 + la2 * la2), prm, record)
                e_damp += ed
                e_fric += ef
                e_el += ee
            if record:
                record_contact(rec_w, nwall, i, k, c0, c1, c2, f0, f1, f2)
            nwall += 1
    energy[E_DAMP] += e_damp
    energy[E_FRIC] += e_fric
    if record:
        energy[E_ELASTIC] += e_el
    counts[C_WALLS] = nwall


@njit
def force_step(x, v, w, M, semi, radius, mass, inertia, gravity, nown, proc, row_start, nb_j,
               nb_s, nb_r, near, whist, wa, F, T, prm, energy, record, rec, rec_w, counts,
               stats, shift):
    """All forces and torques of the owned ellipsoids; the status in ``counts``."""
    pair_forces(x, v, w, M, semi, radius, mass, inertia, gravity, nown, proc, row_start, nb_j,
                nb_s, nb_r, F, T, prm, energy, record, rec, counts, stats, shift)
    wall_forces(x, v, w, M, semi, mass, inertia, nown, near, whist, wa, F, T, prm, energy, record,
                rec_w, counts)
    check_finite(F, T, nown, counts)


@njit
def pack_orientations(idx, q, out):
    """The orientations of the particles ``idx`` into columns 9-12 of the per-step ghost rows
    (after ``spheres.pack_state``'s x, v, w)."""
    for r in range(idx.shape[0]):
        for a in range(4):
            out[r, 9 + a] = q[idx[r], a]


@njit
def unpack_ghosts(rows, x, v, w, q, L, ib, semi, M, first):
    """Received ghost rows (x, v, w, q) from local index ``first`` on, and the ghosts' shape
    matrices from their orientations."""
    unpack_state(rows, x, v, w, first)
    for r in range(rows.shape[0]):
        for a in range(4):
            q[first + r, a] = rows[r, 9 + a]
    derive(first, first + rows.shape[0], q, L, ib, semi, w, M, False)
