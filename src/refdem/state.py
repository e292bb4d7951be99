"""The particles of one rank: owned particles first (rows ``0 .. nown-1``), then the ghosts
(copies of other ranks' particles near this rank's block), and each owned particle's contact
history (tangential springs kept in slots between pair-list rebuilds).

One named row layout per purpose (:data:`OWNED`, :data:`GHOST`, :data:`CHECKPOINT`) packs
particles into float64 rows for migration, ghost exchange and checkpoints, so the column numbers
are written once.
"""

from __future__ import annotations

import numpy as np

from stressgrid import quaternion_to_matrix

from .kernels import cell as KC
from .kernels import ellipsoids as KE
from .kernels import spheres as K

__all__ = ["Layout", "OWNED", "GHOST", "CHECKPOINT", "ParticleState", "Walls", "PeriodicCell"]


class Layout:
    """Named column ranges of one float64 row per particle; the ellipsoid fields follow the
    common ones."""

    def __init__(self, common, ellipsoid=()):
        self.common = tuple(common)
        self.extra = tuple(ellipsoid)
        self.slices = {}
        start = 0
        for name, width in self.common + self.extra:
            self.slices[name] = slice(start, start + width)
            start += width

    def __getitem__(self, name) -> slice:
        return self.slices[name]

    def names(self, ellipsoid):
        return [n for n, _ in self.common + (self.extra if ellipsoid else ())]

    def pack(self, ellipsoid, **arrays) -> np.ndarray:
        """Rows from per-particle arrays (ids are stored as floats: exact below 2^53)."""
        cols = []
        for name in self.names(ellipsoid):
            a = np.asarray(arrays[name])
            n = len(a)
            cols.append(a.astype(float)[:, None] if a.ndim == 1 else
                        a.reshape(n, int(np.prod(a.shape[1:]))))
        return np.concatenate(cols, axis=1)


#: the numbers of a contact's spring: tangential displacement (3), then rolling torque (3)
SPRING = 6
_BASE = (("gid", 1), ("radius", 1), ("mass", 1), ("inertia", 1), ("x", 3), ("v", 3), ("w", 3))
#: an owned particle as it migrates to another rank
OWNED = Layout(_BASE + (("whist", 36),), (("semi", 3), ("q", 4), ("L", 3)))
#: a ghost as its owner sends it (with its image code in a periodic run; zeros otherwise)
GHOST = Layout(_BASE + (("code", 3),), (("semi", 3), ("q", 4)))
#: an owned particle in a checkpoint (this step's force and torque too)
CHECKPOINT = Layout(_BASE + (("whist", 36), ("F", 3), ("T", 3)),
                    (("semi", 3), ("q", 4), ("L", 3)))


