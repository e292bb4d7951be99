"""Contacts in fixed blocks, summed in a fixed order: why every path gives the same bits.

Floating-point addition is not associative, so a sum over millions of contacts is only
reproducible when its order is fixed. stressgrid fixes it once, for every way a frame can be
processed (one pass, threads, chunks of a stream, the ranks of an MPI job):

1. The contact rows of a frame are cut into **blocks** of :data:`BLOCK_ROWS` consecutive rows
   (the last block shorter). The cut depends only on the row numbers, never on how the rows
   were read.
2. Each block is summed on its own, from zero, in an order that depends only on the block's
   rows and the particles (a shuffled block is first put in space-filling-curve order; see
   :func:`stressgrid.sums.partial_sums`).
3. The block sums are added pairwise in a fixed binary tree over the block numbers
   (:class:`Tree`): blocks 0 and 1, 2 and 3, then those pairs, and so on, and the remaining
   nodes left to right. An MPI job whose ranks each hold consecutive blocks merges its ranks'
   partial trees into exactly that tree (:func:`reduce_tree`).

So a frame's sums are bitwise the same whatever the chunk size of a stream, the number of
threads (a block's cells are split between threads, each cell summed by one thread) and the
number of ranks. A frame of at most :data:`BLOCK_ROWS` contacts is one block. The block size can
be set with the environment variable ``STRESSGRID_BLOCK_ROWS`` (results are bitwise comparable
only between runs with the same value).
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np

from .errors import InputError

__all__ = ["BLOCK_ROWS", "Block", "Tree", "block_rows", "concat", "n_blocks", "share",
           "snapshot_blocks", "rebatch", "reduce_tree"]


def _rows_from_env() -> int:
    text = os.environ.get("STRESSGRID_BLOCK_ROWS", "")
    if not text:
        return 1 << 22
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise InputError(f"STRESSGRID_BLOCK_ROWS: got {text!r}, expected a positive whole "
                         f"number of contact rows")
    return value


BLOCK_ROWS = _rows_from_env()       # 4,194,304 rows unless the environment says otherwise


def block_rows() -> int:
    """The block size in contact rows now in force."""
    return BLOCK_ROWS


class Block(NamedTuple):
    """Block ``index`` of a frame's contacts: particle rows ``contact_i``, ``contact_j``,
    contact points, forces and normals (``None`` when the frame has none)."""
    index: int
    contact_i: np.ndarray
    contact_j: np.ndarray
    contact_point: np.ndarray
    contact_force: np.ndarray
    normal: np.ndarray | None

    def __len__(self):
        return int(self.contact_i.shape[0])


def n_blocks(n_contacts: int, rows: int | None = None) -> int:
    rows = BLOCK_ROWS if rows is None else rows
    return -(-int(n_contacts) // rows)


def share(nb: int, rank: int, size: int) -> range:
    """The consecutive blocks rank ``rank`` of ``size`` sums."""
    return range(nb * rank // size, nb * (rank + 1) // size)


def concat(pieces) -> Block:
    """One Block of consecutive pieces of a block."""
    if len(pieces) == 1:
        return pieces[0]
    cols = [None if pieces[0][c] is None else np.concatenate([p[c] for p in pieces])
            for c in range(1, 6)]
    return Block(pieces[0].index, *cols)


def snapshot_blocks(snap, wanted=None, rows=None):
    """The blocks of a Snapshot's contacts (views of its arrays), all or those in ``wanted``."""
    rows = BLOCK_ROWS if rows is None else rows
    nb = n_blocks(snap.n_contacts, rows)
    for b in (range(nb) if wanted is None else wanted):
        a = b * rows
        sl = slice(a, a + rows)
        yield Block(b, snap.contact_i[sl], snap.contact_j[sl], snap.contact_point[sl],
                    snap.contact_force[sl],
                    None if snap.normal is None else snap.normal[sl])


