"""The compiled step loops of a rank without neighbours (one rank), for spheres and ellipsoids:
velocity-Verlet steps between list rebuilds, with the moving walls and, in a periodic run, the
cell (its deformation, the particles wrapped into it, its images, its servo) in the order the
several-rank path of ``refdem.simulation`` runs them step by step; and that path's compiled
calls (:func:`open_step`, :func:`close_open_step`). Both paths begin a step with
:func:`first_half`, so they compute it alike."""

from .._numba import njit
from . import cell as KC
from . import ellipsoids as KE
from . import spheres as K
from .spheres import C_PAIRS, C_STATUS, C_WALLS, OK, P_DT, P_LOCAL, P_SKIN, REBUILD


@njit
def before_drift(cell, wa, dt, skin, cell_moving):
    """A deforming cell's step (before the drift): the square of the displacement that calls
    for a rebuild now (half the skin less the cell's change since the last build), or -1 when
    the cell itself calls for one."""
    if not cell_moving:
        return 0.25 * skin * skin
    travel = KC.deform(cell, wa.p, dt)
    h = 0.5 * (skin - travel)
    return h * h if h > 0.0 else -1.0


@njit
def after_drift(x, v, nown, wa, cell, dt, skin, moving, periodic):
    """The walls' step and the particles wrapped into the cell: True when either calls for a
    rebuild."""
    far = False
    if moving and K.move_walls(wa, dt) > 0.5 * skin:
        far = True
    if periodic and KC.wrap(x, v, nown, cell):
        far = True
    return far


@njit
def first_half(x, v, w, F, T, mass, inertia, nown, x_ref, prm, energy, wa, cell, moving,
               periodic, cell_moving):
    """The first half of a sphere step: the cell's step, the half kick and drift, the walls'
    step and the wrap. Returns True when a rebuild is called for."""
    dt = prm[P_DT]
    skin = prm[P_SKIN]
    half2 = before_drift(cell, wa, dt, skin, cell_moving)
    far = half2 < 0.0
    if K.kick_drift(x, v, w, F, T, mass, inertia, nown, 0.5 * dt, dt, x_ref, half2, prm[P_LOCAL],
                    energy):
        far = True
    if after_drift(x, v, nown, wa, cell, dt, skin, moving, periodic):
        far = True
    return far


@njit
def first_half_ellipsoids(x, v, w, L, q, ib, M, semi, F, T, mass, nown, x_ref, prm, energy, wa,
                          cell, moving, periodic, cell_moving):
    """As :func:`first_half`, for ellipsoids."""
    dt = prm[P_DT]
    skin = prm[P_SKIN]
    half2 = before_drift(cell, wa, dt, skin, cell_moving)
    far = half2 < 0.0
    if KE.kick_drift(x, v, L, w, F, T, mass, q, ib, semi, M, nown, 0.5 * dt, dt, x_ref, half2,
                     prm[P_LOCAL], energy):
        far = True
    if after_drift(x, v, nown, wa, cell, dt, skin, moving, periodic):
        far = True
    return far


@njit
def _images(x, v, w, nown, img_src, code, shift, cell, cell_moving):
    """This rank's images from their particles (all its ghosts: it has no neighbours), and
    their shifts in a deforming cell."""
    KC.local_images(img_src, x, v, w, nown)
    if cell_moving:
        KC.image_shifts(code, shift, nown, cell)


@njit
def _after_forces(rec, rec_w, counts, x, v, shift, radius, mass, nown, prm, wa, cell, t, moving,
                  cell_moving, servo):
    """The walls' speeds and the cell's rates for the next step (at time ``t``), from this
    step's contacts."""
    if moving:
        K.wall_speeds(wa, t, prm[P_DT])
    if cell_moving:
        if servo:
            KC.cell_sums(rec, counts[C_PAIRS], rec_w, counts[C_WALLS], x, shift, radius, mass, nown,
                         prm, cell.sums)
        KC.cell_rates(cell, wa.p, t, x, v, nown)


@njit
def advance_block(nsteps, x, v, w, radius, mass, inertia, gravity, nown, proc, row_start, nb_j,
                  nb_s, nb_r, near, whist, wa, F, T, x_ref, prm, energy, rec, rec_w, counts,
                  record_last, step0, moving, cell, periodic, cell_moving, servo, img_src, code,
                  shift):
    """Sphere steps. Returns the steps completed. Stops early with REBUILD (or a failure) in
    ``counts[2]``: that step has drifted positions and no forces yet."""
    dt = prm[P_DT]
    alpha = prm[P_LOCAL]
    for s in range(nsteps):
        if first_half(x, v, w, F, T, mass, inertia, nown, x_ref, prm, energy, wa, cell, moving,
                      periodic, cell_moving):
            counts[C_STATUS] = REBUILD
            return s
        if periodic:
            _images(x, v, w, nown, img_src, code, shift, cell, cell_moving)
        want = (record_last and s == nsteps - 1) or servo
        K.force_step(x, v, w, radius, mass, inertia, gravity, nown, proc, row_start, nb_j, nb_s,
                     nb_r, near, whist, wa, F, T, prm, energy, want, rec, rec_w, counts, shift)
        if counts[C_STATUS] != OK:
            return s
        _after_forces(rec, rec_w, counts, x, v, shift, radius, mass, nown, prm, wa, cell,
                      (step0 + s + 1) * dt, moving, cell_moving, servo)
        K.kick(v, w, F, T, mass, inertia, nown, 0.5 * dt, alpha, energy)
    return nsteps


