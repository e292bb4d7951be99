"""LIGGGHTS: ``dump custom`` atoms + ``dump local`` of ``compute pair/gran/local`` (contacts)
and of ``compute wall/gran/local`` (mesh-wall contacts).

Usage::

    sg.read("bed.atoms.dump", format="liggghts", contacts="bed.pairs.dump",
            walls="bed.walls.dump", input="in.bed")
    sg.read(..., keywords="pos vel id force", wall_keywords="pos id force delta")

The atoms dump is read exactly as LAMMPS's (:func:`stressgrid.io.lammps.atoms_table`):
``fx fy fz`` is the total force (gravity and walls included), so ``a = f / m``.

**Opaque columns.** ``dump local`` headers name the columns ``c_ID[k]``. They are mapped with
the compute's keyword list, given as ``keywords=`` (contacts) / ``wall_keywords=`` (walls) -- a
string, a list, or a dict ``{compute ID: keywords}`` -- or read from the input script
(``input=``: its ``compute ID group pair/gran/local kw ...`` / ``wall/gran/local`` lines). The
columns are written in the code's block order, whatever order the keywords were listed in
(LIGGGHTS 3.8 ``src/compute_pair_gran_local.cpp``): ``pos`` (6), ``vel`` (6),
``id`` (3), ``force`` (3), ``force_normal`` (3), ``force_tangential`` (3), ``torque`` (3),
``torque_normal`` (3), ``torque_tangential`` (3), ``history`` (the contact model's count,
inferred from the highest ``c_ID[k]`` dumped), ``contactArea`` (1), ``delta`` (1),
``contactPoint`` (3), ``ms_id`` (2), and ``heatFlux`` (1) in the last column. A compute without
keywords has the default set ``pos vel id force torque history contactArea``.

**Pair rows** (checked on data/liggghts_bed, LIGGGHTS 3.8.0): ``pos`` = x_i, x_j (remapped
into the box), ``id`` = id_i, id_j, periodic flag; ``force`` = the total contact force on
id_i from id_j (a per-particle force balance with ``fx fy fz`` closes to 1e-14 of a weight);
``force_normal + force_tangential = force``; ``torque`` = (c - x_i) x force, undivided (the doc
says "divided by the particle radius/diameter"; the file says otherwise); ``delta`` =
r_i + r_j - |x_i - x_j|; ``contactPoint`` = (x_i r_j + x_j r_i)/(r_i + r_j). Contact points are
taken from ``contactPoint`` when dumped (re-imaged next to x_i), else rebuilt for spheres as
``x_i + (r_i - overlap/2) n``. Branch vectors come from the atoms dump, by minimum image on
periodic axes (the ``pos`` columns are remapped into the box and lose the image).

**Wall rows**: ``pos`` = contact point on the wall (3) + particle position (3); ``vel`` = wall
velocity + particle velocity; ``id`` = mesh ID (the mesh's place in ``fix wall/gran ... meshes``,
from 0), triangle ID, particle ID; ``force`` = the force on the particle from the wall;
``delta`` = the overlap; ``contactPoint`` is not filled for wall rows by LIGGGHTS and is ignored.
The wall contact's ``wall`` label is the mesh ID. ``wall_point="surface"`` (default) uses the
dumped point on the wall (distance r - delta from the centre); ``wall_point="lever_arm"`` moves
it to r - delta/2 along the same line, the arm LIGGGHTS's own wall torque uses.

**Primitive walls** (``fix ID all wall/gran ... primitive type T xplane|yplane|zplane V`` or
``x|y|zcylinder R C1 C2``, checked on tests/data/liggghts_primitive, LIGGGHTS 3.8.0): with
``store_force yes`` the fix keeps the force on each particle from that wall, summed over its
contacts, as the per-atom array ``force_ID`` (3 columns), dumped as ``f_force_ID[1..3]`` with
the atoms. With the input script (``input=``, which gives each wall's shape), a particle with a
non-zero wall force gets one wall contact: that force, at the nearest point of the plane or
cylinder surface (``wall_point="surface"``) or at r - delta/2 from the centre towards it
(``"lever_arm"``). Labels follow the mesh IDs, in script order. ``store_force_contact`` is not
dumpable in LIGGGHTS (``Dump custom fix does not compute per-atom info``), so it is not read.

From ``input=`` the reader also takes gravity (``fix ... gravity g vector x y z``; an explicit
``gravity=`` wins) and the mesh names of ``fix wall/gran ... meshes`` (``meta['source']``).

Per-processor dumps (a ``%`` in the names) are read as for LAMMPS
(:class:`stressgrid.io.lammps.LammpsReader`).

**Format detection.** A LIGGGHTS atoms dump is byte-for-byte a LAMMPS ``dump custom``, so
``.dump`` files stay LAMMPS's: pass ``format="liggghts"`` (CLI ``--format liggghts``). A file
whose name ends in ``.liggghts`` (e.g. ``bed.atoms.liggghts``) is recognised without it: this
reader's sniff accepts a LAMMPS-style dump only with that extension, so LAMMPS detection is
unchanged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import min_image
from ..errors import InputError, ReadError, display_name
from ._registry import register_reader
from .base import Reader
from ._common import (COMPUTE_COLUMN, int_column, match_rows, sphere_contact_points,
                      unique_ids)
from ._common import unit_dims as _dims
from ._dumps import atoms_table, contact_stream, open_dumps
from ._script import commands, gravity as script_gravity
from .lammps import parse_computes

__all__ = ["LiggghtsReader", "BLOCKS", "column_names"]

#: keyword -> (pair-row column names, wall-row column names), in the code's block order
#: (``history`` has the pair/wall style's count of values; heatFlux is always the last column)
BLOCKS = {
    "pos": (("x1", "y1", "z1", "x2", "y2", "z2"), ("cx", "cy", "cz", "x", "y", "z")),
    "vel": (("vx1", "vy1", "vz1", "vx2", "vy2", "vz2"), ("wvx", "wvy", "wvz", "vx", "vy", "vz")),
    "id": (("id1", "id2", "periodic"), ("mesh", "tri", "id")),
    "force": (("fx", "fy", "fz"),) * 2,
    "force_normal": (("fnx", "fny", "fnz"),) * 2,
    "force_tangential": (("ftx", "fty", "ftz"),) * 2,
    "torque": (("tqx", "tqy", "tqz"),) * 2,
    "torque_normal": (("tnx", "tny", "tnz"),) * 2,
    "torque_tangential": (("ttx", "tty", "ttz"),) * 2,
    "history": (None, None),
    "contactArea": (("contactArea",),) * 2,
    "delta": (("delta",),) * 2,
    "contactPoint": (("cpx", "cpy", "cpz"), ("unfilled_cpx", "unfilled_cpy", "unfilled_cpz")),
    "ms_id": (("ms1", "ms2"), ("ms_wall", "ms")),
    "heatFlux": (("heatFlux",),) * 2,
}
DEFAULT_KEYWORDS = ("pos", "vel", "id", "force", "torque", "history", "contactArea")
_FLAGS = ("verbose",)                       # keywords without columns
_GENERAL = ("update_on_run_end",)           # general compute keywords taking one value
_STYLE = {"contacts": "pair/gran/local", "walls": "wall/gran/local"}
_POSITION_TOLERANCE = 0.1                   # pos columns vs the atoms dump, in radii


def _keyword_list(spec, where):
    """Validated keywords of a pair/gran/local or wall/gran/local compute (list)."""
    words = spec.split() if isinstance(spec, str) else [str(w) for w in spec]
    out, skip = [], False
    for w in words:
        if skip:
            skip = False
            continue
        if w in _GENERAL:
            skip = True
        elif w in BLOCKS:
            if w not in out:
                out.append(w)
        elif w not in _FLAGS:
            raise InputError(f"{where}: unknown compute pair/gran/local keyword '{w}' (expected "
                             f"some of {' '.join(BLOCKS)})")
    return out or list(DEFAULT_KEYWORDS)


def column_names(keywords, wall=False, n_columns=None, where="keywords"):
    """Names of the compute's columns in file order; ``n_columns`` (the highest ``c_ID[k]``
    dumped) sizes the ``history`` block."""
    kws = set(_keyword_list(keywords, where))
    side = 1 if wall else 0
    fixed = sum(len(BLOCKS[k][side]) for k in kws if k != "history")
    n_hist = 0
    if "history" in kws:
        if n_columns is None or n_columns <= fixed:
            raise InputError(f"{where}: the 'history' keyword's width is unknown (the dump must "
                             f"include the compute's last column, c_ID[{fixed + 1}] or higher)")
        n_hist = n_columns - fixed
    names = []
    for k in BLOCKS:
        if k in kws and k != "heatFlux":
            names += [f"history{d + 1}" for d in range(n_hist)] if k == "history" \
                else list(BLOCKS[k][side])
    if "heatFlux" in kws:
        names.append("heatFlux")
    return names


def _script_facts(script):
    """Gravity (3-vector, script units; a message when unreadable) and mesh names of fix
    wall/gran, from an input script (``include`` followed, variables substituted)."""
    facts = {"gravity": None, "meshes": None, "wall_fix": False, "primitives": []}
    cmds = commands(script)
    try:
        g = script_gravity(cmds, "gravity= (CLI --gravity)")
        facts["gravity"] = None if g is None else np.array(g)
    except InputError as exc:
        facts["gravity"] = str(exc)
    for _, _, w in cmds:
        if len(w) >= 4 and w[0] == "fix" and w[3] == "wall/gran":
            facts["wall_fix"] = True
            if "meshes" in w and "n_meshes" in w:
                try:
                    n = int(w[w.index("n_meshes") + 1])
                    facts["meshes"] = w[w.index("meshes") + 1:w.index("meshes") + 1 + n]
                except (ValueError, IndexError):
                    pass
            if "primitive" in w:
                facts["primitives"].append(_primitive(w))
    return facts


_PRIMITIVE_ARGS = {"xplane": 1, "yplane": 1, "zplane": 1,
                   "xcylinder": 3, "ycylinder": 3, "zcylinder": 3}


def _primitive(w):
    """``(fix ID, style, numbers)`` of ``fix ID group wall/gran ... primitive type T <style>
    <args> ...``; style None when it is one stressgrid does not rebuild contact points for."""
    at = w.index("primitive") + 1
    if at + 1 < len(w) and w[at] == "type":
        at += 2
    style = w[at] if at < len(w) else None
    nums = None
    if style in _PRIMITIVE_ARGS:
        try:
            nums = [float(v) for v in w[at + 1:at + 1 + _PRIMITIVE_ARGS[style]]]
        except ValueError:
            nums = None
    if nums is None or len(nums) != _PRIMITIVE_ARGS.get(style, -1):
        style = None
    return w[1], style, nums


def primitive_contacts(x, radius, style, nums, rows, wall_point):
    """Contact points of particles ``rows`` with a primitive wall: the nearest point of the plane
    or cylinder surface, or (``wall_point="lever_arm"``) the point at r - overlap/2 from the
    centre towards it."""
    axis = "xyz".index(style[0])
    xs = x[rows]
    point = xs.copy()
    if style.endswith("plane"):
        point[:, axis] = nums[0]
    else:
        others = [a for a in range(3) if a != axis]
        d = xs[:, others] - np.asarray(nums[1:])
        dist = np.linalg.norm(d, axis=1)
        point[:, others] = np.asarray(nums[1:]) + d * (nums[0] / np.where(dist > 0, dist, 1.0)
                                                       )[:, None]
    if wall_point == "lever_arm":
        d = point - xs
        dist = np.linalg.norm(d, axis=1)
        arm = radius[rows] - 0.5 * (radius[rows] - dist)      # r - delta/2
        point = xs + d * (arm / np.where(dist > 0, dist, 1.0))[:, None]
    return point


def _first_data_line(dump, k):
    """1-based file line of the first row of frame k of a dump (None for the pieces of several
    processors' files: an error then names the row)."""
    if dump.merged:
        return None
    offsets, lines = dump.index
    with open(dump.path, "rb") as fh:
        fh.seek(int(offsets[k]))
        head = fh.read(8192).split(b"\n")
    for n, text in enumerate(head):
        if text.startswith(b"ITEM: ATOMS") or text.startswith(b"ITEM: ENTRIES"):
            return int(lines[k]) + n + 1
    return None


def _rows_of(ids, wanted, path, what, first_line):
    return match_rows(ids, wanted, path, what, first_line=first_line)


def _int_column(values, path, name, names, first_line):
    return int_column(values, path, name, first_line, names.index(name) + 1)


@register_reader("liggghts", extensions=(".liggghts",),
                 sniff=lambda head, path: head.lstrip().startswith(b"ITEM:")
                 and Path(path).suffix.lower() == ".liggghts",
                 description="LIGGGHTS dump custom atoms (+ contacts=: dump local of compute "
                             "pair/gran/local; walls=: dump local of compute wall/gran/local; "
                             "keywords=/wall_keywords= or input= map the c_ID[k] columns)")
class LiggghtsReader(Reader):
    """LIGGGHTS dumps: atoms, pair/gran/local contacts and wall/gran/local mesh-wall contacts."""

    reads_processor_files = True

    def __init__(self, path, contacts=None, walls=None, keywords=None, wall_keywords=None,
                 input=None, units="si", gravity=None, wall_point="surface", **options):
        super().__init__(path, contacts, walls, **options)
        if wall_point not in ("surface", "lever_arm"):
            raise InputError(f"wall_point: got {wall_point!r}, expected 'surface' or "
                             f"'lever_arm'")
        self.units = units
        u = _dims(units)
        self.wall_point = wall_point
        self.script = Path(input) if input is not None else None
        self.script_computes = {}
        facts = {"gravity": None, "meshes": None, "wall_fix": False, "primitives": []}
        if self.script is not None:
            self.script_computes = parse_computes(self.script)   # InputError if unreadable
            facts = _script_facts(self.script)
        self.meshes = facts["meshes"]
        self.script_has_walls = facts["wall_fix"]
        self.primitives = facts["primitives"]
        if gravity is not None:
            self.gravity = gravity
        elif isinstance(facts["gravity"], str):
            raise InputError(facts["gravity"])
        elif facts["gravity"] is not None:
            self.gravity = tuple(facts["gravity"] * u["length"] / u["time"] ** 2)
        elif self.script is not None:
            self.gravity = (0.0, 0.0, 0.0)      # the run had no gravity fix
        else:
            self.gravity = (0.0, 0.0, -9.81)
        self.keywords = {"contacts": keywords, "walls": wall_keywords}
        open_dumps(self, "pair/gran/local", "wall/gran/local")

    def _count_frames(self):
        return len(self.atoms)

    # ------------------------------------------------------------------ column mapping
    def _other_style(self, cid):
        """True when the input script defines ``cid`` as a compute other than a gran/local one
        (e.g. property/local): its columns are kept under their own names and not used."""
        style = self.script_computes.get(cid, (None,))[0]
        return style is not None and style not in _STYLE.values()

    def _compute_keywords(self, cid, kind, path, cids):
        """Keyword list of compute ``cid`` feeding the ``kind`` ("contacts"/"walls") file."""
        if self._other_style(cid):
            return None
        opt = "keywords" if kind == "contacts" else "wall_keywords"
        given = self.keywords[kind]
        if isinstance(given, dict):
            if cid in given:
                return _keyword_list(given[cid], f"{path}: {opt}['{cid}']")
        elif given is not None:
            gran = [c for c in cids if not self._other_style(c)]
            if len(gran) > 1:
                raise InputError(f"{path}: columns come from computes {', '.join(gran)}; pass "
                                 f"{opt}= as a dict {{compute ID: keywords}}")
            return _keyword_list(given, f"{path}: {opt}")
        if cid in self.script_computes:
            style, kws = self.script_computes[cid]
            if style != _STYLE[kind]:
                other = "walls" if kind == "contacts" else "contacts"
                raise ReadError(path, f"compute '{cid}' is {style} in {self.script.name}, but "
                                      f"this file was given as {kind}=",
                                expected=f"a dump of compute {_STYLE[kind]} (pass this one as "
                                         f"{other}=)")
            return _keyword_list(kws, f"{self.script}: compute {cid}")
        raise ReadError(path, f"column 'c_{cid}[1]' comes from compute '{cid}', whose keywords "
                              f"are unknown",
                        expected=f"--{opt.replace('_', '-')} 'pos id force ...' (the "
                                 f"compute's keywords) or --script in.script defining compute "
                                 f"{cid} {_STYLE[kind]} (Python: {opt}= or input=)")

    def _names(self, frame, kind, path):
        hits = [(n, COMPUTE_COLUMN.match(n)) for n in frame.names]
        cids = {}
        for n, m in hits:
            if m:
                cids[m.group(1)] = max(cids.get(m.group(1), 0), int(m.group(2)))
        if not cids:
            raise ReadError(path, "no c_ID[k] columns", line=None,
                            expected=f"a dump local of compute {_STYLE[kind]} (ITEM: ENTRIES "
                                     f"c_ID[1] c_ID[2] ...)")
        layouts = {}
        for cid, kmax in cids.items():
            kws = self._compute_keywords(cid, kind, path, list(cids))
            if kws is None:
                layouts[cid] = None
                continue
            where = f"{path}: compute {cid} ({' '.join(kws)})"
            try:
                layouts[cid] = column_names(kws, wall=kind == "walls", n_columns=kmax,
                                            where=where)
            except InputError as exc:
                raise ReadError(path, str(exc).split(": ", 1)[-1]) from None
        n_gran = sum(v is not None for v in layouts.values())
        out = []
        for n, m in hits:
            if not m:
                out.append(n)
                continue
            cid, k = m.group(1), int(m.group(2))
            names = layouts[cid]
            if names is None:
                out.append(n)
                continue
            if k > len(names) or k < 1:
                raise ReadError(path, f"column '{n}' is past the {len(names)} columns of "
                                      f"compute '{cid}' ({' '.join(names)})",
                                expected="the keywords the compute was defined with")
            out.append(names[k - 1] if n_gran == 1 else f"{cid}:{names[k - 1]}")
        if n_gran > 1:      # several gran/local computes: the first keeps the plain names
            seen = {}
            for j, n in enumerate(out):
                seen.setdefault(n.split(":", 1)[-1], j)
            out = [n.split(":", 1)[-1] if seen[n.split(":", 1)[-1]] == j else n
                   for j, n in enumerate(out)]
        return out

    def _local_frame(self, dump, k, af, kind, frame=None):
        frame = dump.frame(k) if frame is None else frame
        path = dump.path
        if frame.kind != "ENTRIES":
            raise ReadError(path, "is a dump custom (ATOMS), not a dump local",
                            expected=f"dump local of compute {_STYLE[kind]} as {kind}=")
        if frame.step != af.step:
            raise ReadError(path, f"frame {k} is timestep {frame.step} but the atoms frame is "
                                  f"timestep {af.step}", expected="the same timesteps in both")
        names = self._names(frame, kind, path)
        return frame, names, {n: frame.data[:, j] for j, n in enumerate(names)}

    def _force(self, col, path, kind):
        u = _dims(self.units)
        if all(c in col for c in ("fx", "fy", "fz")):
            f = np.column_stack([col[c] for c in ("fx", "fy", "fz")])
        elif all(c in col for c in ("fnx", "fny", "fnz", "ftx", "fty", "ftz")):
            f = np.column_stack([col["fn" + c] + col["ft" + c] for c in "xyz"])
        else:
            on = "id1" if kind == "contacts" else "the particle"
            raise ReadError(path, "no contact force columns (keyword 'force')",
                            expected=f"compute {_STYLE[kind]} ... force ... (the force on {on}), "
                                     f"or force_normal and force_tangential")
        return f * u["force"]

    def _check_positions(self, col, names, prefix, rows, x, radius, period, path, first, label):
        """The pos block's particle positions must be the atoms dump's (same frame)."""
        cols = [prefix[0], prefix[1], prefix[2]]
        if not all(c in col for c in cols):
            return
        u = _dims(self.units)
        p = np.column_stack([col[c] for c in cols]) * u["length"]
        d = p - x[rows]
        if period.any():
            d = min_image(d, period)
        far = np.flatnonzero(np.linalg.norm(d, axis=1) > _POSITION_TOLERANCE * radius[rows])
        if far.size:
            r = int(far[0])
            raise ReadError(path, f"row {r + 1}: the position of {label} in the pos columns "
                                  f"differs from the atoms dump by {np.linalg.norm(d[r]):.3g}",
                            line=None if first is None else first + r,
                            column=names.index(cols[0]) + 1,
                            expected="the dump local and the atoms dump of the same run and "
                                     "timestep")

    # ------------------------------------------------------------------ frames
    def _read_frame(self, k):
        return self._build(k)

    def stream(self, frame=-1, chunk_rows=1_000_000):
        """Frame ``frame`` with its pair dump parsed piece by piece (see
        :class:`stressgrid.FrameStream`): memory holds the atoms and one chunk of contacts."""
        from .base import _chunk_rows

        if self.infer_walls is not None or (self.pairs is not None and self.pairs.merged):
            return super().stream(frame, chunk_rows)     # whole frames
        return self._build(self._index(frame), stream_rows=_chunk_rows(chunk_rows))

    def _build(self, k, stream_rows=None):
        af = self.atoms.frame(k)
        if af.kind != "ATOMS":
            raise ReadError(self.path, "is a dump local (ENTRIES), not an atoms dump",
                            expected="the dump custom file first, contacts=/walls= the local "
                                     "ones")
        particles, meta = atoms_table(af, self.path, self.units)
        ids = unique_ids(int_column(particles["id"], self.path, "id"), self.path)
        x = np.column_stack([particles[c] for c in "xyz"])
        radius = particles["radius"]
        period = np.where(meta["periodic"], meta["domain"][1] - meta["domain"][0], 0.0)
        source = {"format": "liggghts", "files": [display_name(f) for f in (
            self.path, self.contacts_path, self.walls_path) if f is not None], "frame": k,
            "units": self.units if isinstance(self.units, str) else None}
        contacts = walls = None
        if self.pairs is not None and stream_rows is None:
            contacts, source["contact_points"] = self._contacts(k, af, ids, x, radius, period)
        if self.wall_dump is not None:
            walls = self._walls(k, af, ids, x, radius, period)
            source["wall_points"] = self.wall_point
            source["wall_label"] = "mesh ID (order of fix wall/gran ... meshes, from 0)"
        if self.primitives:
            walls = self._primitive_walls(af, ids, x, radius, walls, source)
        if self.meshes is not None:
            source["mesh_names"] = list(self.meshes)
        if self.script is not None:
            source["input"] = str(self.script)
        meta["source"] = source
        if self.wall_dump is not None or self.script_has_walls:
            meta["walls"] = True
        snap = self._snapshot(particles, contacts, walls, f" (timestep {af.step})",
                              gravity=self.gravity, **meta)
        if stream_rows is None:
            return snap
        return contact_stream(self, k, snap, stream_rows, lambda pf, row0: self._contacts(
            k, af, ids, x, radius, period, pf=pf, row0=row0)[0])

    def _contacts(self, k, af, ids, x, radius, period, pf=None, row0=0):
        u = _dims(self.units)
        frame, names, col = self._local_frame(self.pairs, k, af, "contacts", pf)
        path = self.pairs.path
        first = _first_data_line(self.pairs, k) + row0
        if "id1" not in col or "id2" not in col:
            raise ReadError(path, "no particle id columns (keyword 'id')",
                            expected="compute pair/gran/local ... id ... (id1 id2 periodic)")
        f = self._force(col, path, "contacts")
        i_ids = _int_column(col["id1"], path, "id1", names, first)
        j_ids = _int_column(col["id2"], path, "id2", names, first)
        ri = _rows_of(ids, i_ids, path, "contact", first)
        rj = _rows_of(ids, j_ids, path, "contact", first)
        self._check_positions(col, names, ("x1", "y1", "z1"), ri, x, radius, period, path,
                              first, "id1")
        self._check_positions(col, names, ("x2", "y2", "z2"), rj, x, radius, period, path,
                              first, "id2")
        branch = x[rj] - x[ri]
        if period.any():
            branch = min_image(branch, period)
        c, n, overlap = sphere_contact_points(x, radius, ri, rj, branch)
        how = "rebuilt from radii (spheres)"
        if all(q in col for q in ("cpx", "cpy", "cpz")):
            cp = np.column_stack([col[q] for q in ("cpx", "cpy", "cpz")]) * u["length"]
            d = cp - x[ri]
            if period.any():
                d = min_image(d, period)
            c = x[ri] + d
            how = "dumped (contactPoint)"
        if "delta" in col:
            overlap = col["delta"] * u["length"]
        out = {"i": i_ids, "j": j_ids, "cx": c[:, 0], "cy": c[:, 1], "cz": c[:, 2],
               "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2], "overlap": overlap,
               "nx": n[:, 0], "ny": n[:, 1], "nz": n[:, 2]}
        return out, how

    def _primitive_walls(self, af, ids, x, radius, walls, source):
        """Wall contacts of ``fix wall/gran ... primitive ... store_force yes`` walls from the
        per-atom force columns ``f_force_<ID>[1..3]`` of the atoms dump (the force on each
        particle by that wall, summed over its contacts), added to ``walls``."""
        u = _dims(self.units)
        tables = [] if walls is None else [walls]
        first_label = len(self.meshes) if self.meshes else 0
        names = []
        missing = [fid for fid, *_ in self.primitives
                   if not all(f"f_force_{fid}[{k}]" in af.names for k in (1, 2, 3))]
        if missing:
            fid = missing[0]
            hint = (f"fix {fid} is a primitive wall: add 'store_force yes' to it and dump "
                    f"f_force_{fid}[1] f_force_{fid}[2] f_force_{fid}[3] in the atoms dump, or "
                    f"infer the wall contacts (CLI: --walls infer --box ...)")
            if tables or len(missing) < len(self.primitives):
                # some walls given, this one not: the wall set would be silently incomplete
                raise ReadError(self.path, f"no wall force columns for fix {fid} ({hint})",
                                expected=f"f_force_{fid}[1..3] like the other walls'")
            source["walls_hint"] = hint
            return None
        for n, (fid, style, nums) in enumerate(self.primitives):
            cols = [f"f_force_{fid}[{k}]" for k in (1, 2, 3)]
            if style is None:
                raise ReadError(self.path, f"fix {fid}: a primitive wall whose shape stressgrid "
                                           f"does not rebuild contact points for",
                                expected="xplane/yplane/zplane V or x/y/zcylinder R C1 C2")
            f = np.column_stack([af.column(c) for c in cols]) * u["force"]
            rows = np.flatnonzero(np.any(f != 0.0, axis=1))
            point = primitive_contacts(x, radius, style, [v * u["length"] for v in nums], rows,
                                       self.wall_point)
            tables.append({"i": ids[rows], "wall": np.full(len(rows), first_label + n),
                           "cx": point[:, 0], "cy": point[:, 1], "cz": point[:, 2],
                           "fx": f[rows, 0], "fy": f[rows, 1], "fz": f[rows, 2]})
            names.append(fid)
        source["primitive_walls"] = {first_label + n: fid for n, fid in enumerate(names)}
        source["wall_points"] = self.wall_point
        if len(tables) == 1:
            return tables[0]
        return {c: np.concatenate([t[c] for t in tables]) for c in tables[0]}

    def _walls(self, k, af, ids, x, radius, period):
        u = _dims(self.units)
        frame, names, col = self._local_frame(self.wall_dump, k, af, "walls")
        path = self.wall_dump.path
        first = _first_data_line(self.wall_dump, k)
        if "id" not in col or "mesh" not in col:
            raise ReadError(path, "no mesh/particle id columns (keyword 'id')",
                            expected="compute wall/gran/local ... id ... (meshID triID "
                                     "particleID)")
        f = self._force(col, path, "walls")
        pid = _int_column(col["id"], path, "id", names, first)
        mesh = _int_column(col["mesh"], path, "mesh", names, first)
        rows = _rows_of(ids, pid, path, "wall", first)
        if not all(c in col for c in ("cx", "cy", "cz")):
            raise ReadError(path, "no wall contact point columns (keyword 'pos')",
                            expected="compute wall/gran/local ... pos ... (contact point, "
                                     "particle position)")
        self._check_positions(col, names, ("x", "y", "z"), rows, x, radius, period, path,
                              first, "the particle")
        point = np.column_stack([col[c] for c in ("cx", "cy", "cz")]) * u["length"]
        if self.wall_point == "lever_arm":
            d = point - x[rows]
            dist = np.linalg.norm(d, axis=1)
            arm = radius[rows] - 0.5 * (radius[rows] - dist)      # r - delta/2
            point = x[rows] + d * (arm / np.where(dist > 0, dist, 1.0))[:, None]
        return {"i": pid, "wall": mesh, "cx": point[:, 0], "cy": point[:, 1],
                "cz": point[:, 2], "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]}
