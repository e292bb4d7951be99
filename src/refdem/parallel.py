"""Domain decomposition for refdem: link blocks, their owners, ghost and migration buffers.

This layer moves numbers between ranks and decides who owns what; it holds no physics. The
domain is split into ``px * py * pz`` blocks by interior cuts along each axis (the outermost
blocks reach to infinity, so every particle has an owner). Block ``(bx, by, bz)`` belongs to rank
``(bz * py + by) * px + bx``. Each block exchanges border layers (ghosts) with its up to 26
neighbours through one MPI neighbourhood collective on contiguous float64 buffers; particles
that cross a cut migrate to the new owner (with their contact history) at list rebuilds through
``Alltoallv``. Nothing on the per-step path is pickled.

With ``adaptive`` the cuts move with the particles at every rebuild (the paper's dynamically
adaptive compute grids): evenly over their bounding box (``balance = "extent"``) or to equal
sums of the particles' work along each axis (``"count"``, and every ``rebalance_every``
steps); otherwise they split the container evenly and stay put. Two ranks that are each
other's only neighbour send the step's reduction in the ghost exchange
(:attr:`Domain.pairwise`).
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import math

import numpy as np

from .errors import DecompositionError, PeerError, describe, on_all_ranks


class _SelfComm:
    """The part of an MPI communicator refdem uses, for one process without an MPI library."""

    def Get_rank(self):
        return 0

    def Get_size(self):
        return 1

    def Allreduce(self, send, recv, op=None):
        if send is not _IN_PLACE:
            np.copyto(recv, send)

    def allreduce(self, value, op=None):
        return value

    def allgather(self, value):
        return [value]

    def bcast(self, value, root=0):
        return value

    def gather(self, value, root=0):
        return [value]

    def Barrier(self):
        pass

    def Abort(self, code=1):
        raise SystemExit(code)


_IN_PLACE = object()


def world():
    """``MPI.COMM_WORLD`` (a one-process stand-in when no MPI library can be loaded)."""
    try:
        from mpi4py import MPI
    except ImportError:          # pragma: no cover - mpi4py without an MPI library
        return _SelfComm()
    return MPI.COMM_WORLD


def _mpi():
    from mpi4py import MPI
    return MPI


def agree(comm, error=None):
    """Collective status check: every rank passes the error its own part met (or None). If any
    rank met one, every rank raises: the failing rank its own error, the others a
    :class:`PeerError` with the first failing rank's message, all marked as raised on every rank
    (so rank 0 reports it once and no rank aborts). One small Allreduce when all is well; call it
    before a blocking exchange wherever a rank-local failure can happen (files, allocation)."""
    size = comm.Get_size()
    if size > 1:
        MPI = _mpi()
        flag = np.array([0 if error is None else 1], np.int64)
        comm.Allreduce(MPI.IN_PLACE, flag, op=MPI.MAX)
        if flag[0] == 0:
            return
        infos = comm.allgather(None if error is None else describe(error))
        rank = next(r for r, info in enumerate(infos) if info is not None)
        if error is None:
            user, kind, text = infos[rank]
            error = PeerError(f"{text} (on rank {rank} of {size})", user_error=user, kind=kind)
    elif error is None:
        return
    raise on_all_ranks(error)


@contextlib.contextmanager
def collective(comm):
    """``with collective(comm):`` runs a block that every rank enters and that may fail on some
    ranks only, then :func:`agree` on the outcome (an Exception in the block is raised on every
    rank; KeyboardInterrupt and the like pass through on their own rank)."""
    try:
        yield
    except Exception as exc:
        agree(comm, exc)
        raise
    agree(comm, None)


def ranks_differing(comm, value) -> list:
    """The ranks whose ``value`` (bytes or str: a digest of what each rank read) differs from
    rank 0's (collective; [] on one rank)."""
    if comm.Get_size() == 1:
        return []
    data = value.encode() if isinstance(value, str) else bytes(value)
    digests = comm.allgather(hashlib.sha256(data).hexdigest())
    return [r for r, d in enumerate(digests) if d != digests[0]]


