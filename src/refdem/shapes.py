"""The particle shapes: the kernels each one steps with, and how its rotation is integrated.

A model's methods take the simulation's parts by name (``sim.state``, ``sim.pairs``,
``sim.walls``, ``sim.prm``, ``sim.gravity``, the ``energy``/``counts``/``stats`` accumulators) and
hand the compiled kernels their arrays; the argument lists of the kernels are written here once
per shape, nowhere else.
"""

from __future__ import annotations

import numpy as np

from .kernels import cell as KC
from .kernels import ellipsoids as KE
from .kernels import spheres as K
from .kernels import stepping as KS

__all__ = ["SphereModel", "EllipsoidModel", "model_for"]


class SphereModel:
    """Spheres: scalar moments of inertia, angular velocity integrated directly."""

    ellipsoid = False
    name = "sphere"

    def force_step(self, sim, record):
        st, pl, wl = sim.state, sim.pairs, sim.walls
        K.force_step(st.x, st.v, st.w, st.radius, st.mass, st.inertia, sim.gravity, st.nown,
                     pl.proc, pl.row_start, pl.nb_j, pl.nb_s, pl.nb_r, pl.near, st.whist,
                     wl.arrays, st.F, st.T, sim.prm, sim.energy, record, pl.rec, pl.rec_w,
                     sim.counts, st.shift)

    def kick(self, sim, h):
        st = sim.state
        K.kick(st.v, st.w, st.F, st.T, st.mass, st.inertia, st.nown, h, sim.prm[K.P_LOCAL],
               sim.energy)

    # the columns of a ghost's per-step row: x, v, w
    ghost_width = 9

    def open_step(self, sim, send):
        """The first half of a step of a rank with neighbours (``KS.open_step``), the ghosts'
        rows packed into ``send``; True when a rebuild is called for."""
        st, wl, c = sim.state, sim.walls, sim.cell
        return KS.open_step(st.x, st.v, st.w, st.F, st.T, st.mass, st.inertia, st.nown,
                            sim.pairs.x_ref, sim.prm, sim.energy, wl.arrays, c.arrays, wl.moving,
                            c.periodic, c.moving, sim.dom.send_idx, send)

    def advance_block(self, sim, left):
        st, pl, wl = sim.state, sim.pairs, sim.walls
        c, d = sim.cell, sim.dom
        return KS.advance_block(
            left, st.x, st.v, st.w, st.radius, st.mass, st.inertia, sim.gravity, st.nown,
            pl.proc, pl.row_start, pl.nb_j, pl.nb_s, pl.nb_r, pl.near, st.whist, wl.arrays,
            st.F, st.T,
            pl.x_ref, sim.prm, sim.energy, pl.rec, pl.rec_w, sim.counts, True, sim.step,
            wl.moving, c.arrays, c.periodic, c.moving, c.servo, d.image_src, st.code, st.shift)

    def receive(self, st, rows):
        """The ghosts' rows of this step, received from their owners."""
        K.unpack_state(rows, st.x, st.v, st.w, st.nown)

    def close_open_step(self, sim, rows, send):
        """The rest of this step and the first half of the next, in one call
        (``KS.close_open_step``: walls and cell standing still); the next step's rebuild flag."""
        st, pl, wl = sim.state, sim.pairs, sim.walls
        return KS.close_open_step(
            rows, st.x, st.v, st.w, st.radius, st.mass, st.inertia, sim.gravity, st.nown,
            pl.proc, pl.row_start, pl.nb_j, pl.nb_s, pl.nb_r, pl.near, st.whist, wl.arrays,
            st.F, st.T, pl.x_ref, sim.prm, sim.energy, pl.rec, pl.rec_w, sim.counts, st.shift,
            sim.cell.arrays, sim.dom.send_idx, send)

    def image_orientations(self, st, src, first):
        """This rank's own images' orientations: spheres have none."""

    def angular_acceleration(self, st):
        """dw/dt of the owned particles: T / I."""
        n = st.nown
        return st.T[:n] / st.inertia[:n, None]

    def rotational_energy(self, st):
        n = st.nown
        return 0.5 * float(np.sum(st.inertia[:n, None] * st.w[:n] ** 2))


