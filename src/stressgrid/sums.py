"""Mergeable per-cell partial sums: the one pass that every stress result is built from.

Every formula of docs/formulas.md is a linear combination of sums over the particles of a cell and
their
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
from . import blocks as blocks_module
from .blocks import Block, Tree, concat, n_blocks, reduce_tree, share, snapshot_blocks
from .errors import ArgumentTypeError, InputError
from .formulas import NEEDS, code, resolve_formulas
from .geometry import Box, Grid, Region, _vec3, show, wrap_into
from .kinematics import add_forces, finish_force_sums, force_leaf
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


SORT_MIN_ROWS = 1 << 16     # smaller blocks fit in the caches whatever their order
_FAR = 1024                 # rows apart: a jump to another part of memory
FAR_SPACINGS = 8.0          # mean particle spacings apart: a jump to another part of space
_EMPTY_I = np.zeros(0, np.int64)
_EMPTY_V = np.zeros((0, 3))


def _morton(snap):
    """``(order, rank)`` of the particles along the Morton curve (kept with the snapshot)."""
    return snap.memo("morton", lambda: K.morton_order(snap.x))


def _reorder_wanted(snap, head):
    """Whether a block is reordered, judged on its first ``SORT_MIN_ROWS`` particle rows
    ``head`` (all of them when the block is shorter), so a stream decides as soon as it has
    read them."""
    return (len(head) >= SORT_MIN_ROWS
            and K.scattered(snap.x, head, 4096, _FAR, FAR_SPACINGS) > 0.5)


def _reorder(block, snap):
    """A block whose contacts jump about memory (shuffled rows or ids, as in YADE and
    MercuryDPM interaction lists, LAMMPS after atom sorting, concatenated per-processor files)
    put in the Morton order of its particles, its particle rows renumbered to Morton ranks:
    every contact side's reads and writes then fall near the one before, and the block sums as
    fast as a lattice-ordered one. The order depends only on the block and the particles, so
    every path makes the same."""
    _, rank = _morton(snap)
    use_normal = block.normal is not None
    ci, cj, cp, cf, nn = K.spatial_contacts(rank, block.contact_i, block.contact_j,
                                            block.contact_point,
                                            block.contact_force,
                                            block.normal if use_normal else _EMPTY_V,
                                            use_normal)
    return Block(block.index, ci, cj, cp, cf, nn if use_normal else None)


def _prepared_pieces(pieces, snap):
    """``(index, reordered, piece, original, done)`` from ``(index, piece, done)``: once a
    block's first ``SORT_MIN_ROWS`` rows show it in good order, its pieces pass on as they come
    (memory: one piece); a scattered block is gathered whole and reordered."""
    current, pending, have, decided = None, [], 0, None
    for index, piece, done in pieces:
        if index != current:
            current, pending, have, decided = index, [], 0, None
        if piece is not None and len(piece):
            pending.append(piece)
            have += len(piece)
        if decided is None and (have >= SORT_MIN_ROWS or done):
            head = (np.concatenate([p.contact_i for p in pending])[:SORT_MIN_ROWS] if pending
                    else _EMPTY_I)
            decided = _reorder_wanted(snap, head)
        if decided is False:
            for k, p in enumerate(pending):
                yield index, False, p, p, done and k == len(pending) - 1
            if done and not pending:
                yield index, False, None, None, True
            pending = []
        elif decided and done:
            block = concat(pending)
            yield index, True, _reorder(block, snap), block, True


def _whole_blocks(snap):
    """A whole Snapshot's prepared blocks, made once and kept with it (every formula, grid and
    sweep shape reuses them)."""
    def make():
        out = []
        for b in snapshot_blocks(snap):
            if _reorder_wanted(snap, b.contact_i[:SORT_MIN_ROWS]):
                out.append((b.index, True, _reorder(b, snap), b, True))
            else:
                out.append((b.index, False, b, b, True))
        return out

    return snap.memo(("blocks", blocks_module.BLOCK_ROWS, SORT_MIN_ROWS, FAR_SPACINGS), make)


class _Space:
    """The particle arrays the side kernel reads, in row order and (made on first use) in
    Morton order for reordered blocks."""

    def __init__(self, snap, target, pcell, owned, x):
        self.snap, self.target, self.plain, self._morton = snap, target, (pcell, owned, x), None
        self.all_owned = bool(owned.all())

    def arrays(self, reordered):
        if not reordered:
            return self.plain
        if self._morton is None:
            snap = self.snap
            order, _ = _morton(snap)
            pcell, owned, x = self.plain
            if x is snap.x:             # not wrapped: the reordered positions are kept
                xm = snap.memo("morton_x", lambda: K.take_rows(x, order))
            else:
                xm = K.take_rows(x, order)
            owned_m = np.ones(len(order), np.bool_) if self.all_owned else owned[order]
            self._morton = (_cells(self.target, xm), owned_m, xm)
        return self._morton


def _contact_pass(prepared, snap, sinks, need_sides, need_forces, comm=None):
    """One pass over the prepared pieces: the contact sides into each ``(space, ps)`` of
    ``sinks`` (one per target) and, with ``need_forces``, the per-particle force sums; each
    block from zero and the blocks in the fixed tree of :mod:`stressgrid.blocks` (merged over
    ``comm``'s ranks when given); then the wall contacts. Returns the force sums, or None."""
    trees = [Tree() for _ in sinks]
    force_tree = Tree()
    error = None
    leaves = None
    try:
        for index, reordered, block, original, done in prepared:
            if leaves is None:
                # the first block goes into the (zero) buffers themselves, the others into
                # new ones
                first = not force_tree.nodes and not any(t.nodes for t in trees)
                leaves = ([(ps.buffer if first else np.zeros_like(ps.buffer))
                           for _, ps in sinks] if need_sides else None,
                          force_leaf(snap.n_particles, None, snap.x, snap.period)
                          if need_forces else None)
            if block is not None and need_sides:
                use_normal = block.normal is not None
                for (space, ps), leaf in zip(sinks, leaves[0]):
                    pcell, owned, x = space.arrays(reordered)
                    sides(pcell, owned, x, block.contact_i, block.contact_j, block.contact_point,
                          block.contact_force,
                          block.normal if use_normal else _EMPTY_V, use_normal, _EMPTY_I,
                          _EMPTY_V, _EMPTY_V, ps.origin, snap.period, leaf)
            if original is not None and need_forces:
                add_forces(leaves[1], original, snap.x, snap.period)
            if done:
                if need_sides:
                    for tree, leaf in zip(trees, leaves[0]):
                        tree.add(index, [leaf])
                if need_forces:
                    force_tree.add(index, leaves[1])
                leaves = None
    except InputError as exc:
        if comm is None:
            raise
        error = str(exc)
    except Exception as exc:            # a bug on one rank: still end every rank together
        if comm is None:
            raise
        error = f"rank {comm.Get_rank()}: {type(exc).__name__}: {exc}"
    if comm is not None:
        # every rank learns of a failure before the reduction (none is left waiting in it)
        errors = [e for e in comm.allgather(error) if e is not None]
        if errors:
            raise InputError(errors[0])
        totals = [reduce_tree(t, comm) for t in trees] if need_sides else []
        force_total = reduce_tree(force_tree, comm) if need_forces else None
    else:
        totals = [t.total() for t in trees]
        force_total = force_tree.total()
    if need_sides:
        for (space, ps), total in zip(sinks, totals):
            if total is not None:
                ps.buffer = total[0]
            pcell, owned, x = space.plain
            sides(pcell, owned, x, _EMPTY_I, _EMPTY_I, _EMPTY_V, _EMPTY_V, _EMPTY_V, False,
                  snap.wall_i, snap.wall_point, snap.wall_force, ps.origin, snap.period, ps.buffer)
    if need_forces:
        return finish_force_sums(force_total, snap)
    return None


def cell_membership(snap, target) -> np.ndarray:
    """Cell number of each particle (-1 when in no cell) for a Grid, Box or Region."""
    if not isinstance(target, (Grid, Box, Region)):
        raise InputError(f"region: got {type(target).__name__}, expected a stressgrid Box, "
                         f"Region or Grid")
    return _cells(target, _positions(snap, target))


def _cells(target, x):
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

    # named views of the buffer: the layout is this module's (and the kernels') only
    def _column(self, slot):
        return self.buffer[:, 9 * K.NT + slot]

    @property
    def count(self) -> np.ndarray:
        """Particles whose centroid lies in each cell, ``(ncell,)`` (float sums of 1)."""
        return self._column(K.C_COUNT)

    @property
    def solid_volume(self) -> np.ndarray:
        """Volume of those particles, ``(ncell,)``."""
        return self._column(K.C_SOLID)

    @property
    def mass(self) -> np.ndarray:
        return self._column(K.C_MASS)

    @property
    def momentum(self) -> np.ndarray:
        """``(ncell, 3)``."""
        return self.buffer[:, 9 * K.NT + K.C_PX:9 * K.NT + K.C_PZ + 1]

    @property
    def sides(self) -> np.ndarray:
        """Contact sides (a contact counts once for each of its particles in the cell)."""
        return self._column(K.C_SIDES)

    @property
    def n_internal(self) -> np.ndarray:
        return self._column(K.C_INTERNAL)

    @property
    def n_external(self) -> np.ndarray:
        return self._column(K.C_EXTERNAL)

    @property
    def n_wall(self) -> np.ndarray:
        return self._column(K.C_WALL)

    @property
    def fabric_sum(self) -> np.ndarray:
        """``(ncell, 3, 3)``: the sum of n (x) n over the contact sides."""
        return self.tensors[:, K.FAB]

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
        """Kinetic (streaming) stress per cell ``-(1/V) sum m v' ⊗ v'`` (docs/formulas.md)."""
        if "kin" not in self.terms:
            raise InputError("the kinetic term needs partial sums made with kinetic=True")
        vol = self.cell_volume if volume is None else np.broadcast_to(
            np.asarray(volume, dtype=np.float64), (self.n_cells,))
        mass = self.mass
        mom = self.momentum
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_term = np.where(mass[:, None, None] > 0,
                                 mom[:, :, None] * mom[:, None, :] / mass[:, None, None], 0.0)
        return -(self.tensors[:, K.KIN] - mean_term) / vol[:, None, None]


def partial_sums(snap, target, *, formulas="all", origin=(0.0, 0.0, 0.0), kinematics="auto",
                 owned=None, particle_terms=True, contact_terms=True,
                 kinetic=False, comm=None) -> PartialSums:
    """Sum one snapshot's contributions into the cells of ``target`` (a Grid, Box or Region).

    Parameters
    ----------
    snap : Snapshot or FrameStream
    target : Grid, Box or Region, or a list of them
        With a list, one pass over the contacts (one read of a stream) fills the sums of
        every target, returned as a list in the same order.
    formulas : "all" or names
        Decides which particle terms are summed (Bagi, Weber and Drescher need none); the sums
        give the stress of any of these formulas (:meth:`PartialSums.sigma`).
    origin : 3 floats
        The origin o of Drescher's and De Saxcé's formulas, in m.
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
    comm : mpi4py communicator, optional
        Split one frame's contacts over the ranks: each rank sums its share of the contact
        blocks (a FrameStream of a LAMMPS or LIGGGHTS dump reads only its share of the file's
        bytes), the block sums are merged in the fixed order of :mod:`stressgrid.blocks`, and
        every rank gets the whole frame's sums, bitwise the same whatever the number of ranks.
        Every rank must call it with the same arguments.
    """
    from .snapshot import Snapshot

    stream = None
    if isinstance(snap, FrameStream):
        stream, snap = snap, snap.base
    if not isinstance(snap, Snapshot):
        raise ArgumentTypeError(f"snap: got {show(snap)}, expected a stressgrid.Snapshot")
    if not isinstance(target, (Grid, Box, Region, list, tuple)) or (
            isinstance(target, (list, tuple)) and not target):
        raise ArgumentTypeError(f"target: got {show(target)}, expected a Grid, Box or Region "
                                f"(or a list of them)")
    if not isinstance(kinematics, str) or kinematics not in ("auto", "data", "derived"):
        raise InputError(f"kinematics: got {show(kinematics)}, expected 'auto', 'data' or "
                         f"'derived'")
    names = resolve_formulas(formulas)
    terms = set()
    for n in names:
        terms.update(NEEDS[n])
    if kinetic:
        terms.add("kin")
    many = isinstance(target, (list, tuple))
    targets = list(target) if many else [target]
    for t in targets:
        if not isinstance(t, (Grid, Box, Region)):
            raise ArgumentTypeError(f"target: got {show(t)}, expected a Grid, Box or Region")
    if owned is None:
        owned = np.ones(snap.n_particles, dtype=np.bool_)
    else:
        owned = np.asarray(owned, dtype=np.bool_)
        if owned.shape != (snap.n_particles,):
            raise InputError(f"owned: got shape {owned.shape}, expected ({snap.n_particles},)")
    sinks = []
    for t in targets:
        x = _positions(snap, t)
        sinks.append((_Space(snap, t, _cells(t, x), owned, x),
                      PartialSums(t, origin, snap.gravity, terms)))
    split = comm is not None and comm.Get_size() > 1
    if stream is not None or split:
        # blocks read (or taken) one after another, or this rank's share of them; the force
        # sums of derived kinematics are made on the way, in the same order as contact_sums
        if stream is not None:
            source = stream.pieces(comm if split else None)
        else:
            source = ((b.index, b, True) for b in snapshot_blocks(
                snap, share(n_blocks(snap.n_contacts), comm.Get_rank(), comm.Get_size())))
        need = particle_terms and bool({"acc", "rot"} & terms)
        forces = _contact_pass(_prepared_pieces(source, snap), snap, sinks, contact_terms,
                               need, comm if split else None)
        if forces is not None:
            if stream is not None:
                snap = snap.with_contacts(None, keep_walls=True)
            snap.memo("contact_sums", lambda: forces)   # what the whole frame's would be
    elif contact_terms:
        _contact_pass(_whole_blocks(snap), snap, sinks, True, False)
    if particle_terms:
        need_acc = "acc" in terms
        need_rot = "rot" in terms
        empty = np.zeros((0, 3))
        a = dw = empty
        if need_acc or need_rot:
            a, dw, _ = _kinematics(snap, kinematics)
        chi = snap.chi if need_rot else np.zeros((0, 3, 3))
        for space, ps in sinks:
            pcell, owned_, x = space.plain
            K.accumulate_particles(pcell, owned_, x, snap.mass, snap.volume_p, snap.v,
                                   "kin" in terms, a if need_acc else empty, need_acc, snap.w,
                                   dw if need_rot else empty, chi, need_rot, snap.gravity,
                                   ps.origin, ps.buffer)
    out = [ps for _, ps in sinks]
    return out if many else out[0]