@njit
def advance_block_ellipsoids(nsteps, x, v, w, L, q, ib, M, semi, radius, mass, inertia, gravity,
                             nown, proc, row_start, nb_j, nb_s, nb_r, near, whist, wa, F, T,
                             x_ref, prm, energy, rec, rec_w, counts, stats, record_last, step0,
                             moving, cell, periodic, cell_moving, servo, img_src, code, shift):
    """Ellipsoid steps (as :func:`advance_block`)."""
    dt = prm[P_DT]
    alpha = prm[P_LOCAL]
    for s in range(nsteps):
        if first_half_ellipsoids(x, v, w, L, q, ib, M, semi, F, T, mass, nown, x_ref, prm, energy,
                                 wa, cell, moving, periodic, cell_moving):
            counts[C_STATUS] = REBUILD
            return s
        if periodic:
            _images(x, v, w, nown, img_src, code, shift, cell, cell_moving)
            KC.copy_rows(img_src, nown, q, M)
        want = (record_last and s == nsteps - 1) or servo
        KE.force_step(x, v, w, M, semi, radius, mass, inertia, gravity, nown, proc, row_start,
                      nb_j, nb_s, nb_r, near, whist, wa, F, T, prm, energy, want, rec, rec_w, counts,
                      stats, shift)
        if counts[C_STATUS] != OK:
            return s
        _after_forces(rec, rec_w, counts, x, v, shift, radius, mass, nown, prm, wa, cell,
                      (step0 + s + 1) * dt, moving, cell_moving, servo)
        KE.kick(v, L, w, F, T, mass, q, ib, semi, M, nown, 0.5 * dt, alpha, energy)
    return nsteps


@njit
def open_step(x, v, w, F, T, mass, inertia, nown, x_ref, prm, energy, wa, cell, moving, periodic,
              cell_moving, send_idx, send):
    """The first half of a sphere step of a rank with neighbours, in one call: the cell's step,
    the half kick and drift, the walls' step and the wrap (as :func:`advance_block`), then the
    rows its neighbours hold as ghosts packed into ``send``. Returns True when a rebuild is
    called for."""
    far = first_half(x, v, w, F, T, mass, inertia, nown, x_ref, prm, energy, wa, cell, moving,
                     periodic, cell_moving)
    K.pack_state(send_idx, x, v, w, send)
    return far


@njit
def open_step_ellipsoids(x, v, w, L, q, ib, M, semi, F, T, mass, nown, x_ref, prm, energy, wa,
                         cell, moving, periodic, cell_moving, send_idx, send):
    """As :func:`open_step`, for ellipsoids: their orientations go in the same rows."""
    far = first_half_ellipsoids(x, v, w, L, q, ib, M, semi, F, T, mass, nown, x_ref, prm, energy,
                                wa, cell, moving, periodic, cell_moving)
    K.pack_state(send_idx, x, v, w, send)
    KE.pack_orientations(send_idx, q, send)
    return far


@njit
def close_open_step(rows, x, v, w, radius, mass, inertia, gravity, nown, proc, row_start, nb_j,
                    nb_s, nb_r, near, whist, wa, F, T, x_ref, prm, energy, rec, rec_w, counts,
                    shift, cell, send_idx, send):
    """The rest of a sphere step of a rank with neighbours, when its walls and cell stand still
    (the ghosts' rows received, ``rows``: none after a rebuild; the forces; the half kick) and
    the first half of the next step (:func:`open_step`), in one call. Returns the next step's
    rebuild flag; the forces' status is in ``counts``."""
    K.unpack_state(rows, x, v, w, nown)
    K.force_step(x, v, w, radius, mass, inertia, gravity, nown, proc, row_start, nb_j, nb_s,
                 nb_r, near, whist, wa, F, T, prm, energy, False, rec, rec_w, counts, shift)
    K.kick(v, w, F, T, mass, inertia, nown, 0.5 * prm[P_DT], prm[P_LOCAL], energy)
    return open_step(x, v, w, F, T, mass, inertia, nown, x_ref, prm, energy, wa, cell, False,
                     False, False, send_idx, send)


@njit
def close_open_step_ellipsoids(rows, x, v, w, L, q, ib, M, semi, radius, mass, inertia, gravity,
                               nown, proc, row_start, nb_j, nb_s, nb_r, near, whist, wa, F, T,
                               x_ref, prm, energy, rec, rec_w, counts, stats, shift, cell,
                               send_idx, send):
    """As :func:`close_open_step`, for ellipsoids."""
    KE.unpack_ghosts(rows, x, v, w, q, L, ib, semi, M, nown)
    KE.force_step(x, v, w, M, semi, radius, mass, inertia, gravity, nown, proc, row_start, nb_j,
                  nb_s, nb_r, near, whist, wa, F, T, prm, energy, False, rec, rec_w, counts,
                  stats, shift)
    KE.kick(v, L, w, F, T, mass, q, ib, semi, M, nown, 0.5 * prm[P_DT], prm[P_LOCAL], energy)
    return open_step_ellipsoids(x, v, w, L, q, ib, M, semi, F, T, mass, nown, x_ref, prm, energy,
                                wa, cell, False, False, False, send_idx, send)
