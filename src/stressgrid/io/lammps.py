"""LAMMPS: ``dump custom`` atoms + ``dump local`` of ``compute pair/local`` (granular extras)
with ``compute property/local patom1 patom2``, and ``fix wall/gran ... contacts`` per-atom arrays.

Conventions (FORMATS.md §3.2, checked on data/lammps_bed): ``fx fy fz`` of pair/local is the
normal force on atom I (``patom1``) from J, ``p1 p2 p3`` the tangential force on I, ``dx dy dz``
(and ``p10..p12``) are ``x_I - x_J``; the total force on I is their sum. Contact points are not
dumped: for spheres they are rebuilt as ``x_I + (r_I - overlap/2) n`` with ``n`` from I to J
(minimum image on periodic axes). An atom's ``fx fy fz`` is its total force (gravity and walls
included), so ``a = f / m`` gives the data accelerations; ``tqx tqy tqz`` give ``dw = tq / I``.
A wall fix's per-atom array is ``flag, force on the atom (3), contact point on the wall (3),
radius``.

Per-processor dumps: a ``%`` in a dump name stands for the processor number, 0 .. P-1, as in
LAMMPS's ``dump`` command. Each processor's file holds its own atoms (or contact rows) of every
frame, with the same timesteps and box. ``sg.open("atoms.%.dump", contacts="pairs.%.dump")``
reads the pieces of each frame as one frame (checked on tests/data/lammps_peer, 2 processes).
"""

from __future__ import annotations

import dataclasses
import re
import weakref
from pathlib import Path

import numpy as np

from ..geometry import min_image
from ..errors import InputError, ReadError, display_name
from ..snapshot import check_range
from ..units import UNIT_STYLES, dimensions
from . import _text
from ._common import int_column, unique_ids
from ._script import commands, gravity as script_gravity
from ._registry import register_reader
from .base import Reader

__all__ = ["LammpsReader", "UNIT_STYLES", "atoms_table", "parse_computes"]

def _dims(style):
    if isinstance(style, dict):
        return style
    if style not in UNIT_STYLES:
        raise InputError(f"units: got {style!r}, expected one of {', '.join(UNIT_STYLES)} "
                         f"(LAMMPS unit styles)")
    return dimensions(style)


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


_LOCAL_STYLES = ("pair/local", "property/local", "pair/gran/local", "wall/gran/local")


def parse_computes(script) -> dict:
    """``{compute ID: (style, [keywords])}`` for the local computes of a LAMMPS/LIGGGHTS input
    (``include`` files followed, ``${var}`` substituted; a compute with no keyword has an empty
    list, which LIGGGHTS reads as its default set)."""
    out = {}
    for _, _, w in commands(script):
        if len(w) >= 4 and w[0] == "compute" and w[3] in _LOCAL_STYLES:
            kws = []
            for word in w[4:]:
                if word in ("cutoff", "radius", "type"):
                    break
                kws.append(word)
            out[w[1]] = (w[3], kws)
    return out


def expand_names(names, computes, path):
    """Map ``c_ID[k]`` header names to the compute's keyword names."""
    out = []
    pat = re.compile(r"^c_([^\[]+)\[(\d+)\]$")
    for n in names:
        m = pat.match(n)
        if not m:
            out.append(n)
            continue
        cid, k = m.group(1), int(m.group(2))
        if cid not in computes:
            raise ReadError(path, f"column '{n}' comes from compute '{cid}', whose keywords "
                                  f"are unknown", line=None,
                            expected="--computes '" + cid + ":dist,dx,...' or --script "
                                     "in.script naming that compute (Python: computes= or "
                                     "input=)")
        style, kws = computes[cid]
        if style in ("pair/gran/local", "wall/gran/local"):
            raise ReadError(path, f"column '{n}' comes from a LIGGGHTS compute {style}",
                            expected="format='liggghts' (CLI --format liggghts)")
        if k > len(kws):
            raise ReadError(path, f"column '{n}' is past the {len(kws)} keywords of compute "
                                  f"'{cid}' ({' '.join(kws)})")
        out.append(kws[k - 1])
    return out