class ParticleState:
    """Arrays of this rank's particles (owned, then ghosts) and their contact history.

    Per particle: ``gid`` (global id), ``radius`` (bounding radius for ellipsoids), ``mass``,
    ``inertia`` (scalar; ellipsoids: the mean of the principal moments), ``x``, ``v``, ``w``,
    ``F``, ``T`` (this step's force and torque), ``code`` (a periodic image's code, zero for
    the others) and ``shift`` (periodic runs: each local particle's image shift, position then
    velocity, :mod:`refdem.kernels.cell`; no rows otherwise); owned only: ``whist`` (the six
    walls' springs: tangential, then rolling), ``hist_n``/``hist_gid``/``hist_s`` (contact springs by partner id,
    tangential then rolling, :data:`SPRING` numbers each, ``nslot`` slots each).
    Ellipsoids add ``semi`` (semi-axes), ``q`` (orientation), ``L`` (angular momentum), ``ib``
    (principal moments) and ``M`` (the rotation's derived columns the kernels use).
    """

    def __init__(self, ellipsoid: bool, density: float, nslot: int = 16):
        self.ellipsoid = bool(ellipsoid)
        self.density = float(density)
        self.nslot = nslot
        self.nown = 0

    @property
    def nlocal(self) -> int:
        return len(self.gid)

    def sphere_mass(self, r):
        return self.density * 4.0 / 3.0 * np.pi * r ** 3

    def set_owned(self, gid, radius, x, v, w, whist=None, mass=None, inertia=None, semi=None,
                  q=None, L=None):
        """Make these the owned particles (no ghosts yet); history slots emptied. Ellipsoids
        also take their semi-axes, orientations and (if known) angular momenta; without ``L``
        it is computed from ``w``."""
        n = len(gid)
        self.nown = n
        self.gid = np.ascontiguousarray(gid, np.int64)
        self.radius = np.ascontiguousarray(radius, float)
        if self.ellipsoid:
            self.semi = np.ascontiguousarray(semi, float)
            self.q = np.ascontiguousarray(q, float)
            vol = self.semi.prod(axis=1)
            self.mass = self.density * 4.0 / 3.0 * np.pi * vol if mass is None else \
                np.ascontiguousarray(mass)
            s2 = self.semi ** 2
            self.ib = self.mass[:, None] / 5.0 * np.stack(
                [s2[:, 1] + s2[:, 2], s2[:, 0] + s2[:, 2], s2[:, 0] + s2[:, 1]], axis=1)
            self.inertia = self.ib.mean(axis=1)
            self.M = np.zeros((n, 6))
            if L is None:
                rot = quaternion_to_matrix(self.q) if n else np.zeros((0, 3, 3))
                body_w = np.einsum("nji,nj->ni", rot, np.asarray(w, float))
                L = np.einsum("nij,nj->ni", rot, self.ib * body_w)
            self.L = np.ascontiguousarray(L, float)
        else:
            self.mass = self.sphere_mass(self.radius) if mass is None else \
                np.ascontiguousarray(mass)
            self.inertia = (0.4 * self.mass * self.radius ** 2 if inertia is None
                            else np.ascontiguousarray(inertia))
        self.x = np.ascontiguousarray(x, float)
        self.v = np.ascontiguousarray(v, float)
        self.w = np.ascontiguousarray(w, float)
        self.code = np.zeros((n, 3))
        self.shift = np.zeros((0, 6))
        self.F = np.zeros((n, 3))
        self.T = np.zeros((n, 3))
        self.whist = np.zeros((n, 6, SPRING)) if whist is None else np.ascontiguousarray(whist)
        self.hist_n = np.zeros(n, np.int64)
        self.hist_gid = np.zeros((n, self.nslot), np.int64)
        self.hist_s = np.zeros((n, self.nslot, SPRING))
        if self.ellipsoid and n:
            KE.derive(0, n, self.q, self.L, self.ib, self.semi, self.w, self.M, True)

    def set_owned_rows(self, rows):
        """The owned particles from :data:`OWNED` rows (a migration's arrivals)."""
        o = OWNED
        ell = {"semi": rows[:, o["semi"]], "q": rows[:, o["q"]],
               "L": rows[:, o["L"]]} if self.ellipsoid else {}
        self.set_owned(rows[:, 0].astype(np.int64), rows[:, 1], rows[:, o["x"]],
                       rows[:, o["v"]], rows[:, o["w"]], rows[:, o["whist"]].reshape(-1, 6, SPRING),
                       rows[:, 2], rows[:, 3], **ell)

    # ------------------------------------------------------------------ history slots
    def load_slots(self, rows):
        """History rows (owner gid, partner gid, the spring's SPRING numbers) into the owned
        particles' slots."""
        rows = np.asarray(rows, float)
        where = {int(g): i for i, g in enumerate(self.gid[:self.nown])}
        own = np.array([where.get(int(g), -1) for g in rows[:, 0]], np.int64) if len(rows) \
            else np.zeros(0, np.int64)
        keep = own >= 0
        own, rows = own[keep], rows[keep]
        need = int(np.bincount(own, minlength=self.nown).max()) if len(own) else 0
        if need > self.nslot:
            self.grow_slots(need)
        for i, r in zip(own, rows):
            h = self.hist_n[i]
            self.hist_gid[i, h] = int(r[1])
            self.hist_s[i, h] = r[2:2 + SPRING]
            self.hist_n[i] = h + 1

    def set_slots(self, slots, counts):
        """Slots from a migration: ``slots`` rows (partner gid, spring) in particle order,
        ``counts`` per owned particle."""
        sc = counts
        if len(sc) and sc.max() > self.nslot:
            self.grow_slots(int(sc.max()))
        own = np.repeat(np.arange(len(sc)), sc)
        pos = np.arange(len(own)) - np.repeat(np.cumsum(sc) - sc, sc)
        self.hist_gid[own, pos] = slots[:, 0].astype(np.int64)
        self.hist_s[own, pos] = slots[:, 1:1 + SPRING]
        self.hist_n[:] = sc

    def grow_slots(self, need=None):
        nslot = max(2 * self.nslot, need or 0)
        n = len(self.hist_n)
        g = np.zeros((n, nslot), np.int64)
        s = np.zeros((n, nslot, SPRING))
        g[:, :self.nslot] = self.hist_gid
        s[:, :self.nslot] = self.hist_s
        self.hist_gid, self.hist_s, self.nslot = g, s, nslot

    def slot_rows(self):
        """The owned particles' history rows (partner gid, spring), in particle order."""
        n = self.nown
        k = np.arange(self.nslot)[None, :] < self.hist_n[:n, None]
        return np.concatenate([self.hist_gid[:n][k][:, None].astype(float),
                               self.hist_s[:n][k]], axis=1)

    # ------------------------------------------------------------------ rows
    def owned_rows(self, layout=OWNED):
        """One float64 row per owned particle, in ``layout``'s columns."""
        n = self.nown
        arrays = {name: getattr(self, name)[:n] for name in layout.names(self.ellipsoid)}
        return layout.pack(self.ellipsoid, **arrays)

    def ghost_rows(self, idx, code=None):
        """Rows of the particles ``idx`` as ghosts for another rank (:data:`GHOST`); with
        ``code`` (one image code per row), as those periodic images."""
        names = [n for n in GHOST.names(self.ellipsoid) if n != "code"]
        arrays = {name: getattr(self, name)[idx] for name in names}
        arrays["code"] = np.zeros((len(idx), 3)) if code is None else code
        return GHOST.pack(self.ellipsoid, **arrays)

    def trim_to_owned(self):
        n = self.nown
        names = ("gid", "radius", "mass", "inertia", "x", "v", "w", "code")
        if self.ellipsoid:
            names += ("semi", "q", "M")
        for name in names:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:n]))
        if len(self.shift):
            self.shift = np.ascontiguousarray(self.shift[:n])

    def append_ghosts(self, g):
        """The ghosts (:data:`GHOST` rows) after the owned particles."""
        self.trim_to_owned()
        c = GHOST
        self.gid = np.concatenate([self.gid, g[:, 0].astype(np.int64)])
        self.radius = np.concatenate([self.radius, g[:, 1]])
        self.mass = np.concatenate([self.mass, g[:, 2]])
        self.inertia = np.concatenate([self.inertia, g[:, 3]])
        self.x = np.ascontiguousarray(np.concatenate([self.x, g[:, c["x"]]]))
        self.v = np.ascontiguousarray(np.concatenate([self.v, g[:, c["v"]]]))
        self.w = np.ascontiguousarray(np.concatenate([self.w, g[:, c["w"]]]))
        self.code = np.ascontiguousarray(np.concatenate([np.zeros((self.nown, 3)),
                                                         g[:, c["code"]]]))
        if self.ellipsoid:
            self.semi = np.ascontiguousarray(np.concatenate([self.semi, g[:, c["semi"]]]))
            self.q = np.ascontiguousarray(np.concatenate([self.q, g[:, c["q"]]]))
            self.M = np.zeros((len(self.gid), 6))
            KE.derive(0, len(self.gid), self.q, self.L, self.ib, self.semi, self.w, self.M,
                      False)

    def keep_owned(self, keep, extra=()):
        """Keep the owned particles where ``keep`` (and drop every ghost); ``extra`` names more
        per-particle arrays of the caller's to cut alike."""
        n = self.nown
        for name in ("gid", "radius", "mass", "inertia", "x", "v", "w", "F", "T", "code"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:n][keep]))
        if len(self.shift):
            self.shift = np.ascontiguousarray(self.shift[:n][keep])
        more = ("semi", "q", "L", "ib", "M") if self.ellipsoid else ()
        for name in ("whist", "hist_n", "hist_gid", "hist_s") + more:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:n][keep]))
        self.nown = int(keep.sum())

    def resize_forces(self):
        """Force and torque arrays for every local particle (ghosts accumulate too, then are
        ignored), keeping the owned particles' values."""
        nloc = self.nlocal
        if len(self.F) != nloc:
            F, T = np.zeros((nloc, 3)), np.zeros((nloc, 3))
            n = min(self.nown, len(self.F))
            F[:n], T[:n] = self.F[:n], self.T[:n]
            self.F, self.T = F, T