def auto_blocks(size, span, gravity=None):
    """The factorisation ``px * py * pz = size`` with the least block surface for a domain of
    extent ``span``; with a ``gravity`` vector, first the one that cuts its axis (the largest
    component) the fewest times. A bed settles along gravity, dense below and sparse above, so
    blocks stacked along it would hold equal counts but unequal work; side by side they each
    hold a column of the same structure (measured on a 20,000-sphere deposition:
    docs/results/bench_deposit_mpi.txt)."""
    down = None
    if gravity is not None and np.any(np.asarray(gravity, float) != 0.0):
        down = int(np.argmax(np.abs(np.asarray(gravity, float))))
    best = None
    for px in range(1, size + 1):
        if size % px:
            continue
        for py in range(1, size // px + 1):
            if (size // px) % py:
                continue
            pz = size // (px * py)
            a, b, c = span[0] / px, span[1] / py, span[2] / pz
            cuts = (px, py, pz)[down] if down is not None else 1
            key = (cuts, a * b + b * c + c * a, -pz, -py)
            if best is None or key < best[0]:
                best = (key, (px, py, pz))
    return best[1]


class Domain:
    """The block layout of a run and the exchanges between its ranks.

    Parameters
    ----------
    comm : MPI communicator (or the one-process stand-in)
    blocks : (px, py, pz) or None for automatic
    box_lo, box_hi : the container
    halo : the widest reach of a pair (2 r_max + skin): ghost layers are this thick and
        interior blocks at least this wide
    adaptive : cuts follow the particles, moved at every rebuild
    balance : with ``adaptive``, where the cuts go: ``"extent"``, evenly over the particles'
        bounding box; ``"count"``, equal sums of the particles' work between them along each
        axis
    rebalance_every : with ``adaptive``, steps between rebuilds forced to move the cuts to equal
        work (0: never)
    gravity : the run's gravity vector: the automatic layout cuts its axis the least
    """

    def __init__(self, comm, blocks, box_lo, box_hi, halo, adaptive=True, rebalance_every=0,
                 gravity=None, periodic=(False, False, False), balance="extent"):
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.box_lo = np.asarray(box_lo, float)
        self.box_hi = np.asarray(box_hi, float)
        self.halo = float(halo)
        self.periodic = np.asarray(periodic, np.bool_)
        self.adaptive = bool(adaptive)
        if balance not in ("extent", "count"):
            raise DecompositionError(f"[parallel] balance = {balance!r}: expected \"extent\" or "
                                     f"\"count\"")
        self.balance = balance
        self.rebalance_every = int(rebalance_every)
        if blocks is None or self.size == 1:      # one rank is one block, whatever the case says
            blocks = auto_blocks(self.size, self.box_hi - self.box_lo, gravity)
        self.shape = tuple(int(b) for b in blocks)
        if math.prod(self.shape) != self.size:
            raise DecompositionError(f"[parallel] blocks = {list(self.shape)} makes "
                                     f"{math.prod(self.shape)} blocks for {self.size} ranks")
        for a in np.flatnonzero(self.periodic):
            span = self.box_hi[a] - self.box_lo[a]
            if span <= 2.0 * self.halo:
                raise DecompositionError(
                    f"[container] periodic: the cell is {span:.3g} m along {'xyz'[a]}, expected "
                    f"more than two pair reaches (2 x {self.halo:.3g} m: the largest diameter "
                    f"plus the skin), so that a particle meets one image of another at most")
        px, py, pz = self.shape
        self.index = (self.rank % px, (self.rank // px) % py, self.rank // (px * py))
        self.cuts = [np.zeros(0)] * 3
        self._even(self.box_lo, self.box_hi)
        # the neighbours (other ranks) and, per neighbour and for this rank itself, the image
        # codes its particles are sent as: across a periodic face a block's neighbour is the
        # block at the other end, its particles seen shifted by one period
        self.neighbors = []
        self.codes = {}
        for off in itertools.product((-1, 0, 1), repeat=3):
            if off == (0, 0, 0):
                continue
            b = [self.index[a] + off[a] for a in range(3)]
            code = [0.0, 0.0, 0.0]
            for a in range(3):
                if self.periodic[a] and not 0 <= b[a] < self.shape[a]:
                    code[a] = -float(b[a] // self.shape[a])
                    b[a] %= self.shape[a]
            if not all(0 <= b[a] < self.shape[a] for a in range(3)):
                continue
            r = self.rank_of(*b)
            if r != self.rank and r not in self.codes:
                self.neighbors.append(r)
            if r == self.rank and not any(code):
                continue
            if tuple(code) not in self.codes.setdefault(r, []):
                self.codes[r].append(tuple(code))
        # two ranks, each the other's only neighbour: the per-step exchange reaches every rank,
        # so it carries the step's reduction too (a header row after the ghosts' rows)
        self.pairwise = self.size == 2 and len(self.neighbors) == 1
        self.graph = None
        if self.size > 1:
            self.graph = comm.Create_dist_graph_adjacent(self.neighbors, self.neighbors,
                                                         reorder=False)
        self.send_idx = np.zeros(0, np.int64)
        self.send_code = np.zeros((0, 3))
        self.image_src = np.zeros(0, np.int64)
        self.image_code = np.zeros((0, 3))
        self.send_counts = np.zeros(len(self.neighbors), np.int64)
        self.recv_counts = np.zeros(len(self.neighbors), np.int64)
        self._plans = {}
        self.migrated = 0

    # ------------------------------------------------------------------ layout
    def rank_of(self, bx, by, bz):
        px, py, _ = self.shape
        return (bz * py + by) * px + bx

    def _even(self, lo, hi):
        cuts = []
        for a in range(3):
            p = self.shape[a]
            cuts.append(lo[a] + (hi[a] - lo[a]) * np.arange(1, p) / p)
        self._set_cuts(cuts)

    def _set_cuts(self, cuts):
        for a, c in enumerate(cuts):
            edges = np.asarray(c, float)
            if self.periodic[a] and len(c):     # a periodic axis has no outermost blocks
                edges = np.concatenate([[self.box_lo[a]], edges, [self.box_hi[a]]])
            if len(edges) > 1 and np.min(np.diff(edges)) < self.halo:
                raise DecompositionError(
                    f"[parallel] blocks: {self.shape[a]} blocks along {'xyz'[a]} make interior "
                    f"blocks {np.min(np.diff(edges)):.3g} m wide, less than one pair reach "
                    f"{self.halo:.3g} m (use fewer blocks along {'xyz'[a]})")
        self.cuts = [np.asarray(c, float) for c in cuts]

    def block_bounds(self, rank, cell_lo=None, cell_hi=None):
        """(lo, hi) of a rank's block; the outer faces are at infinity, or at the cell's faces
        ``cell_lo``, ``cell_hi`` on its periodic axes."""
        px, py, _ = self.shape
        b = (rank % px, (rank // px) % py, rank // (px * py))
        lo = np.empty(3)
        hi = np.empty(3)
        for a in range(3):
            c = self.cuts[a]
            outer_lo, outer_hi = -np.inf, np.inf
            if self.periodic[a] and cell_lo is not None:
                outer_lo, outer_hi = cell_lo[a], cell_hi[a]
            lo[a] = outer_lo if b[a] == 0 else c[b[a] - 1]
            hi[a] = outer_hi if b[a] == self.shape[a] - 1 else c[b[a]]
        return lo, hi

    def owner(self, x):
        """The rank that owns each position."""
        b = [np.searchsorted(self.cuts[a], x[:, a], side="right") for a in range(3)]
        return self.rank_of(b[0], b[1], b[2]).astype(np.int64)

    def bounding_box(self, x, radius=None):
        """The global (lo, hi) of the owned particles of every rank (exact: min and max), of
        their centres or, with ``radius``, of their extent (as stressgrid's grids span)."""
        r = np.zeros((len(x), 1)) if radius is None else np.asarray(radius)[:, None]
        lo = (x - r).min(axis=0) if len(x) else np.full(3, np.inf)
        hi = (x + r).max(axis=0) if len(x) else np.full(3, -np.inf)
        buf = np.concatenate([-lo, hi])
        self.allreduce_max(buf)
        return -buf[:3], buf[3:]

    def update(self, x, radius, rebalance=False, weight=None):
        """Move the cuts for the owned particles (collective): with ``balance = "extent"``
        evenly over the particles' extent (the box a stressgrid grid of the particles spans, so
        a grid of the block layout's shape has one block per cell); with ``"count"`` (or
        ``rebalance``) to equal sums of the particles' ``weight`` (default 1: their counts)
        between them along each axis. With a fixed layout the cuts stay on the container's."""
        if not self.adaptive:
            return
        lo, hi = self.bounding_box(x, radius)
        if not rebalance and self.balance == "extent":
            self._even(lo, hi)
            return
        w = np.ones(len(x)) if weight is None else np.asarray(weight, float)
        cuts = [self._median_cuts(x[:, a], lo[a], hi[a], self.shape[a], w) for a in range(3)]
        try:
            self._set_cuts(cuts)
        except DecompositionError:
            self._even(lo, hi)       # the balanced blocks would be too thin: stay even

    def _median_cuts(self, xa, lo, hi, p, weight, nbin=256, levels=3):
        """The ``p - 1`` cuts along one axis that leave equal sums of ``weight`` of the
        positions ``xa`` (every rank's) between them (collective): each cut's bracket, first
        [lo, hi], narrowed to the bin where the cumulative sum reaches its share, ``levels``
        times, from histograms of ``nbin`` bins summed over ranks. The last bracket is about
        (hi - lo) / nbin ** levels wide, so a cut can split even a lattice plane whose positions
        differ by a few micrometres."""
        if p == 1:
            return np.zeros(0)
        a = np.full(p - 1, float(lo))
        b = np.full(p - 1, float(hi))
        order = np.argsort(xa, kind="stable")
        xs = xa[order]
        cum = np.concatenate([[0.0], np.cumsum(weight[order])])
        buf = np.array([cum[-1]])
        self.allreduce_sum(buf)
        target = buf[0] * np.arange(1, p) / p
        for _ in range(levels):
            edges = np.linspace(a, b, nbin + 1, axis=1)          # one row per cut
            # the weight of the positions under each edge (the first: under the bracket)
            hist = cum[np.searchsorted(xs, edges, side="left")]
            self.allreduce_sum(hist.reshape(-1))
            for c in range(p - 1):
                k = int(np.searchsorted(hist[c], target[c], side="left"))
                k = min(max(k, 1), nbin)
                a[c], b[c] = edges[c, k - 1], edges[c, k]
        return 0.5 * (a + b)

    # ------------------------------------------------------------------ reductions
    def allreduce_max(self, buf):
        if self.size > 1:
            self.comm.Allreduce(_mpi().IN_PLACE, buf, op=_mpi().MAX)

    def start_allreduce_max(self, buf):
        """Begin an in-place max-reduction of ``buf`` (non-blocking); returns the request
        :meth:`finish` waits for (None on one rank)."""
        if self.size > 1:
            return self.comm.Iallreduce(_mpi().IN_PLACE, buf, op=_mpi().MAX)
        return None

    @staticmethod
    def finish(request):
        if request is not None:
            request.Wait()

    def allreduce_sum(self, buf):
        if self.size > 1:
            self.comm.Allreduce(_mpi().IN_PLACE, buf, op=_mpi().SUM)

    def gather_rows(self, rows):
        """Rank 0 gets every rank's rows (a float64 or int64 2-D array) stacked in rank order;
        the others get None."""
        rows = np.ascontiguousarray(rows)
        if self.size == 1:
            return rows
        MPI = _mpi()
        width = rows.shape[1]
        counts = np.array(self.comm.allgather(rows.size), np.int64)
        if self.rank == 0:
            out = np.empty((int(counts.sum()) // max(width, 1), width), rows.dtype)
            displs = np.concatenate([[0], np.cumsum(counts)[:-1]])
            self.comm.Gatherv(rows, [out, counts, displs, MPI._typedict[rows.dtype.char]],
                              root=0)
            return out
        self.comm.Gatherv(rows, None, root=0)
        return None

    # ------------------------------------------------------------------ migration
    def migrate(self, rows, slot_rows, slot_count, position):
        """Send each owned particle's ``rows`` (float64, one row each) and its ``slot_count``
        history rows (``slot_rows``, in particle order) to the owner of its position, the
        columns ``rows[:, position]``. Returns the rows, history rows and counts this rank
        owns now (in rank order of their senders)."""
        dest = self.owner(rows[:, position])
        self.migrated = int(np.count_nonzero(dest != self.rank))
        if self.size == 1:
            return rows, slot_rows, slot_count
        order = np.argsort(dest, kind="stable")
        rows = rows[order]
        counts = np.bincount(dest, minlength=self.size).astype(np.int64)
        first = np.concatenate([[0], np.cumsum(slot_count)[:-1]]).astype(np.int64)
        sc = slot_count[order]
        take = np.repeat(first[order], sc) + (np.arange(int(sc.sum())) -
                                               np.repeat(np.cumsum(sc) - sc, sc))
        slot_rows = slot_rows[take]
        slot_counts = np.bincount(dest, weights=slot_count, minlength=self.size).astype(np.int64)
        new_rows = self._alltoallv(rows, counts)
        new_sc = self._alltoallv(sc.astype(np.float64)[:, None], counts)[:, 0].astype(np.int64)
        new_slots = self._alltoallv(slot_rows, slot_counts)
        return new_rows, new_slots, new_sc

    def _alltoallv(self, rows, counts):
        MPI = _mpi()
        width = rows.shape[1]
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        scounts = counts * width
        rcounts = np.empty_like(scounts)
        self.comm.Alltoall(scounts, rcounts)
        sdispl = np.concatenate([[0], np.cumsum(scounts)[:-1]]).astype(np.int64)
        rdispl = np.concatenate([[0], np.cumsum(rcounts)[:-1]]).astype(np.int64)
        out = np.empty((int(rcounts.sum()) // width, width))
        self.comm.Alltoallv([rows, scounts, sdispl, MPI.DOUBLE],
                            [out, rcounts, rdispl, MPI.DOUBLE])
        return out

    # ------------------------------------------------------------------ ghosts
    def select_ghosts(self, x, cell_lo=None, cell_hi=None):
        """For each neighbour, the owned particles (as each of its image codes) within
        ``halo`` of its block; stored as the send list of the per-step exchange (``send_idx``,
        ``send_code``), and this rank's own images of a periodic run (``image_src``,
        ``image_code``). The blocks end at the cell's faces ``cell_lo``, ``cell_hi`` on its
        periodic axes. Returns the send indices (neighbour order)."""
        idx, codes, counts = [], [], []
        period = np.zeros(3)
        if self.periodic.any():
            period = np.where(self.periodic, np.asarray(cell_hi) - np.asarray(cell_lo), 0.0)

        def near(rank, code):
            lo, hi = self.block_bounds(rank, cell_lo, cell_hi)
            y = x + np.asarray(code) * period
            gap = np.maximum(np.maximum(lo - y, y - hi), 0.0)
            return np.flatnonzero(np.einsum("ij,ij->i", gap, gap) < self.halo * self.halo)

        for nb in self.neighbors:
            n = 0
            for code in self.codes[nb]:
                found = near(nb, code)
                idx.append(found)
                codes.append(np.tile(code, (len(found), 1)))
                n += len(found)
            counts.append(n)
        self.send_idx = np.concatenate(idx).astype(np.int64) if idx else np.zeros(0, np.int64)
        self.send_code = np.concatenate(codes) if codes else np.zeros((0, 3))
        own = [(near(self.rank, code), code) for code in self.codes.get(self.rank, [])]
        self.image_src = np.concatenate([f for f, _ in own]).astype(np.int64) if own else \
            np.zeros(0, np.int64)
        self.image_code = np.concatenate([np.tile(c, (len(f), 1)) for f, c in own]) if own \
            else np.zeros((0, 3))
        self.send_counts = np.array(counts, np.int64)
        self.recv_counts = np.zeros(len(self.neighbors), np.int64)
        self._plans = {}
        if self.graph is not None:
            self.graph.Neighbor_alltoall(self.send_counts, self.recv_counts)
        return self.send_idx

    def exchange(self, rows, header=False):
        """Send ``rows`` (one per entry of the send list, float64) to the neighbours; returns
        the rows received (neighbour order), one per ghost. With ``header`` (two ranks only,
        :attr:`pairwise`) ``rows`` has one more row, sent after the ghosts' rows, and so has
        the result. The counts and buffers of a width are kept until the next ghost
        selection."""
        width = rows.shape[1]
        plan = self._plans.get((width, header))
        if plan is None:
            extra = 1 if header else 0
            sc = (self.send_counts + extra) * width
            rc = (self.recv_counts + extra) * width
            sd = np.concatenate([[0], np.cumsum(sc)[:-1]]).astype(np.int64)
            rd = np.concatenate([[0], np.cumsum(rc)[:-1]]).astype(np.int64)
            out = np.empty((int(self.recv_counts.sum()) + extra, width))
            plan = self._plans[(width, header)] = (sc, sd, rc, rd, out)
        sc, sd, rc, rd, out = plan
        if self.graph is None:
            return out
        MPI = _mpi()
        self.graph.Neighbor_alltoallv([np.ascontiguousarray(rows), sc, sd, MPI.DOUBLE],
                                      [out, rc, rd, MPI.DOUBLE])
        return out
