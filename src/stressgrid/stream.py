"""A frame whose contacts come in chunks (read piece by piece by :meth:`stressgrid.io.Reader.
stream`), taken by the stress computations in place of a Snapshot."""

from __future__ import annotations

__all__ = ["FrameStream"]


class FrameStream:
    """One frame whose contacts come in chunks: ``base`` (the particles and wall contacts, no
    contacts) and ``chunks()``, a fresh iterator each call of Snapshots of the same particles
    with the next chunk of contacts (and no walls). ``stressgrid.grid_stress``, ``stress`` and
    ``compare`` take it in place of a Snapshot: they add the chunks' sums one after another into
    one buffer, so the field is bitwise the one of the whole frame, and memory holds the
    particles and one chunk.
    """

    def __init__(self, base, chunks, source=""):
        self.base = base
        self._chunks = chunks
        self.source = source
        self.chunks_read = 0

    def chunks(self):
        for chunk in self._chunks():
            self.chunks_read += 1
            yield chunk

    def __repr__(self):
        return f"<FrameStream {self.source}: {self.base.n_particles} particles>"