WALL_AXES = {"x-": (0, 1.0), "x+": (0, -1.0), "y-": (1, 1.0), "y+": (1, -1.0), "z-": (2, 1.0),
             "z+": (2, -1.0)}


class Walls:
    """The container's six planes (``p`` a point, ``n`` the inward normal, ``on`` which are
    walls), its box ``lo``/``hi`` as the case gives it and the walls' names, in
    :data:`WALL_AXES` order; ``arrays``, the :data:`kernels.spheres.WallArrays` the kernels
    read and move (``p`` is its array: a moving wall's point moves), set up from the case's
    wall motions (:class:`refdem.config.WallMotion`)."""

    def __init__(self, lo, hi, names, present, motions=(), cylinder=None):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.p = np.zeros((6, 3))
        self.n = np.zeros((6, 3))
        self.on = np.zeros(6, np.bool_)
        self.names = list(names)
        for k, name in enumerate(self.names):
            axis, sign = WALL_AXES[name]
            self.p[k] = self.lo if sign > 0 else self.hi
            self.n[k, axis] = sign
            self.on[k] = name in present
        width = max([len(m.table) for m in motions] + [8])
        self.arrays = K.WallArrays(self.p, self.n, self.on, np.zeros(6), np.zeros(6, np.int64),
                                   np.zeros((6, width)), np.zeros((6, width)),
                                   np.ones(6, np.int64), np.zeros(6), np.zeros(6), np.zeros(6),
                                   np.zeros(6), np.zeros((6, 6)), np.zeros(6, np.int64),
                                   np.zeros(6))
        if cylinder is not None:     # a vertical cylinder of this radius takes the x- slot
            wa = self.arrays
            wa.kind[0], wa.rad[0] = K.CYLINDER, float(cylinder)
            self.p[0] = 0.5 * (self.lo + self.hi)
            self.n[0] = 0.0
            self.on[0] = True
            self.names[0] = "cylinder"
        self.moving = False
        for m in motions:
            self.set_motion(m)

    def set_motion(self, motion, t=0.0):
        """Make a wall move as a :class:`refdem.config.WallMotion` says (or hold it still, with
        ``mode="fixed"``), from the next step on, at time ``t``: e.g. a servo after a stage of
        prescribed velocity. A velocity table gives the speed of that step; a servo keeps the
        wall's speed for it, and sets it from the step's stress after."""
        wa = self.arrays
        if motion.name not in self.names or not self.on[self.names.index(motion.name)]:
            raise ValueError(f"walls: {motion.name!r} is not a wall of this container "
                             f"(walls {[n for n, on in zip(self.names, self.on) if on]})")
        k = self.names.index(motion.name)
        wa.speed[k] = _load_motion(wa, k, motion, "velocity", motion.max_speed, t,
                                   f"walls: {motion.name!r}", wa.speed[k])
        self.moving = bool((wa.mode != K.FIXED).any())

    def box(self):
        """The box (lo, hi) the walls enclose now (m)."""
        lo = np.array([self.p[2 * a, a] for a in range(3)])
        hi = np.array([self.p[2 * a + 1, a] for a in range(3)])
        return lo, hi

    def area(self, k):
        """The area (m^2) of wall ``k``'s face of the box now."""
        return float(K.wall_area(self.p, k, self.arrays.kind, self.arrays.rad))

    def first_overlap(self, x, radius, ellipsoids=None, tolerance=0.0):
        """``(row, wall name)`` of the first particle that overlaps a wall by more than
        ``tolerance`` times its radius, or None. Spheres reach ``radius`` from their centre;
        ellipsoids (``(semi, q)``) their support distance along the wall's normal."""
        rot = quaternion_to_matrix(ellipsoids[1]) if ellipsoids is not None else None
        for k in range(6):
            if not self.on[k]:
                continue
            if self.arrays.kind[k] == K.CYLINDER:
                gap = self.arrays.rad[k] - np.hypot(x[:, 0] - self.p[k, 0], x[:, 1] - self.p[k, 1])
                reach = radius if rot is None else np.sqrt(   # the support along the radius
                    np.sum((ellipsoids[0] * np.einsum("nji,nj->ni", rot, _radial(x, self.p[k])))
                           ** 2, axis=1))
                if np.any(gap < reach - tolerance * radius):
                    return int(np.argmin(gap - reach)), self.names[k]
                continue
            gap = (x - self.p[k]) @ self.n[k]
            reach = radius
            if rot is not None:
                body = np.einsum("nji,j->ni", rot, self.n[k])
                reach = np.sqrt(np.sum((ellipsoids[0] * body) ** 2, axis=1))
            if np.any(gap < reach - tolerance * radius):
                return int(np.argmin(gap - reach)), self.names[k]
        return None