def normalise_computes(computes, script):
    got = {}
    if script is not None:
        got.update(parse_computes(script))
    for cid, spec in (computes or {}).items():
        if isinstance(spec, str):
            words = spec.split()
            style, kws = (words[0], words[1:]) if "/" in words[0] else ("pair/local", words)
        else:
            style, kws = "pair/local", list(spec)
        got[cid] = (style, kws)
    return got


class _Dump:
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
    reader.atoms = _Dump(reader.path)
    reader.pairs = _Dump(reader.contacts_path) if reader.contacts_path else None
    reader.wall_dump = _Dump(reader.walls_path) if reader.walls_path else None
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
            yield Block(b, part.ci, part.cj, part.cpoint, part.cforce, part.normal)

    n = 0
    if reader.pairs is not None:
        n = header().n
    return FrameStream(snap, chunks, f"{reader.path.name} frame {k}", n_contacts=n,
                       split=byte_split if reader.pairs is not None and split else None)


def sphere_contact_points(x, radius, ri, rj, branch_ij, dist=None):
    """Contact points ``x_i + (r_i - overlap/2) n`` of sphere pairs, with ``branch_ij`` the
    vector from i to j (minimum image), the unit normal and the overlap."""
    d = np.linalg.norm(branch_ij, axis=1) if dist is None else dist
    safe = np.where(d > 0, d, 1.0)
    n = branch_ij / safe[:, None]
    overlap = radius[ri] + radius[rj] - d
    c = x[ri] + (radius[ri] - 0.5 * overlap)[:, None] * n
    return c, n, overlap


_ID_INDEX = {}          # one entry: the id array of the frame being read -> its sort


def _id_index(ids):
    """``(order, sorted_ids)`` of an atoms frame's ids, kept while that array lives, so the
    chunks of a streamed frame do not sort the ids again."""
    hit = _ID_INDEX.get(id(ids))
    if hit is not None and hit[0]() is ids:
        return hit[1], hit[2]
    order = np.argsort(ids, kind="stable")
    _ID_INDEX.clear()
    _ID_INDEX[id(ids)] = (weakref.ref(ids), order, ids[order])
    return order, ids[order]


def match_rows(ids, wanted, path, what, line=None, first_line=None):
    """Row of each wanted id in ``ids`` (unique; a ReadError names the first unknown one, at
    ``line``, or at line ``first_line + row`` when the rows start there)."""
    if len(ids) == 0 and len(wanted):
        raise ReadError(path, f"{what} rows name atoms, but the atoms frame has none",
                        line=line, expected="atom ids present in the atoms dump of the same "
                                            "timestep")
    if len(wanted) == 0:
        return np.zeros(0, np.int64)
    order, srt = _id_index(ids)
    if srt[-1] - srt[0] == len(srt) - 1:
        # contiguous ids (1..n in some order): a row is an offset, no search
        pos = wanted - srt[0]
        ok = (pos >= 0) & (pos < len(srt))
        pos = np.where(ok, pos, 0)
    else:
        pos = np.minimum(np.searchsorted(srt, wanted), len(ids) - 1)
        ok = srt[pos] == wanted
    if not np.all(ok):
        r = int(np.flatnonzero(~ok)[0])
        raise ReadError(path, f"{what} row {r + 1} names atom {int(wanted[r])}, which is not in "
                              f"the atoms frame",
                        line=line if first_line is None else first_line + r,
                        expected="atom ids present in the atoms dump of the same timestep")
    return order[pos]


@register_reader("lammps", extensions=(".dump", ".lammpstrj"), sniff=sniff_dump,
                 description="LAMMPS dump custom atoms (+ contacts=: dump local of compute "
                             "pair/local + property/local patom1 patom2; walls=: dump custom of "
                             "fix wall/gran contacts arrays)")
