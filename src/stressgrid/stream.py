"""A frame whose contacts come in chunks (read piece by piece by :meth:`stressgrid.io.Reader.
stream`), taken by the stress computations in place of a Snapshot."""

from __future__ import annotations

from .blocks import n_blocks, rebatch, share

__all__ = ["FrameStream"]


class FrameStream:
    """One frame whose contacts come in chunks: ``base`` (the particles and wall contacts, no
    contacts) and ``chunks()``, a fresh iterator each call of Snapshots of the same particles
    with the next chunk of contacts (and no walls). ``stressgrid.grid_stress``, ``stress`` and
    ``compare`` take it in place of a Snapshot. They regroup the chunks into the fixed blocks of
    :mod:`stressgrid.blocks`, so the field is bitwise the one of the whole frame whatever the
    chunk size, and memory holds the particles, one chunk and one block.

    ``n_contacts`` is the frame's number of contact rows (from the file's header). ``split``,
    when the reader can read a share of the contact file by itself (LAMMPS and LIGGGHTS dumps:
    by byte ranges), is called with an MPI communicator and yields this rank's blocks.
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

    def blocks(self, comm=None):
        """The frame's contact blocks (:class:`stressgrid.blocks.Block`); with an MPI
        communicator of several ranks, this rank's share of them."""
        if comm is None or comm.Get_size() == 1:
            return rebatch(self.chunks())
        if self._split is not None:
            return self._split(comm)
        if self.n_contacts is None:
            raise ValueError("a FrameStream split over ranks needs its n_contacts")
        wanted = share(n_blocks(self.n_contacts), comm.Get_rank(), comm.Get_size())
        return rebatch(self.chunks(), wanted)

    def __repr__(self):
        return f"<FrameStream {self.source}: {self.base.n_particles} particles>"