def _load_motion(arrays, k, motion, prescribed, limit, t, what, now):
    """Entry ``k`` of a wall's or the cell's motion arrays (``mode``, the table ``tt tv tn``,
    ``gain``, ``vmax``) from a motion of mode "fixed", ``prescribed`` (its table gives the
    speed or rate) or "stress" (a servo, within ``limit``). Returns the speed or rate at time
    ``t`` of a prescribed motion, 0 when fixed, and ``now`` (the current one) for a servo."""
    if motion.mode == "fixed":
        arrays.mode[k] = K.FIXED
        return 0.0
    table = np.asarray(motion.table, float).reshape(-1, 2)
    if len(table) > arrays.tt.shape[1]:
        raise ValueError(f"{what}: a table of at most {arrays.tt.shape[1]} points, got "
                         f"{len(table)}")
    arrays.mode[k] = K.MOVING if motion.mode == prescribed else K.SERVO
    arrays.tn[k] = len(table)
    arrays.tt[k, :len(table)], arrays.tv[k, :len(table)] = table.T
    arrays.gain[k], arrays.vmax[k] = motion.gain, limit
    if motion.mode == prescribed:
        return K.table_value(t, arrays.tt[k], arrays.tv[k], arrays.tn[k])
    return now


def _radial(x, centre):
    """Unit horizontal vectors from a vertical axis through ``centre`` to the points x."""
    d = np.zeros_like(x)
    d[:, :2] = x[:, :2] - centre[:2]
    norm = np.linalg.norm(d, axis=1)
    d[norm > 0] /= norm[norm > 0, None]
    d[norm == 0, 0] = 1.0
    return d


