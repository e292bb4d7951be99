"""LAMMPS: ``dump custom`` atoms + ``dump local`` of ``compute pair/local`` (granular extras)
with ``compute property/local patom1 patom2``, and ``fix wall/gran ... contacts`` per-atom arrays.

Conventions (LAMMPS docs of compute pair/local; checked on data/lammps_bed): ``fx fy fz`` of pair/local is the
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

import numpy as np

from ..errors import InputError, ReadError, display_name
from ..geometry import min_image
from ..units import UNIT_STYLES
from ._common import (COMPUTE_COLUMN, FIX_COLUMN, int_column, match_rows, sphere_contact_points,
                      unique_ids)
from ._common import unit_dims as _dims
from ._dumps import atoms_table, contact_stream, open_dumps, sniff_dump
from ._script import commands, gravity as script_gravity
from ._registry import register_reader
from .base import Reader

__all__ = ["LammpsReader", "UNIT_STYLES", "atoms_table", "parse_computes"]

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
    for n in names:
        m = COMPUTE_COLUMN.match(n)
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
        pat = FIX_COLUMN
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
