"""Mergeable per-cell partial sums: the one pass that every stress result is built from.

Every formula of SPEC §3 is a linear combination of sums over the particles of a cell and their
contact sides (see :mod:`stressgrid.formulas`). Those sums add: compute them over chunks of a
file, over the particles each MPI rank owns, or over frames, add the :class:`PartialSums`, and the
result is the same as one pass over everything. The buffer is one contiguous float64 array, so an
MPI code reduces it with a single ``comm.Allreduce(MPI.IN_PLACE, sums.buffer, op=MPI.SUM)``.

Examples
--------
>>> import numpy as np, stressgrid as sg
>>> snap = sg.examples.random_assembly(50, seed=1)
>>> grid = sg.Grid(*snap.extent(), (2, 2, 2))
>>> half = np.arange(snap.n_particles) % 2 == 0
>>> a = sg.partial_sums(snap, grid, owned=half)
>>> b = sg.partial_sums(snap, grid, owned=~half)
>>> whole = sg.partial_sums(snap, grid)
>>> bool(np.allclose((a + b).buffer, whole.buffer))
True
"""

from __future__ import annotations

import numpy as np

from . import _kernels as K
from .errors import ArgumentTypeError, InputError
from .formulas import NEEDS, code, resolve_formulas
from .geometry import Box, Grid, Region, _vec3, show, wrap_into
from .kinematics import kinematics as _kinematics
from .stream import FrameStream

__all__ = ["PartialSums", "partial_sums", "cell_membership"]


def _positions(snap, target) -> np.ndarray:
    """Centroids, mapped on periodic axes into the periodic frame starting at the target's lo
    (for a general Region: at the domain's lo)."""
    if not snap.period.any():
        return snap.x
    lo = snap.meta["domain"][0] if isinstance(target, Region) else target.lo
    return wrap_into(snap.x, lo, snap.period)


def sides(*args):
    """Contact sides into the per-cell buffer, on every thread when there are several (the
    sums are bitwise the same: see :func:`stressgrid._kernels.accumulate_sides_parallel`)."""
    import numba

    nthreads = numba.get_num_threads()
    if nthreads > 1 and args[-1].shape[0] > 1:
        K.accumulate_sides_parallel(*args, nthreads)
    else:
        K.accumulate_sides(*args)


def _stream_contacts(stream, pcell, owned, x, ps, contact_terms, need_forces):
    """The contact terms of a FrameStream, chunk after chunk into one buffer, then its walls:
    the order of the additions in each cell is that of one pass over the whole frame, so the
    sums are bitwise the same. With ``need_forces`` the per-particle force and torque sums are
    gathered on the way (the same way) for derived kinematics; returns the snapshot whose
    particle terms are to be summed (the base, with those sums when gathered)."""
    base = stream.base
    n = base.n_particles
    empty_i, empty_v = np.zeros(0, np.int64), np.zeros((0, 3))
    F = tau = count = None
    if need_forces:
        F, tau, count = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, np.int64)
    for chunk in stream.chunks():
        if contact_terms:
            use_normal = chunk.normal is not None
            normal = chunk.normal if use_normal else empty_v
            sides(pcell, owned, x, chunk.ci, chunk.cj, chunk.cpoint, chunk.cforce, normal,
                  use_normal, empty_i, empty_v, empty_v, ps.origin, base.period, ps.buffer)
        if need_forces:
            K.force_torque_into(F, tau, count, chunk.ci, chunk.cj, chunk.cpoint, chunk.cforce,
                                empty_i, empty_v, empty_v, base.x, base.period)
        del chunk
    if contact_terms:
        sides(pcell, owned, x, empty_i, empty_i, empty_v, empty_v, empty_v, False, base.wi,
              base.wpoint, base.wforce, ps.origin, base.period, ps.buffer)
    if not need_forces:
        return base
    K.force_torque_into(F, tau, count, empty_i, empty_i, empty_v, empty_v, base.wi,
                        base.wpoint, base.wforce, base.x, base.period)
    whole = base.with_contacts(None, keep_walls=True)
    whole._cache["contact_sums"] = (F, tau, count)       # what the whole frame's would be
    return whole


