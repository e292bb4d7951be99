"""Reading and writing snapshots.

``read(path, format=None, contacts=None, walls=None, frame=-1, **options)`` returns one
:class:`~stressgrid.Snapshot`; ``open(...)`` returns a reader of every frame (``len``, indexing,
slicing, iteration). The format is resolved as: an explicit ``format=`` first, then the file's
content, then its extension; :func:`formats` lists what is known, and :func:`register_reader`
adds one (third parties may also use the ``stressgrid.readers`` entry-point group).
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from ..errors import InputError
from . import hdf5, lammps, liggghts, mercury, paraellip3d, table, yade, yade_vtk  # noqa: F401  (registers the built-in formats)
from ._compressed import plain_path
from ._series import MultiFileReader, expand, is_processor_pattern, processor_files
from ._registry import register_reader, registry, resolve
from .base import Frames, Reader
from .hdf5 import FrameWriter

__all__ = ["read", "open", "write", "formats", "register_reader", "Reader", "Frames",
           "FrameWriter", "format_specs", "format_of", "reader_options"]


def formats() -> dict:
    """Known formats: name -> description."""
    return {name: spec.description for name, spec in sorted(registry().items())}


def format_specs() -> dict:
    """Known formats: name -> ReaderSpec (``name``, ``cls``, ``extensions``, ``sniff``,
    ``description``)."""
    return dict(sorted(registry().items()))


def format_of(path, format=None):
    """The ReaderSpec that reads ``path`` (an explicit ``format=`` first, then the file's content,
    then its extension; a compressed file by its decompressed content)."""
    p = Path(path)
    return resolve(plain_path(p) if p.is_file() else p, format)


def reader_options(format) -> list:
    """The keyword options of a format's reader (a name, a ReaderSpec or a Reader class)."""
    from .base import accepted_options

    if isinstance(format, str):
        format = resolve(Path("."), format)
    return accepted_options(getattr(format, "cls", format))


def open(path, format=None, contacts=None, walls=None, **options) -> Reader:  # noqa: A001
    """A reader of every frame of a source.

    Parameters
    ----------
    path : str, Path, glob pattern or list of files
        The particle file (or the one file) of a run; several files, a ``*`` pattern or a
        LAMMPS/LIGGGHTS ``%`` (one file per processor) are read as one run. ``.gz``, ``.bz2``,
        ``.xz`` and ``.zst`` files are read as they are.
    format : str, optional
        A name of :func:`stressgrid.formats`; default: found from the content, then the
        extension.
    contacts, walls : path, optional
        The contact and wall-contact files of formats that keep them apart.
    **options
        The format's own options (:func:`stressgrid.io.reader_options`), e.g. ``units=`` for
        LAMMPS dumps written in other units than SI (``"cgs"``, ``"micro"``, ``"nano"``).

    Returns
    -------
    Reader
        ``len(reader)`` frames; ``reader[k]`` is a :class:`~stressgrid.Snapshot` in SI units
        (m, kg, s, N, Pa); a contact's force is the force on its particle i from j.

    ``walls="infer"`` with ``box=(lo, hi)`` (and ``faces=``) or ``planes=[(point, normal), ...]``
    reconstructs wall contacts from each particle's force balance (see
    :func:`stressgrid.infer_walls`).

    Examples
    --------
    >>> import stressgrid as sg
    >>> with sg.open("data/lammps_bed/bed.atoms.dump", contacts="data/lammps_bed/bed.pairs.dump",
    ...              walls="data/lammps_bed/bed.walls.dump") as frames:
    ...     len(frames), frames[-1].n_contacts
    (1, 1224)
    """
    if not isinstance(path, (str, PathLike, list, tuple)):
        from ..errors import ArgumentTypeError
        from ..geometry import show

        raise ArgumentTypeError(f"path: got {show(path)}, expected a file name (str or Path), "
                                f"a glob pattern or a list of files")
    files = expand(path)
    if len(files) > 1:          # one run written as many files
        return _open_many(files, format, contacts, walls, options)
    p = Path(files[0])
    if is_processor_pattern(p):
        # per-processor dumps: the format is that of processor 0's file (the reader checks
        # the files: every processor's, and a format that has them)
        first = p if format is not None else plain_path(processor_files(p)[0])
    else:
        if not p.exists():
            raise InputError(f"{p}: no such file")
        if p.is_dir():
            raise InputError(f"{p}: is a directory, expected a file")
        p = first = plain_path(p)       # a .gz/.bz2/.xz/.zst file: its decompressed copy
    infer = {k: options.pop(k) for k in ("planes", "box", "faces", "tolerance") if k in options}
    if infer and walls != "infer":
        raise InputError(f"{', '.join(infer)}: only used with walls='infer'")
    if walls == "infer" and not ("planes" in infer or "box" in infer):
        raise InputError("walls='infer' needs planes=[(point, normal), ...] or box=(lo, hi) "
                         "(CLI: --walls infer --box x0,y0,z0,x1,y1,z1)")
    spec = resolve(first, format)
    reader = spec.cls(p, contacts=contacts, walls=walls, **options)
    if walls == "infer":
        reader.infer_walls = infer
    return reader


def _files_of(spec, what):
    """A pattern or list of files (one per particle file), or any other value as it is."""
    if isinstance(spec, (str, PathLike, list, tuple)) and not (isinstance(spec, str)
                                                               and spec == "infer"):
        return expand(spec, what)
    return spec


def _open_many(files, format, contacts, walls, options):
    """One reader of a run written as many files (see :mod:`stressgrid.io._series`)."""
    groups = {"contacts": _files_of(contacts, "contacts"), "walls": _files_of(walls, "walls")}
    for what, other in groups.items():
        if isinstance(other, list) and len(other) != len(files):
            raise InputError(f"{what}: {len(other)} files for {len(files)} particle files "
                             f"({files[0].name} .. {files[-1].name}); expected one {what} file "
                             f"per particle file, matched in natural order")
    readers = []
    for k, f in enumerate(files):
        c, w = (groups[g][k] if isinstance(groups[g], list) else groups[g]
                for g in ("contacts", "walls"))
        readers.append(open(f, format=format, contacts=c, walls=w, **dict(options)))
    return MultiFileReader(readers, files)


def read(path, format=None, contacts=None, walls=None, frame=-1, **options):
    """Read one frame (by default the last) as a :class:`~stressgrid.Snapshot` in SI units.

    The arguments are :func:`stressgrid.open`'s, and ``frame`` (an index into the run's frames,
    negative from the end).

    Examples
    --------
    >>> import stressgrid as sg
    >>> snap = sg.read("data/lammps_bed/particles.csv", contacts="data/lammps_bed/contacts.csv",
    ...                walls="data/lammps_bed/walls.csv")
    >>> snap.n_particles
    600
    """
    reader = open(path, format=format, contacts=contacts, walls=walls, **options)
    with reader:
        return reader[frame]


def write(path, snapshots, overwrite=False):
    """Write one snapshot or a sequence of them to stressgrid's HDF5 format (SI units, one
    group per frame; docs/formats.md). An existing file is kept unless ``overwrite=True``."""
    return hdf5.write(path, snapshots, overwrite=overwrite)