def rebatch(chunks, wanted=None, rows=None):
    """Pieces of blocks from Snapshots of consecutive contact rows (the chunks of a stream, any
    sizes): ``(index, piece, done)``, where ``piece`` is a Block of some of block ``index``'s
    rows (views of the chunk's arrays; None for the mark that ends the last block) and
    ``done`` says the block is complete. With ``wanted`` (a range of block numbers) the pieces
    of the other blocks are skipped."""
    rows = BLOCK_ROWS if rows is None else rows
    index, filled = 0, 0                    # the block being filled, and its rows so far
    for chunk in chunks:
        m = chunk.n_contacts
        at = 0
        while at < m:
            use = min(rows - filled, m - at)
            if wanted is None or index in wanted:
                sl = slice(at, at + use)
                piece = Block(index, chunk.contact_i[sl], chunk.contact_j[sl],
                              chunk.contact_point[sl], chunk.contact_force[sl],
                              None if chunk.normal is None else chunk.normal[sl])
                yield index, piece, filled + use == rows
            at += use
            filled += use
            if filled == rows:
                index, filled = index + 1, 0
                if wanted is not None and index >= wanted.stop:
                    return
    if filled and (wanted is None or index in wanted):
        yield index, None, True


class Tree:
    """Sums of numbered blocks (each a list of arrays) added in a fixed binary tree over the
    block numbers, whatever order of arrival of consecutive runs of blocks.

    Node ``(level, k)`` holds the sum of blocks ``k·2^level`` to ``(k+1)·2^level - 1``, made as
    left child + right child. Nodes are merged as soon as both children are present, so a run
    of blocks leaves the fixed set of maximal aligned nodes, which :meth:`total` adds left to
    right. The arrays of added nodes are reused (added into), so give fresh arrays."""

    def __init__(self):
        self.nodes = []                       # [level, k, arrays], in block order

    def add(self, index: int, arrays):
        if self.nodes:
            last = self.nodes[-1]
            if (last[1] + 1) << last[0] != index:
                raise ValueError(f"block {index} does not follow the blocks before it")
        self.nodes.append([0, int(index), list(arrays)])
        self._merge()

    def extend(self, other: "Tree"):
        """Append the nodes of the blocks that follow (another rank's tree)."""
        self.nodes.extend(other.nodes)
        self._merge()

    def _merge(self):
        nodes = self.nodes
        i = len(nodes) - 2
        while i >= 0 and len(nodes) >= 2:
            a, b = nodes[i], nodes[i + 1]
            if a[0] == b[0] and a[1] % 2 == 0 and b[1] == a[1] + 1:
                for x, y in zip(a[2], b[2]):
                    x += y
                nodes[i] = [a[0] + 1, a[1] // 2, a[2]]
                del nodes[i + 1]
                i = min(i, len(nodes) - 2)    # the new node may complete its own parent
                continue
            i -= 1

    def total(self):
        """The arrays of the whole sum (None when no block was added)."""
        if not self.nodes:
            return None
        acc = self.nodes[0][2]
        for node in self.nodes[1:]:
            for x, y in zip(acc, node[2]):
                x += y
        return acc


def reduce_tree(tree: Tree, comm):
    """Merge the trees of all ranks (rank r holding the blocks after rank r-1's) in a binomial
    pattern that keeps rank order, and return the total on every rank (None when there were no
    blocks). The result is bitwise the one of a single tree over all the blocks."""
    rank, size = comm.Get_rank(), comm.Get_size()
    step = 1
    while step < size:
        if rank % (2 * step) == step:
            comm.send(tree.nodes, dest=rank - step, tag=77)
            tree.nodes = []
            break
        if rank % (2 * step) == 0 and rank + step < size:
            other = Tree()
            other.nodes = comm.recv(source=rank + step, tag=77)
            tree.extend(other)
        step *= 2
    return comm.bcast(tree.total() if rank == 0 else None, root=0)