def cell_membership(snap, target) -> np.ndarray:
    """Cell number of each particle (-1 when in no cell) for a Grid, Box or Region."""
    if not isinstance(target, (Grid, Box, Region)):
        raise InputError(f"region: got {type(target).__name__}, expected a stressgrid Box, "
                         f"Region or Grid")
    x = _positions(snap, target)
    if isinstance(target, Grid):
        return target.cell_of(x)
    return np.where(target.contains(x), 0, -1).astype(np.int64)


class PartialSums:
    """Per-cell sums over some particles and contacts; add two to merge them.

    Attributes
    ----------
    target : Grid, Box or Region
        What the cells are (a Box or Region is one cell).
    origin, gravity : (3,) arrays
    buffer : (ncell, WIDTH) float64
        Contiguous storage: ``tensors`` and ``scalars`` are views of it.
    terms : frozenset
        Which particle terms were summed: ``"acc"``, ``"rot"``, ``"kin"``.
    """

    def __init__(self, target, origin, gravity, terms=(), buffer=None):
        self.target = target
        self.origin = _vec3(origin, "origin")
        self.gravity = _vec3(gravity, "gravity")
        self.terms = frozenset(terms)
        n = target.n_cells if isinstance(target, Grid) else 1
        if buffer is None:
            buffer = np.zeros((n, K.WIDTH))
        buffer = np.ascontiguousarray(buffer, dtype=np.float64)
        if buffer.shape != (n, K.WIDTH):
            raise InputError(f"partial sums: buffer has shape {buffer.shape}, expected "
                             f"({n}, {K.WIDTH})")
        self.buffer = buffer

    @property
    def n_cells(self) -> int:
        return self.buffer.shape[0]

    @property
    def shape(self) -> tuple:
        return self.target.shape if isinstance(self.target, Grid) else (1, 1, 1)

    @property
    def tensors(self) -> np.ndarray:
        """``(ncell, NT, 3, 3)`` view of the tensor sums."""
        return self.buffer[:, : 9 * K.NT].reshape(self.n_cells, K.NT, 3, 3)

    @property
    def scalars(self) -> np.ndarray:
        """``(ncell, NS)`` view of the scalar sums (counts, volume, mass, momentum, ...)."""
        return self.buffer[:, 9 * K.NT:]

    @property
    def cell_volume(self) -> np.ndarray:
        """Volume of each cell, ``(ncell,)``."""
        t = self.target
        v = t.cell_volume if isinstance(t, Grid) else t.volume
        return np.full(self.n_cells, float(v))

    def _compatible(self, other):
        if not isinstance(other, PartialSums):
            return False
        same_target = (self.target is other.target) or (
            type(self.target) is type(other.target) and not isinstance(self.target, Region)
            and np.array_equal(self.target.lo, other.target.lo)
            and np.array_equal(self.target.hi, other.target.hi)
            and self.shape == other.shape)
        return (same_target and np.array_equal(self.origin, other.origin)
                and np.array_equal(self.gravity, other.gravity) and self.terms == other.terms)

    def __add__(self, other):
        if not self._compatible(other):
            raise InputError("partial sums: can only add sums over the same grid or region, "
                             "origin, gravity and terms")
        return PartialSums(self.target, self.origin, self.gravity, self.terms,
                           self.buffer + other.buffer)

    def __iadd__(self, other):
        if not self._compatible(other):
            raise InputError("partial sums: can only add sums over the same grid or region, "
                             "origin, gravity and terms")
        self.buffer += other.buffer
        return self

    def copy(self):
        return PartialSums(self.target, self.origin, self.gravity, self.terms, self.buffer.copy())

    def sigma(self, formula: str, volume=None) -> np.ndarray:
        """Stress per cell, ``(ncell, 3, 3)``; ``volume`` overrides the cell volume."""
        (name,) = resolve_formulas(formula)
        missing = set(NEEDS[name]) - self.terms
        if missing:
            raise InputError(f"formula '{name}' needs the particle terms {sorted(missing)}, "
                             f"which these partial sums were made without")
        vol = self.cell_volume if volume is None else np.broadcast_to(
            np.asarray(volume, dtype=np.float64), (self.n_cells,))
        return K.combine(self.buffer, code(name), np.ascontiguousarray(vol))

    def kinetic(self, volume=None) -> np.ndarray:
        """Kinetic (streaming) stress per cell ``-(1/V) sum m v' ⊗ v'`` (SPEC §3)."""
        if "kin" not in self.terms:
            raise InputError("the kinetic term needs partial sums made with kinetic=True")
        vol = self.cell_volume if volume is None else np.broadcast_to(
            np.asarray(volume, dtype=np.float64), (self.n_cells,))
        s = self.scalars
        mass = s[:, K.C_MASS]
        mom = s[:, K.C_PX:K.C_PZ + 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_term = np.where(mass[:, None, None] > 0,
                                 mom[:, :, None] * mom[:, None, :] / mass[:, None, None], 0.0)
        return -(self.tensors[:, K.KIN] - mean_term) / vol[:, None, None]


def partial_sums(snap, target, origin=(0.0, 0.0, 0.0), formulas="all", kinematics="auto",
                 owned=None, particle_terms=True, contact_terms=True,
                 kinetic=False) -> PartialSums:
    """Sum one snapshot's contributions into the cells of ``target`` (a Grid, Box or Region).

    Parameters
    ----------
    snap : Snapshot
    target : Grid, Box or Region
    origin : 3 floats
        The origin o of Drescher's and De Saxcé's formulas.
    formulas : "all" or names
        Decides which particle terms are summed (Bagi, Weber and Drescher need none).
    kinematics : "auto", "data" or "derived"
    owned : (n,) bool array, optional
        Only these particles (and their contact sides) are summed; the others may still decide
        whether a contact is internal. This is how an MPI rank sums its own particles with
        its ghosts present.
    particle_terms, contact_terms : bool
        Leave out the particle terms or the contact terms (to sum contacts in chunks while adding
        particles once).
    kinetic : bool
        Also sum momentum and ``m v ⊗ v`` for the kinetic term.
    """
    from .snapshot import Snapshot

    stream = None
    if isinstance(snap, FrameStream):
        stream, snap = snap, snap.base
    if not isinstance(snap, Snapshot):
        raise ArgumentTypeError(f"snap: got {show(snap)}, expected a stressgrid.Snapshot")
    if not isinstance(target, (Grid, Box, Region)):
        raise ArgumentTypeError(f"target: got {show(target)}, expected a Grid, Box or Region")
    if not isinstance(kinematics, str) or kinematics not in ("auto", "data", "derived"):
        raise InputError(f"kinematics: got {show(kinematics)}, expected 'auto', 'data' or "
                         f"'derived'")
    names = resolve_formulas(formulas)
    terms = set()
    for n in names:
        terms.update(NEEDS[n])
    if kinetic:
        terms.add("kin")
    ps = PartialSums(target, origin, snap.gravity, terms)
    pcell = cell_membership(snap, target)
    if owned is None:
        owned = np.ones(snap.n_particles, dtype=np.bool_)
    else:
        owned = np.asarray(owned, dtype=np.bool_)
        if owned.shape != (snap.n_particles,):
            raise InputError(f"owned: got shape {owned.shape}, expected ({snap.n_particles},)")
    x = _positions(snap, target)
    if stream is not None:
        need = particle_terms and bool({"acc", "rot"} & terms)
        snap = _stream_contacts(stream, pcell, owned, x, ps, contact_terms, need)
    elif contact_terms:
        use_normal = snap.normal is not None
        normal = snap.normal if use_normal else np.zeros((0, 3))
        sides(pcell, owned, x, snap.ci, snap.cj, snap.cpoint, snap.cforce, normal, use_normal,
              snap.wi, snap.wpoint, snap.wforce, ps.origin, snap.period, ps.buffer)
    if particle_terms:
        need_acc = "acc" in terms
        need_rot = "rot" in terms
        empty = np.zeros((0, 3))
        a = dw = empty
        if need_acc or need_rot:
            a, dw, _ = _kinematics(snap, kinematics)
        chi = snap.chi if need_rot else np.zeros((0, 3, 3))
        K.accumulate_particles(pcell, owned, x, snap.mass, snap.volume_p, snap.v,
                               "kin" in terms, a if need_acc else empty, need_acc, snap.w,
                               dw if need_rot else empty, chi, need_rot, snap.gravity,
                               ps.origin, ps.buffer)
    return ps
