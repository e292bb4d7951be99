"""The reader contract: a file (or files) of frames, each read as a new Snapshot."""

from __future__ import annotations

import inspect
from pathlib import Path

from ..errors import InputError
from ..stream import FrameStream
from ._compressed import plain_path

__all__ = ["Reader", "Frames", "FrameStream"]


class Frames:
    """A lazy selection of a reader's frames (from slicing or a list of indices)."""

    def __init__(self, reader, indices):
        self.reader = reader
        self.indices = list(indices)

    def __len__(self):
        return len(self.indices)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return Frames(self.reader, self.indices[k])
        return self.reader[self.indices[k]]

    def __iter__(self):
        for k in self.indices:
            yield self.reader[k]


def _chunk_rows(chunk_rows):
    if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 1:
        raise InputError(f"chunk_rows: got {chunk_rows!r}, expected a positive whole number of "
                         f"contacts")
    return chunk_rows


def accepted_options(cls) -> list:
    """The keyword options a reader class takes (besides path, contacts and walls)."""
    names = []
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        for name, par in inspect.signature(init).parameters.items():
            if par.kind in (par.POSITIONAL_OR_KEYWORD, par.KEYWORD_ONLY) and name not in \
                    ("self", "path", "contacts", "walls") and name not in names:
                names.append(name)
    return names


def unknown_options_message(cls, options) -> str:
    fmt = cls.format_name or cls.__name__
    known = accepted_options(cls)
    return (f"option{'s' if len(options) > 1 else ''} {', '.join(sorted(options))} "
            f"{'do' if len(options) > 1 else 'does'} not apply to format '{fmt}' (it takes: "
            f"{', '.join(known) if known else 'no options'})")


class Reader:
    """Base class of all readers.

    A subclass implements ``_count_frames()`` and ``_read_frame(k) -> Snapshot`` and is registered
    with :func:`stressgrid.io.register_reader`. The base class gives ``len``, indexing (negative
    too), slicing and lists of indices (lazy :class:`Frames`), iteration and a context manager.
    """

    format_name = None
    reads_processor_files = False   # True: reads per-processor dumps ('%' in the names)

    def __init__(self, path, contacts=None, walls=None, **options):
        self.path = self._given(path)
        self.contacts_path = self._given(contacts) if contacts not in (None, "infer") else None
        self.walls = walls
        self.walls_path = self._given(walls) if isinstance(walls, (str, Path)) \
            and walls != "infer" else None
        if options:
            raise InputError(unknown_options_message(type(self), options))
        self.options = options
        self._n = None
        self.infer_walls = None     # set by stressgrid.open for walls="infer": planes/box/faces

    def _given(self, path) -> Path:
        """A file the user named, checked; a compressed one (.gz, .bz2, .xz, .zst) is read
        through its decompressed copy. A per-processor name (``atoms.%.dump``) stays a name:
        the readers that take them (``reads_processor_files = True``) read its files."""
        from ._series import is_processor_pattern, processor_files

        p = Path(path)
        if is_processor_pattern(p):
            if not self.reads_processor_files:
                raise InputError(f"{p}: no such file (a '%' in a dump name stands for the "
                                 f"processor number in LAMMPS and LIGGGHTS dumps; format "
                                 f"'{self.format_name}' has no per-processor files)")
            processor_files(p)          # an InputError when no file or a processor is missing
            return p
        if not p.exists():
            raise InputError(f"{p}: no such file")
        if p.is_dir():
            raise InputError(f"{p}: is a directory, expected a file")
        return plain_path(p)

    # -- what a subclass provides
    def _count_frames(self) -> int:
        raise TypeError(f"{type(self).__name__} does not define _count_frames(), which every "
                        f"stressgrid reader must")

    def _read_frame(self, k: int):
        raise TypeError(f"{type(self).__name__} does not define _read_frame(k), which every "
                        f"stressgrid reader must")

    # -- the contract
    @property
    def n_frames(self) -> int:
        if self._n is None:
            self._n = int(self._count_frames())
        return self._n

    def __len__(self):
        return self.n_frames

    def _index(self, k) -> int:
        n = self.n_frames
        try:
            k = int(k)
        except (TypeError, ValueError):
            raise InputError(f"{self.path}: frame index {k!r} is not an integer") from None
        if not -n <= k < n:
            raise InputError(f"{self.path}: frame {k} does not exist ({n} frames)")
        return k % n

    def _frame(self, k):
        snap = self._read_frame(k)
        if self.infer_walls is not None:
            from ..walls import infer_walls

            snap = infer_walls(snap, **self.infer_walls)
        return snap

    def __getitem__(self, k):
        if isinstance(k, slice):
            return Frames(self, range(self.n_frames)[k])
        if isinstance(k, (list, tuple)) or (hasattr(k, "__array__") and getattr(k, "ndim", 0)):
            return Frames(self, [self._index(i) for i in k])
        return self._frame(self._index(k))

    def __iter__(self):
        for k in range(self.n_frames):
            yield self._frame(k)

    def stream(self, frame=-1, chunk_rows=1_000_000) -> FrameStream:
        """Frame ``frame`` as a :class:`FrameStream` of chunks of at most ``chunk_rows``
        contacts. Readers that can parse a contact file piece by piece (LAMMPS dumps) hold one
        chunk in memory at a time; the others read the frame whole and hand out its contacts in
        slices (the same sums, without the memory saving)."""
        rows = _chunk_rows(chunk_rows)
        snap = self[frame]
        base = snap.with_contacts(None, keep_walls=True)
        table = snap.contacts

        def chunks():
            for a in range(0, max(len(table), 1), rows):
                part = table.iloc[a:a + rows]
                if len(part):
                    yield base.with_contacts(part)
        return FrameStream(base, chunks, f"{self.path.name} frame {self._index(frame)}",
                           n_contacts=len(table))

    def _table_files(self) -> dict:
        """Which file each table of a Snapshot comes from (names the file in errors)."""
        return {"particles": self.path, "contacts": self.contacts_path,
                "wall_contacts": self.walls_path}

    def _snapshot(self, particles, contacts=None, wall_contacts=None, where="", **kw):
        """Build the frame's Snapshot; a validation error names the file the bad table came
        from (and ``where``: the timestep or frame) before the table's own message."""
        from ..snapshot import Snapshot

        try:
            return Snapshot(particles, contacts, wall_contacts, **kw)
        except InputError as exc:
            text = str(exc)
            files = self._table_files()
            path = files.get(text.split(":", 1)[0]) or self.path
            raise InputError(f"{path}{where}: {text}") from None

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self):
        return f"<{type(self).__name__} {self.path.name}: {self.n_frames} frames>"
