"""One run written as many files: one file per step (``dump.*.liggghts``, ``atoms.%d.dump``,
MercuryDPM's ``run.data.0001`` ...), read as one reader whose frames are those of every file;
and LAMMPS/LIGGGHTS per-processor files (a ``%`` in the dump name, replaced by the processor
number 0 .. P-1), whose pieces of one frame are read as one frame.

The files of a glob pattern (or a list) are put in natural order: the numbers in their names
compare as numbers, so ``dump.200`` comes before ``dump.1000``. The contact and wall files are
matched to the particle files in the same order, one for one.
"""

from __future__ import annotations

import glob
import re
from pathlib import Path

from ..errors import InputError
from .base import Reader

__all__ = ["expand", "MultiFileReader", "natural_key", "processor_files", "is_processor_pattern"]

_GLOB = re.compile(r"[*?\[]")


def is_processor_pattern(spec) -> bool:
    """A LAMMPS per-processor name (``atoms.%.dump``): a ``%`` and no file of that name."""
    return isinstance(spec, (str, Path)) and "%" in Path(spec).name and not Path(spec).exists()


def _proc_regex(name, star=r"\d+"):
    """A regex of a file name with ``%`` as the processor number (a group) and ``*`` as
    ``star``."""
    out = ""
    for ch in name:
        out += {"%": r"(\d+)", "*": star}.get(ch, re.escape(ch))
    return re.compile(out + "$")


def processor_files(pattern) -> list:
    """The files of a per-processor name in processor order, checked to be 0 .. P-1."""
    pattern = Path(pattern)
    if pattern.name.count("%") != 1:
        raise InputError(f"{pattern}: a per-processor dump name holds one '%' (LAMMPS replaces "
                         f"it with the processor number)")
    rx = _proc_regex(pattern.name)
    found = {}
    for f in glob.glob(str(pattern.parent / glob.escape(pattern.name).replace("%", "*"))):
        m = rx.match(Path(f).name)
        if m and Path(f).is_file():
            found[int(m.group(1))] = Path(f)
    if not found:
        raise InputError(f"{pattern}: no per-processor file matches this name (the '%' stands "
                         f"for the processor number 0, 1, ...)")
    missing = sorted(set(range(max(found) + 1)) - set(found))
    if missing:
        raise InputError(f"{pattern}: the file of processor {missing[0]} is missing (found "
                         f"{len(found)} files, processors up to {max(found)}); expected "
                         f"processors 0 .. P-1")
    return [found[k] for k in sorted(found)]


def _processor_groups(spec):
    """The per-step ``%`` names of a pattern with both ``*`` and ``%`` (``atoms.*.%.dump``)."""
    pattern = Path(spec)
    rx = _proc_regex(pattern.name, star=r".*?")
    names = set()
    for f in glob.glob(str(pattern.parent / pattern.name.replace("%", "*"))):
        m = rx.match(Path(f).name)
        if m:
            a, b = m.span(1)
            names.add(str(pattern.parent / (Path(f).name[:a] + "%" + Path(f).name[b:])))
    if not names:
        raise InputError(f"{spec}: no per-processor file matches this pattern")
    return [Path(n) for n in sorted(names, key=natural_key)]


def natural_key(path) -> list:
    """Sort key of a file name with its runs of digits compared as numbers."""
    parts = re.split(r"(\d+)", Path(path).name)
    return [int(p) if p.isdigit() else p for p in parts] + [str(path)]


def _same_run(files, what):
    """The files of one run differ only in their numbers (dump.500, dump.1000, ...)."""
    stem = [p for p in natural_key(files[0])[:-1] if isinstance(p, str)]
    for f in files[1:]:
        if [p for p in natural_key(f)[:-1] if isinstance(p, str)] != stem:
            raise InputError(f"{what}: {files[0].name} and {f.name} are not files of one run "
                             f"(their names should differ only in numbers, as dump.500 and "
                             f"dump.1000; contact and wall files go to contacts= and walls=, "
                             f"--contacts and --walls)")
    return files


def expand(spec, what="path"):
    """A list of files from a glob pattern, a list of names, or one name (a one-item list);
    ``None`` stays ``None``, other values (``walls="infer"``) pass through."""
    if spec is None or (isinstance(spec, str) and spec == "infer"):
        return spec
    if isinstance(spec, (list, tuple)):
        files = [Path(p) for p in spec]
        if not files:
            raise InputError(f"{what}: the list of files is empty")
        return _same_run(sorted(files, key=natural_key), what) if len(files) > 1 else files
    p = Path(spec)
    if is_processor_pattern(p) and _GLOB.search(p.name):
        return _processor_groups(p)       # one '%' name per step
    if p.exists() or not _GLOB.search(str(spec)):
        return [p]
    files = sorted((Path(f) for f in glob.glob(str(spec))), key=natural_key)
    files = [f for f in files if f.is_file()]
    if not files:
        raise InputError(f"{spec}: no file matches this pattern")
    return _same_run(files, what)


class MultiFileReader(Reader):
    """The frames of several readers (one per file, or per matched group of files) in order."""

    def __init__(self, readers, paths):
        self.readers = readers
        self.paths = paths
        self.path = Path(paths[0])
        self.contacts_path = readers[0].contacts_path
        self.walls_path = readers[0].walls_path
        self.options = {}
        self._n = None
        self.infer_walls = None
        self.format_name = type(readers[0]).format_name
        self._starts = None

    def _count_frames(self):
        starts, total = [], 0
        for r in self.readers:
            starts.append(total)
            total += len(r)
        self._starts = starts
        return total

    def _locate(self, k):
        if self._starts is None:
            self._count_frames()
        import bisect

        f = bisect.bisect_right(self._starts, k) - 1
        return self.readers[f], k - self._starts[f]

    def _read_frame(self, k):
        reader, local = self._locate(k)
        return reader._frame(local)

    def stream(self, frame=-1, chunk_rows=1_000_000):
        reader, local = self._locate(self._index(frame))
        return reader.stream(local, chunk_rows)

    def close(self):
        for r in self.readers:
            r.close()

    def __repr__(self):
        return (f"<MultiFileReader {self.format_name}: {len(self.paths)} files "
                f"{self.paths[0].name} .. {self.paths[-1].name}>")
