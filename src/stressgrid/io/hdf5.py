"""stressgrid's own HDF5 format (schema in docs/formats.md).

Layout::

    /                       attrs: format = "stressgrid", schema_version = 1, n_frames
    /frames/00000000/       attrs: time, step, gravity (3), periodic (3), domain_lo, domain_hi,
                                   walls (bool), source (JSON text)
        particles/<column>  one 1-D dataset per canonical column (chunked, gzip)
        contacts/<column>
        wall_contacts/<column>   (only when wall contacts were given)
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from ..errors import ArgumentTypeError, InputError, ReadError, display_name
from ..geometry import show
from ..output.files import check_target, publish, temporary_name
from ..snapshot import Snapshot
from ._registry import register_reader
from .base import Reader

SCHEMA_VERSION = 1
MAGIC = b"\x89HDF\r\n\x1a\n"


def _write_table(group, name, df):
    g = group.create_group(name)
    g.attrs["columns"] = json.dumps(list(df.columns))
    for col in df.columns:
        values = df[col].to_numpy()
        if values.dtype == object:
            values = values.astype(str).astype(h5py.string_dtype())
        kw = {"compression": "gzip", "shuffle": True, "chunks": True} if len(values) > 0 else {}
        g.create_dataset(col, data=values, **kw)


class FrameWriter:
    """Append snapshots, one frame each, to a new stressgrid HDF5 file.

    The file is written under a hidden temporary name beside ``path`` and published under
    ``path`` by :meth:`close` (atomically; an existing file is refused unless ``overwrite``, also
    when another process created it meanwhile). :meth:`abort` (and leaving a ``with`` block by an
    exception) discards it, so a failed write leaves nothing under the final name.

    Examples
    --------
    >>> import stressgrid as sg, tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.h5"
    >>> with sg.FrameWriter(path) as out:
    ...     out.append(sg.examples.two_spheres())
    ...     out.append(sg.examples.two_spheres())
    >>> len(sg.open(path))
    2
    """

    def __init__(self, path, overwrite=False):
        self.path = check_target(path, overwrite)
        self.overwrite = overwrite
        self.tmp = temporary_name(self.path)
        try:
            self.file = h5py.File(self.tmp, "w")
        except OSError as exc:
            raise InputError(f"{self.path}: cannot create the file ({exc})") from None
        self.file.attrs["format"] = "stressgrid"
        self.file.attrs["schema_version"] = SCHEMA_VERSION
        self.file.attrs["n_frames"] = 0
        self.frames = self.file.create_group("frames")
        self.n = 0

    def append(self, snap):
        if not isinstance(snap, Snapshot):
            raise ArgumentTypeError(f"snapshots: got {show(snap)}, expected a stressgrid "
                                    f"Snapshot (or a list of them)")
        g = self.frames.create_group(f"{self.n:08d}")
        meta = dict(snap.meta)
        g.attrs["gravity"] = snap.gravity
        g.attrs["periodic"] = np.asarray(meta.get("periodic", (False,) * 3), dtype=bool)
        if meta.get("domain") is not None:
            g.attrs["domain_lo"], g.attrs["domain_hi"] = meta["domain"]
        for key in ("time", "step"):
            if meta.get(key) is not None:
                g.attrs[key] = meta[key]
        g.attrs["walls"] = bool(meta.get("walls", False))
        g.attrs["source"] = json.dumps(meta.get("source", {}), default=str)
        _write_table(g, "particles", snap.particles)
        _write_table(g, "contacts", snap.contacts)
        if snap.has_wall_contacts:
            _write_table(g, "wall_contacts", snap.wall_contacts)
        self.n += 1
        self.file.attrs["n_frames"] = self.n
        self.file.flush()

    def close(self):
        """Close the file and publish it under its final name (the frames appended so far)."""
        if self.file is not None:
            self.file.close()
            self.file = None
            publish(self.tmp, self.path, self.overwrite)

    def abort(self):
        """Close and discard the file: nothing appears under the final name."""
        if self.file is not None:
            self.file.close()
            self.file = None
            self.tmp.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


def write(path, snapshots, overwrite=False):
    if isinstance(snapshots, Snapshot):
        snapshots = [snapshots]
    elif isinstance(snapshots, (str, bytes)) or not hasattr(snapshots, "__iter__"):
        raise ArgumentTypeError(f"snapshots: got {show(snapshots)}, expected a Snapshot or a "
                                f"list of them")
    with FrameWriter(path, overwrite=overwrite) as out:
        for snap in snapshots:
            out.append(snap)
    return Path(path)


def _read_table(path, group):
    """One table of a frame; anything missing or malformed is a ReadError naming the object."""
    where = group.name
    if "columns" not in group.attrs:
        raise ReadError(path, f"{where}: attribute 'columns' is missing",
                        expected="a JSON list of the table's column names")
    try:
        cols = json.loads(group.attrs["columns"])
    except (TypeError, ValueError):
        raise ReadError(path, f"{where}: attribute 'columns' is not JSON",
                        expected="a JSON list of column names") from None
    if not isinstance(cols, list) or not all(isinstance(c, str) for c in cols):
        raise ReadError(path, f"{where}: attribute 'columns' is {cols!r}",
                        expected="a JSON list of column names")
    out = {}
    for c in cols:
        if c not in group or not isinstance(group[c], h5py.Dataset):
            raise ReadError(path, f"{where}/{c}: dataset is missing",
                            expected=f"one dataset per column of {where}")
        data = group[c][()]
        if np.ndim(data) != 1:
            raise ReadError(path, f"{where}/{c}: has shape {np.shape(data)}",
                            expected="a 1-D dataset")
        if data.dtype.kind in "OS":
            data = np.asarray([v.decode() if isinstance(v, bytes) else v for v in data],
                              dtype=object)
        out[c] = data
    return out


def _group(path, parent, name):
    if name not in parent or not isinstance(parent[name], h5py.Group):
        raise ReadError(path, f"{parent.name.rstrip('/')}/{name}: group is missing",
                        expected="stressgrid's frame layout (docs/formats.md)")
    return parent[name]


def _attr(path, group, name, size=None):
    if name not in group.attrs:
        raise ReadError(path, f"{group.name}: attribute '{name}' is missing",
                        expected="stressgrid's frame layout (docs/formats.md)")
    value = np.asarray(group.attrs[name])
    if size is not None and value.shape != (size,):
        raise ReadError(path, f"{group.name}: attribute '{name}' has shape {value.shape}",
                        expected=f"{size} values")
    return value


@register_reader("h5", extensions=(".h5", ".hdf5"), sniff=lambda head, path: head[:8] == MAGIC,
                 description="stressgrid's own HDF5 (one or many frames; docs/formats.md)")
class H5Reader(Reader):
    """stressgrid's own HDF5 format."""

    def __init__(self, path, contacts=None, walls=None, **options):
        if contacts is not None or walls is not None:
            raise InputError(f"{path}: a stressgrid HDF5 file holds its own contacts and walls; "
                             f"do not pass contacts= or walls=")
        super().__init__(path, **options)
        try:
            f = h5py.File(self.path, "r")
        except OSError as exc:
            raise ReadError(self.path, f"not a readable HDF5 file ({exc})") from None
        with f:
            if f.attrs.get("format") != "stressgrid" or "frames" not in f:
                raise ReadError(self.path, "an HDF5 file but not stressgrid's format",
                                expected="attribute format='stressgrid' and a /frames group")
            version = int(f.attrs.get("schema_version", 0))
            if version > SCHEMA_VERSION:
                raise ReadError(self.path, f"schema version {version} is newer than this "
                                           f"stressgrid reads ({SCHEMA_VERSION})")
            if not isinstance(f["frames"], h5py.Group):
                raise ReadError(self.path, "/frames is not a group",
                                expected="stressgrid's layout (docs/formats.md)")
            self._names = sorted(f["frames"])
        if not self._names:
            raise ReadError(self.path, "holds no frames")

    def _count_frames(self):
        return len(self._names)

    def _read_frame(self, k):
        name = self._names[k]
        try:
            f = h5py.File(self.path, "r")
        except OSError as exc:
            raise ReadError(self.path, f"not a readable HDF5 file ({exc})") from None
        try:
            with f:
                g = _group(self.path, f["frames"], name)
                try:
                    written_from = json.loads(g.attrs.get("source", "{}"))
                except (TypeError, ValueError):
                    written_from = {}
                meta = {"periodic": tuple(bool(b) for b in _attr(self.path, g, "periodic", 3)),
                        "walls": bool(g.attrs.get("walls", False)),
                        "source": {"format": "h5", "files": [display_name(self.path)], "frame": k,
                                   "written_from": written_from}}
                if "domain_lo" in g.attrs:
                    meta["domain"] = (_attr(self.path, g, "domain_lo", 3),
                                      _attr(self.path, g, "domain_hi", 3))
                for key in ("time", "step"):
                    if key in g.attrs:
                        meta[key] = np.asarray(g.attrs[key]).item()
                particles = _read_table(self.path, _group(self.path, g, "particles"))
                cts = _read_table(self.path, _group(self.path, g, "contacts"))
                wcs = _read_table(self.path, g["wall_contacts"]) if "wall_contacts" in g \
                    else None
                gravity = _attr(self.path, g, "gravity", 3)
        except (OSError, KeyError, RuntimeError) as exc:     # damaged inside: h5py's own errors
            raise ReadError(self.path, f"frame {name}: damaged HDF5 data "
                                       f"({str(exc).splitlines()[0]})") from None
        return self._snapshot(particles, cts, wcs, f" frame {name}", gravity=gravity, **meta)