class EllipsoidModel(SphereModel):
    """Three-axis ellipsoids: principal moments, angular momentum integrated and the angular
    velocity derived from it (Euler's equations)."""

    ellipsoid = True
    name = "ellipsoid"

    def force_step(self, sim, record):
        st, pl, wl = sim.state, sim.pairs, sim.walls
        KE.force_step(st.x, st.v, st.w, st.M, st.semi, st.radius, st.mass, st.inertia,
                      sim.gravity, st.nown, pl.proc, pl.row_start, pl.nb_j, pl.nb_s, pl.nb_r,
                      pl.near, st.whist, wl.arrays, st.F, st.T, sim.prm, sim.energy, record, pl.rec,
                      pl.rec_w, sim.counts, sim.stats, st.shift)

    def kick(self, sim, h):
        st = sim.state
        KE.kick(st.v, st.L, st.w, st.F, st.T, st.mass, st.q, st.ib, st.semi, st.M, st.nown, h,
                sim.prm[K.P_LOCAL], sim.energy)

    # x, v, w and the orientation q
    ghost_width = 13

    def open_step(self, sim, send):
        st, wl, c = sim.state, sim.walls, sim.cell
        return KS.open_step_ellipsoids(st.x, st.v, st.w, st.L, st.q, st.ib, st.M, st.semi, st.F,
                                       st.T, st.mass, st.nown, sim.pairs.x_ref, sim.prm,
                                       sim.energy, wl.arrays, c.arrays, wl.moving, c.periodic,
                                       c.moving, sim.dom.send_idx, send)

    def advance_block(self, sim, left):
        st, pl, wl = sim.state, sim.pairs, sim.walls
        c, d = sim.cell, sim.dom
        return KS.advance_block_ellipsoids(
            left, st.x, st.v, st.w, st.L, st.q, st.ib, st.M, st.semi, st.radius, st.mass,
            st.inertia, sim.gravity, st.nown, pl.proc, pl.row_start, pl.nb_j, pl.nb_s, pl.nb_r,
            pl.near, st.whist, wl.arrays, st.F, st.T, pl.x_ref, sim.prm, sim.energy, pl.rec, pl.rec_w,
            sim.counts, sim.stats, True, sim.step, wl.moving, c.arrays, c.periodic, c.moving,
            c.servo, d.image_src, st.code, st.shift)

    def receive(self, st, rows):
        """The ghosts' rows (with their orientations, from which their shape matrices)."""
        KE.unpack_ghosts(rows, st.x, st.v, st.w, st.q, st.L, st.ib, st.semi, st.M, st.nown)

    def close_open_step(self, sim, rows, send):
        st, pl, wl = sim.state, sim.pairs, sim.walls
        return KS.close_open_step_ellipsoids(
            rows, st.x, st.v, st.w, st.L, st.q, st.ib, st.M, st.semi, st.radius, st.mass,
            st.inertia, sim.gravity, st.nown, pl.proc, pl.row_start, pl.nb_j, pl.nb_s, pl.nb_r,
            pl.near, st.whist, wl.arrays, st.F, st.T, pl.x_ref, sim.prm, sim.energy, pl.rec,
            pl.rec_w, sim.counts, sim.stats, st.shift, sim.cell.arrays, sim.dom.send_idx, send)

    def image_orientations(self, st, src, first):
        """This rank's own images' orientations and shape matrices, from their particles."""
        KC.copy_rows(src, first, st.q, st.M)

    def angular_acceleration(self, st):
        """dw/dt of the owned particles in the global frame: R I⁻¹ Rᵀ (T - w x L)."""
        from stressgrid import quaternion_to_matrix

        n = st.nown
        rot = quaternion_to_matrix(st.q[:n]) if n else np.zeros((0, 3, 3))
        rhs = st.T[:n] - np.cross(st.w[:n], st.L[:n])
        body = np.einsum("nji,nj->ni", rot, rhs) / st.ib[:n]
        return np.einsum("nij,nj->ni", rot, body)

    def rotational_energy(self, st):
        n = st.nown
        return 0.5 * float(np.sum(st.L[:n] * st.w[:n]))


def model_for(ellipsoid: bool):
    return EllipsoidModel() if ellipsoid else SphereModel()
