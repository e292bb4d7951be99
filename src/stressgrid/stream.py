"""A frame whose contacts come in chunks (read piece by piece by :meth:`stressgrid.io.Reader.
stream`), taken by the stress computations in place of a Snapshot."""

from __future__ import annotations

from .blocks import n_blocks, rebatch, share

__all__ = ["FrameStream"]


class FrameStream:
    """One frame whose contacts come in chunks: ``base`` (the particles and wall contacts, no
    contacts) and ``chunks()``, a fresh iterator each call of Snapshots of the same particles
    with the next chunk of contacts (and no walls). ``stressgrid.grid_stress``, ``stress`` and
    ``compare`` take it in place of a Snapshot. They cut the chunks at the fixed blocks of
    :mod:`stressgrid.blocks`, so the field is bitwise the one of the whole frame whatever the
    chunk size. Memory holds the particles and one chunk (and one block, when a block's rows
    are in scattered order and it is reordered whole).

    ``n_contacts`` is the frame's number of contact rows (from the file's header). ``split``,
    when the reader can read a share of the contact file by itself (LAMMPS and LIGGGHTS dumps:
    by byte ranges), is called with an MPI communicator and yields this rank's whole blocks.
    """

    def __init__(self, base, chunks, source="", n_contacts=None, split=None):
        self.base = base
        self._chunks = chunks
        self._split = split
        self.source = source
        self.n_contacts = n_contacts
        self.chunks_read = 0

    def chunks(self):
        for chunk in self._chunks():
            self.chunks_read += 1
            yield chunk

    def pieces(self, comm=None):
        """The frame's contacts as pieces of blocks, ``(index, piece, done)`` (see
        :func:`stressgrid.blocks.rebatch`); with an MPI communicator of several ranks, the
        pieces of this rank's share of the blocks."""
        if comm is None or comm.Get_size() == 1:
            return rebatch(self.chunks())
        if self._split is not None:
            return ((b.index, b, True) for b in self._split(comm))
        if self.n_contacts is None:
            raise ValueError("a FrameStream split over ranks needs its n_contacts")
        wanted = share(n_blocks(self.n_contacts), comm.Get_rank(), comm.Get_size())
        return rebatch(self.chunks(), wanted)

    def __repr__(self):
        return f"<FrameStream {self.source}: {self.base.n_particles} particles>"