class LammpsReader(Reader):
    """LAMMPS dumps: atoms, pair/local contacts and fix wall/gran contact arrays."""

    reads_processor_files = True

    def __init__(self, path, contacts=None, walls=None, units="si", computes=None, input=None,
                 normal_only=False, wall_point="lever_arm", gravity=None, **options):
        super().__init__(path, contacts, walls, **options)
        if wall_point not in ("lever_arm", "plane"):
            raise InputError(f"wall_point: got {wall_point!r}, expected 'lever_arm' or 'plane'")
        self.units = units
        _dims(units)
        self.computes = normalise_computes(computes, input)
        self.normal_only = normal_only
        self.wall_point = wall_point
        if gravity is None:
            # the input script's fix gravity (a script without one: a run without gravity);
            # without a script, -z at 9.81 m/s^2
            gravity = (0.0, 0.0, -9.81)
            if input is not None:
                g = script_gravity(commands(input), "gravity= (CLI --gravity)")
                u = _dims(units)
                scale = u["length"] / u["time"] ** 2
                gravity = (0.0, 0.0, 0.0) if g is None else tuple(v * scale for v in g)
        self.gravity = gravity
        open_dumps(self, "contact", "wall")

    def _count_frames(self):
        return len(self.atoms)

    def _read_frame(self, k):
        return self._build(k)

    def stream(self, frame=-1, chunk_rows=1_000_000):
        """Frame ``frame`` with its contact dump parsed piece by piece (see
        :class:`stressgrid.io.FrameStream`): memory holds the atoms and one chunk of contacts."""
        from .base import _chunk_rows

        if self.infer_walls is not None or (self.pairs is not None and self.pairs.merged):
            # walls inferred from whole frames; per-processor pieces merged into whole frames
            return super().stream(frame, chunk_rows)
        return self._build(self._index(frame), stream_rows=_chunk_rows(chunk_rows))

    def _build(self, k, stream_rows=None):
        af = self.atoms.frame(k)
        if af.kind != "ATOMS":
            raise ReadError(self.path, "is a dump local (ENTRIES), not an atoms dump",
                            expected="the dump custom file first, contacts= the local one")
        particles, meta = atoms_table(af, self.path, self.units)
        u = _dims(self.units)
        ids = unique_ids(int_column(particles["id"], self.path, "id"), self.path)
        x = np.column_stack([particles[c] for c in "xyz"])
        radius = particles["radius"]
        period = np.where(meta["periodic"], meta["domain"][1] - meta["domain"][0], 0.0)
        contacts = None
        self._separated = 0
        if self.pairs is not None and stream_rows is None:
            contacts = self._contacts(k, af, ids, x, radius, period, u)
        walls = None
        if self.wall_dump is not None:
            walls = self._walls(k, af, ids, x, radius, u)
        meta["source"] = {"format": "lammps", "files": [display_name(f) for f in (
            self.path, self.contacts_path, self.walls_path) if f is not None],
            "frame": k, "contact_points": "rebuilt from radii (spheres)",
            "units": self.units if isinstance(self.units, str) else None}
        if self._separated:
            # neighbour pairs without force or overlap (a pair/local without 'cutoff radius')
            meta["source"]["separated_pairs_dropped"] = self._separated
        if self.wall_dump is not None:
            meta["walls"] = True
        snap = self._snapshot(particles, contacts, walls, f" (timestep {af.step})",
                              gravity=self.gravity, **meta)
        if stream_rows is None:
            return snap
        # rows without force or overlap are dropped (see _contacts), so the blocks of a split
        # over ranks are counted in kept rows: every rank reads the file (split=False)
        return contact_stream(self, k, snap, stream_rows, lambda pf, row0: self._contacts(
            k, af, ids, x, radius, period, u, pf=pf), split=False)

    def _contacts(self, k, af, ids, x, radius, period, u, pf=None):
        pf = self.pairs.frame(k) if pf is None else pf
        path = self.pairs.path
        if pf.step != af.step:
            raise ReadError(path, f"frame {k} is timestep {pf.step} but the atoms frame is "
                                  f"timestep {af.step}", expected="the same timesteps in both")
        names = expand_names(pf.names, self.computes, path)
        col = {n: pf.data[:, j] for j, n in enumerate(names)}
        for need in ("patom1", "patom2"):
            if need not in col:
                raise ReadError(path, f"no '{need}' column", line=None,
                                expected="compute property/local patom1 patom2 in the dump")
        for need in ("fx", "fy", "fz"):
            if need not in col:
                raise ReadError(path, f"no '{need}' column (the normal force)",
                                expected="compute pair/local ... fx fy fz ...")
        fn = np.column_stack([col[c] for c in ("fx", "fy", "fz")]) * u["force"]
        if all(p in col for p in ("p1", "p2", "p3")):
            ft = np.column_stack([col[c] for c in ("p1", "p2", "p3")]) * u["force"]
        elif self.normal_only:
            ft = np.zeros_like(fn)
        else:
            raise ReadError(path, "no tangential force columns p1 p2 p3, so the total contact "
                                  "force is unknown",
                            expected="compute pair/local ... fx fy fz p1 p2 p3 (or, for "
                                     "frictionless contacts, normal_only=True in Python)")
        i_ids = int_column(col["patom1"], path, "patom1", what="an atom id in")
        j_ids = int_column(col["patom2"], path, "patom2", what="an atom id in")
        ri = match_rows(ids, i_ids, path, "contact")
        rj = match_rows(ids, j_ids, path, "contact")
        if all(c in col for c in ("dx", "dy", "dz")):
            branch = -np.column_stack([col[c] for c in ("dx", "dy", "dz")]) * u["length"]
        else:
            branch = x[rj] - x[ri]
        if period.any():
            branch = min_image(branch, period)
        c, n, overlap = sphere_contact_points(x, radius, ri, rj, branch)
        f = fn + ft
        # compute pair/local lists every neighbour pair within the force cutoff unless it has
        # the 'cutoff radius' keyword: a pair with no force and no overlap is not a contact
        apart = ~np.any(fn != 0, axis=1) & ~np.any(ft != 0, axis=1) & (overlap <= 0)
        keep = ~apart
        out = {"i": i_ids, "j": j_ids, "cx": c[:, 0], "cy": c[:, 1], "cz": c[:, 2],
               "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2], "overlap": overlap,
               "nx": n[:, 0], "ny": n[:, 1], "nz": n[:, 2]}
        if apart.any():
            out = {key: v[keep] for key, v in out.items()}
        self._separated = getattr(self, "_separated", 0) + int(apart.sum())
        return out

    def _walls(self, k, af, ids, x, radius, u):
        wf = self.wall_dump.frame(k)
        path = self.wall_dump.path
        if wf.step != af.step:
            raise ReadError(path, f"frame {k} is timestep {wf.step} but the atoms frame is "
                                  f"timestep {af.step}", expected="the same timesteps in both")
        if "id" not in wf.names:
            raise ReadError(path, "the wall dump has no 'id' column",
                            expected="dump custom ... id f_WALL[1] ... f_WALL[8]")
        pat = re.compile(r"^f_([^\[]+)\[(\d+)\]$")
        fixes = {}
        for j, n in enumerate(wf.names):
            m = pat.match(n)
            if m:
                fixes.setdefault(m.group(1), {})[int(m.group(2))] = j
        if not fixes:
            raise ReadError(path, "no f_ID[k] columns of a fix wall/gran contacts array",
                            expected="f_WALL[1] ... f_WALL[8]")
        wid = int_column(wf.column("id"), path, "id", what="an atom id in")
        rows = match_rows(ids, wid, path, "wall")
        parts = []
        for name, cols in fixes.items():
            missing = [c for c in range(1, 8) if c not in cols]
            if missing:
                raise ReadError(path, f"wall fix '{name}' lacks column f_{name}[{missing[0]}]",
                                expected=f"f_{name}[1] ... f_{name}[8]")
            flag = wf.data[:, cols[1]]
            hit = np.flatnonzero(flag > 0)
            f = wf.data[hit][:, [cols[2], cols[3], cols[4]]] * u["force"]
            point = wf.data[hit][:, [cols[5], cols[6], cols[7]]] * u["length"]
            pr = rows[hit]
            if self.wall_point == "lever_arm":
                d = point - x[pr]
                dist = np.linalg.norm(d, axis=1)
                point = x[pr] + d * (radius[pr] / np.where(dist > 0, dist, 1.0))[:, None]
            parts.append((wid[hit], np.full(len(hit), name, dtype=object), point, f))
        wi = np.concatenate([p[0] for p in parts])
        label = np.concatenate([p[1] for p in parts])
        point = np.concatenate([p[2] for p in parts])
        f = np.concatenate([p[3] for p in parts])
        return {"i": wi, "wall": label, "cx": point[:, 0], "cy": point[:, 1], "cz": point[:, 2],
                "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]}