class PeriodicCell:
    """The periodic cell of a run (:mod:`refdem.kernels.cell`): ``arrays``, the kernels'
    :data:`~refdem.kernels.cell.Cell`; ``periodic`` (any axis periodic), ``moving`` (any axis
    deforming) and ``servo`` (any axis stress-controlled). A run without periodic axes has one
    too, with every axis off."""

    def __init__(self, lo, hi, on, motions=()):
        width = max([len(m.table) for m in motions] + [8])
        self.arrays = KC.new_cell(lo, hi, on, width)
        self.on = np.asarray(on, np.bool_)
        self.periodic = bool(self.on.any())
        self.moving = self.servo = False

    def set_motion(self, motion, t=0.0, state=None):
        """Deform an axis as a :class:`refdem.config.CellMotion` says (or hold it, with
        ``mode="fixed"``) from the next step on, at time ``t``; a prescribed rate starts now,
        and the owned particles of ``state`` take the mean field's change of velocity."""
        c = self.arrays
        a = "xyz".index(motion.axis)
        if not self.on[a]:
            raise ValueError(f"cell: the cell is not periodic along {motion.axis}")
        old = c.rate[a]
        c.rate[a] = _load_motion(c, a, motion, "rate", motion.max_rate, t,
                                 f"cell: {motion.axis}", old)
        if state is not None and c.rate[a] != old:
            n = state.nown
            state.v[:n, a] += (c.rate[a] - old) * (state.x[:n, a] - (c.lo[a] + 0.5 * c.length[a]))
        self.moving = bool((c.mode != K.FIXED).any())
        self.servo = bool((c.mode == K.SERVO).any())

    def restore(self, rows, wall_p):
        """The lo and lengths of a checkpoint's cell (rows lo, length, rate, integral), and the
        box planes of its periodic axes (``wall_p``); its rates come after the motions."""
        c = self.arrays
        c.lo[:], c.length[:] = rows[0], rows[1]
        for a in np.flatnonzero(self.on):
            wall_p[2 * a, a], wall_p[2 * a + 1, a] = c.lo[a], c.lo[a] + c.length[a]

    def box(self):
        """The cell (lo, hi) now (m); its non-periodic axes as the case gave them."""
        c = self.arrays
        return c.lo.copy(), c.lo + c.length

    def wrap_into(self, x):
        """Positions mapped into the cell on its periodic axes (a bed read from a file)."""
        c = self.arrays
        x = np.array(x, float)
        for a in np.flatnonzero(self.on):
            out = (x[:, a] < c.lo[a]) | (x[:, a] >= c.lo[a] + c.length[a])
            x[out, a] = c.lo[a] + np.mod(x[out, a] - c.lo[a], c.length[a])
        return x
