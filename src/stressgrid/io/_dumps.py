"""LAMMPS-style text dumps, shared by the LAMMPS and LIGGGHTS readers: the atoms table of a
``dump custom`` frame, the frame index of a dump (or of one per processor), and a frame whose
contact dump is parsed piece by piece."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..errors import InputError, ReadError
from ..snapshot import check_range
from . import _text
from ._common import unit_dims as _dims

__all__ = ["sniff_dump", "atoms_table", "Dump", "open_dumps", "contact_stream"]


def sniff_dump(head: bytes, path) -> bool:
    return head.lstrip().startswith(b"ITEM:")


def atoms_table(frame, path, units="si"):
    """Canonical particle columns from a ``dump custom`` frame (LAMMPS or LIGGGHTS)."""
    u = _dims(units)
    names = frame.names
    col = {n: frame.data[:, k] for k, n in enumerate(names)}
    if "id" not in col:
        raise ReadError(path, "the atoms dump has no 'id' column", line=None,
                        expected="dump custom ... id ...")
    out = {"id": col["id"]}
    span = frame.hi - frame.lo
    for a, c in enumerate("xyz"):
        for name, kind in ((c, "x"), (c + "u", "x"), (c + "s", "s"), (c + "su", "s")):
            if name in col:
                out[c] = (col[name] if kind == "x" else frame.lo[a] + col[name] * span[a]) \
                    * u["length"]
                break
        else:
            raise ReadError(path, f"the atoms dump has no position column for {c}",
                            expected=f"{c}, {c}u, {c}s or {c}su")
    for c in "xyz":
        if "v" + c in col:
            out["v" + c] = col["v" + c] * u["velocity"]
    if "radius" in col:
        radius = col["radius"] * u["length"]
    elif "diameter" in col:
        radius = 0.5 * col["diameter"] * u["length"]
    else:
        raise ReadError(path, "the atoms dump has no 'radius' or 'diameter' column",
                        expected="dump custom ... radius ...")
    out["radius"] = radius
    if "mass" in col:
        out["mass"] = col["mass"] * u["mass"]
    elif "density" in col:
        out["density"] = col["density"] * u["density"]
    else:
        raise ReadError(path, "the atoms dump has no 'mass' or 'density' column",
                        expected="dump custom ... mass ...")
    mass = out["mass"] if "mass" in out else out["density"] * 4 / 3 * np.pi * radius ** 3
    inertia = 0.4 * mass * radius ** 2
    if "omegax" in col:
        for c in "xyz":
            out["w" + c] = col["omega" + c] * u["angvel"]
    elif "angmomx" in col:
        for c in "xyz":
            out["w" + c] = col["angmom" + c] * u["angmom"] / inertia
    if "fx" in col:   # total force, gravity and walls included: a = f / m
        for c in "xyz":
            f = col["f" + c] * u["force"]
            check_range(f, path, "f" + c)
            out["a" + c] = f / mass
    if "tqx" in col:  # total torque on a sphere: dw = tq / I
        for c in "xyz":
            out["dw" + c] = col["tq" + c] * u["torque"] / inertia
    periodic = tuple(b == "pp" for b in frame.boundary)
    meta = {"step": frame.step, "domain": (frame.lo * u["length"], frame.hi * u["length"]),
            "periodic": periodic}
    if frame.time is not None:
        meta["time"] = frame.time * u["time"]
    return out, meta


class Dump:
    """A text dump with its frame index; for a per-processor name (``atoms.%.dump``), the files
    of every processor, whose pieces of frame k are read as one frame (``merged``)."""

    def __init__(self, path):
        from ._compressed import plain_path
        from ._series import is_processor_pattern, processor_files

        self.path = Path(path)
        self.merged = is_processor_pattern(self.path)
        self.parts = [plain_path(f) for f in processor_files(self.path)] if self.merged \
            else [self.path]
        self.indexes = [_text.index_frames(f) for f in self.parts]
        self.index = self.indexes[0]
        for f, ix in zip(self.parts[1:], self.indexes[1:]):
            if len(ix[0]) != len(self.index[0]):
                raise ReadError(f, f"has {len(ix[0])} frames but {self.parts[0].name} has "
                                   f"{len(self.index[0])}", expected="the same frames in the "
                                                                    "file of every processor")

    def __len__(self):
        return len(self.index[0])

    def frame(self, k):
        first = _text.read_dump_frame(self.parts[0], self.index, k)
        if not self.merged:
            return first
        pieces = [first]
        for f, ix in zip(self.parts[1:], self.indexes[1:]):
            piece = _text.read_dump_frame(f, ix, k)
            if (piece.step, piece.kind, piece.names) != (first.step, first.kind, first.names):
                raise ReadError(f, f"frame {k} is timestep {piece.step} with columns "
                                   f"{' '.join(piece.names)}, but processor 0's is timestep "
                                   f"{first.step} with {' '.join(first.names)}",
                                expected="the same timestep and columns in every processor's "
                                         "file")
            pieces.append(piece)
        data = np.concatenate([q.data for q in pieces])
        return dataclasses.replace(first, n=len(data), data=data)


def open_dumps(reader, contact_label, wall_label):
    """Index a reader's atoms, contact and wall dumps (``reader.atoms``, ``.pairs``,
    ``.wall_dump``) and check that they hold the same number of frames."""
    reader.atoms = Dump(reader.path)
    reader.pairs = Dump(reader.contacts_path) if reader.contacts_path else None
    reader.wall_dump = Dump(reader.walls_path) if reader.walls_path else None
    for other, what in ((reader.pairs, contact_label), (reader.wall_dump, wall_label)):
        if other is not None and len(other) != len(reader.atoms):
            raise ReadError(other.path, f"has {len(other)} frames but the atoms dump "
                                        f"{reader.path.name} has {len(reader.atoms)}",
                            expected=f"one {what} frame per atoms frame")


def contact_stream(reader, k, snap, rows, contacts_of, split=True):
    """Frame k as a FrameStream whose contacts are parsed from ``reader.pairs`` piece by piece:
    ``contacts_of(piece, first_row)`` turns each piece (a DumpFrame) into a contact table,
    which is validated against ``snap``'s particles. Split over MPI ranks, each rank reads only
    the bytes of its own blocks of rows."""
    from ..blocks import BLOCK_ROWS, Block, n_blocks, share
    from ..stream import FrameStream

    def header():
        return _text.read_dump_frame(reader.pairs.path, reader.pairs.index, k, chunk_rows=rows)

    def validated(pf, first):
        table = contacts_of(pf, first)
        try:
            return snap.with_contacts(table)
        except InputError as exc:
            raise InputError(f"{reader.pairs.path} (timestep {pf.step}, the chunk from row "
                             f"{first + 1}): {exc}") from None

    def chunks():
        if reader.pairs is None:
            return
        first = 0
        for pf in header().chunks():
            yield validated(pf, first)
            first += pf.n

    def byte_split(comm):
        head = header()
        begin, end, _ = head.region
        size = BLOCK_ROWS
        offsets = _text.block_offsets(reader.pairs.path, begin, end, head.n, size, comm)
        for b in share(n_blocks(head.n, size), comm.Get_rank(), comm.Get_size()):
            row0 = b * size
            count = min(size, head.n - row0)
            part = validated(head.rows(offsets[b], offsets[b + 1], row0, count), row0)
            yield Block(b, part.contact_i, part.contact_j, part.contact_point, part.contact_force,
                        part.normal)

    n = 0
    if reader.pairs is not None:
        n = header().n
    return FrameStream(snap, chunks, f"{reader.path.name} frame {k}", n_contacts=n,
                       split=byte_split if reader.pairs is not None and split else None)
