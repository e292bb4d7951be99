"""The pair list of one rank: candidate pairs within the skin (a cell list), each owned
particle's row of partners with its springs, the walls each particle may touch, and the
buffers the last step's contacts are recorded in; grown when full."""

from __future__ import annotations

import numpy as np

from .kernels import spheres as K

__all__ = ["PairList", "TooManyCells"]

MAX_CELLS = 50_000_000


class TooManyCells(Exception):
    """The particles spread over more cells than the machine can list."""

    def __init__(self, ncell, cell):
        super().__init__(f"the particles spread over {ncell:,} cells of {cell:.3g} m; the "
                         f"domain is too large for them")


class PairList:
    """Pairs of local particles closer than their radii plus ``skin`` (found with cells of
    ``cell``), in rows per owned particle (``row_start``, partner ``nb_j``, springs ``nb_s``
    (tangential) and ``nb_r`` (rolling)),
    with ``proc`` (local rows in global-id order), ``near`` (a bit per wall within reach) and
    ``x_ref`` (the positions at the build, against which the skin is checked).

    The records (``rec`` for pairs, ``rec_w`` for walls, each a ``kernels.spheres.Record``)
    receive the contacts of a step that records them."""

    def __init__(self, cell, skin):
        self.cell = float(cell)
        self.skin = float(skin)
        self.cap = 0
        self.npairs = 0

    def alloc(self, cap, nown):
        self.cap = cap
        self.pa = np.zeros(cap, np.int64)
        self.pb = np.zeros(cap, np.int64)
        self._nb_j = np.zeros(cap, np.int64)
        self._nb_s = np.zeros((cap, 3))
        self._nb_r = np.zeros((cap, 3))
        self.rec = _record(cap)
        if not hasattr(self, "rec_w"):
            self.rec_w = _record(6 * nown + 64)

    def springs_to_slots(self, st):
        """The list's springs into the owned particles' slots (growing them when full)."""
        if self.cap == 0:
            return
        while not K.list_to_slots(st.nown, st.gid, self.row_start, self.nb_j, self.nb_s,
                                  self.nb_r, st.hist_n, st.hist_gid, st.hist_s):
            st.grow_slots()

    def build(self, st, walls):
        """A new list of ``st``'s local particles; the owned particles' springs are read from
        their slots. Returns False when a particle lies outside the cell grid (which cannot
        happen: the grid spans every particle); raises TooManyCells."""
        nloc = st.nlocal
        nown = st.nown
        cell = self.cell
        # where each particle is: a periodic image at its particle's place plus its shift
        x = st.x + st.shift[:, :3] if len(st.shift) else st.x
        if nloc:
            lo = x.min(axis=0) - 0.5 * cell
            span = x.max(axis=0) + 0.5 * cell - lo
        else:
            lo, span = np.zeros(3), np.full(3, cell)
        dims = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
        inv_cell = 1.0 / np.full(3, cell)
        ncell = int(np.prod(dims))
        if ncell > MAX_CELLS:
            raise TooManyCells(ncell, cell)
        start = np.zeros(ncell + 1, np.int64)
        order = np.zeros(nloc, np.int64)
        cell_of = np.zeros(nloc, np.int64)
        skin = self.skin
        if self.cap == 0:
            self.alloc(8 * nloc + 64, nown)
        while True:
            m = K.build_pairs(x, st.radius, st.gid, nown, nloc, skin, lo, inv_cell, dims,
                              start, order, cell_of, self.pa, self.pb)
            if m >= -1:
                break
            self.alloc(-2 - m + (-2 - m) // 4 + 64, nown)
        if m == -1:
            return False
        self.npairs = m
        self.row_start = np.zeros(nloc + 1, np.int64)
        self.nb_j = self._nb_j[:m]
        self.nb_s = self._nb_s[:m]
        self.nb_r = self._nb_r[:m]
        K.pair_rows(self.pa, self.pb, m, nloc, self.row_start, self.nb_j, st.gid)
        self.proc = np.argsort(st.gid, kind="stable")
        K.slots_to_list(nown, st.gid, self.row_start, self.nb_j, self.nb_s, self.nb_r,
                        st.hist_n, st.hist_gid, st.hist_s)
        st.resize_forces()
        self.near = np.zeros(nown, np.int64)
        K.wall_masks(st.x, st.radius, nown, skin, walls.arrays, self.near)
        walls.arrays.travel[:] = 0.0
        self.x_ref = st.x[:nown].copy()
        if len(self.rec_w.a) < 6 * nown:
            self.rec_w = _record(6 * nown + 64)
        return True

    def forget(self, nloc):
        """Forget the pairs (their indices refer to removed particles)."""
        self.row_start = np.zeros(nloc + 1, np.int64)
        self.nb_j = self._nb_j[:0]
        self.nb_s = self._nb_s[:0]
        self.nb_r = self._nb_r[:0]


def _record(cap):
    """An empty contact record of ``cap`` rows."""
    return K.Record(np.zeros(cap, np.int64), np.zeros(cap, np.int64), np.zeros((cap, 3)),
                    np.zeros((cap, 3)))
