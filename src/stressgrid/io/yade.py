"""YADE: spheres written by ``yade.export.textExt`` with a text table of interactions.

``sg.read("particles.txt", format="yade", contacts="interactions.txt", walls="walls.txt")``
(the format is also recognised from the ``#format x_y_z_r...`` first line). One frame per pair of
files. YADE has no dump of interactions, so the contact table is the documented one-line export
below; the particle file is YADE's own ``textExt`` output.

The export calls (YADE 2023.02a; see tests/data/yade/make_bed.py, which made the test fixture)::

    from yade import export
    export.textExt('particles.txt', format='x_y_z_r_attrs',
                   comment='id vx vy vz wx wy wz mass',
                   attrs=['b.id', 'b.state.vel', 'b.state.angVel', 'b.state.mass'])
    open('interactions.txt', 'w').write(
        '# id1 id2 cpx cpy cpz nx ny nz penetrationDepth Fnx Fny Fnz Fsx Fsy Fsz cdx cdy cdz\\n'
        + ''.join('%d %d %s %d %d %d\\n' % ((i.id1, i.id2, ' '.join('%.17g' % v for v in (
            *i.geom.contactPoint, *i.geom.normal, i.geom.penetrationDepth,
            *i.phys.normalForce, *i.phys.shearForce))) + tuple(i.cellDist))
            for i in O.interactions if i.isReal))
    open('walls.txt', 'w').write(''.join('%d %s\\n' % (i, name) for name, i in wall_ids.items()))

Particle file (``py/export.py`` ``textExt``): a first line ``#format <name>``; for
``x_y_z_r_attrs`` the ``comment`` becomes the line ``# x y z r <comment>``, whose words name the
columns (one word per scalar attr, three per vector); rows are tab-separated ``%g`` values (6
significant digits), spheres only (box and facet bodies are skipped). Column names the reader
uses: ``id`` (required: the body id, which interactions refer to), ``vx vy vz``, ``wx wy wz``
(``b.state.angVel``), ``mass`` or ``density``; other columns are ignored (``columns=`` renames
them if the comment used other words). ``format='id_x_y_z_r_matId'`` is read too (``density=``,
one number or ``{matId: density}``, gives the masses). Formats without body ids (``x_y_z_r``,
``x_y_z_r_matId``, and ``export.text``) cannot be matched to interactions and are refused.
Because ``%g`` prints 6 digits, body ids above 999 999 are rounded and are refused.

Interaction table: whitespace-separated, an optional first line ``# <names>`` from the names
above (order free; ``nx ny nz penetrationDepth`` and ``cdx cdy cdz`` optional); without it, 15
or 18 columns in the order above. A missing contact point is rebuilt for spheres from
``penetrationDepth`` and ``normal`` as YADE's ``ScGeom`` places it.

Conventions, checked on the fixture (tests/data/yade/README.md):

- ``i.geom.normal`` is a unit vector from ``id1`` to ``id2``; ``i.phys.normalForce`` and
  ``i.phys.shearForce`` are global vectors and ``Fn + Fs`` is the force **on id2**; id1 gets
  ``-(Fn + Fs)`` (``Law2_ScGeom_FrictPhys_CundallStrack``; ``Shop::getStress`` sums
  ``(Fn + Fs) (x1 - x2)^T``). The fixture's per-body sums equal YADE's ``O.forces.f(id)`` with
  this sign (to the 6 digits of ``%g``) and are off by two weights with the other.
  So a contact row is ``i = id1``, ``j = id2``, ``f = -(Fn + Fs)``
  (docs/formats.md#canonical-columns: the force on i),
  ``n = normal`` (from i to j), ``overlap = penetrationDepth``, ``c = contactPoint``.
- Walls are bodies. ``walls=`` names them: a file of ``id [name]`` lines (``#`` comments), a list
  of ids, a dict ``{id: name}``, or ``True`` (every body id that is not in the particle file).
  An interaction of a particle with a wall body becomes a wall contact with the force on the
  particle from the wall: ``+(Fn + Fs)`` when the particle is id2 (YADE orders sphere–box and
  sphere–facet interactions wall first), ``-(Fn + Fs)`` when it is id1. Listed wall ids that are
  in the particle file (fixed spheres used as a wall) are taken out of the particles.
  Wall–wall interactions are dropped.
- Periodic cells (``O.periodic``): pass ``cell=O.cell.size`` (three edge lengths; the cell is
  ``[0, L)`` on every axis, YADE's origin; sheared cells are not supported). YADE keeps positions
  unwrapped; the reader wraps them into the cell and moves each contact point with its particle
  i (id1), so it stays next to i. ``i.cellDist`` (``cdx cdy cdz``) is the image shift of id2: the
  branch is ``x2 + L * cellDist - x1``, which the reader checks against the minimum image the
  snapshot uses (docs/formulas.md, Ownership); a nonzero cellDist without ``cell=`` is an error.
- ``utils.getStress(V)`` is ``(1/V) sum (Fn + Fs) (x1 - x2)^T`` over every real interaction,
  walls included (their branch then runs to the wall body's centre): force index first, tension
  positive, the same as the Weber formula of docs/formulas.md on sphere–sphere interactions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import min_image
from ..errors import InputError, ReadError, display_name
from ._registry import register_reader
from ._text import parse_block
from .base import Reader
from ._common import int_column
from ._common import match_rows

__all__ = ["YadeReader", "INTERACTION_COLUMNS", "PARTICLE_FORMATS"]

INTERACTION_COLUMNS = ("id1", "id2", "cpx", "cpy", "cpz", "nx", "ny", "nz", "penetrationDepth",
                       "Fnx", "Fny", "Fnz", "Fsx", "Fsy", "Fsz", "cdx", "cdy", "cdz")
REQUIRED = ("id1", "id2", "Fnx", "Fny", "Fnz", "Fsx", "Fsy", "Fsz")
PARTICLE_FORMATS = ("x_y_z_r_attrs", "id_x_y_z_r_matId")
NO_IDS = ("x_y_z_r", "x_y_z_r_matId", "x_y_z_r_clumpId", "jointedPM", "liggghts_in")
USED = ("id", "vx", "vy", "vz", "wx", "wy", "wz", "mass", "density")
MAX_EXACT_ID = 999_999          # the largest id that '%g' prints exactly


def sniff_textext(head: bytes, path) -> bool:
    return head.startswith(b"#format x_y_z_r") or head.startswith(b"#format id_x_y_z_r")


def _split_header(data: bytes):
    """The leading '#' lines (decoded, without newline) and the byte offset of the first row."""
    lines, pos = [], 0
    while pos < len(data) and data[pos:pos + 1] == b"#":
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        lines.append(data[pos:end].decode(errors="replace").rstrip("\r"))
        pos = end + 1
    return lines, pos


def _read_bytes(path, what):
    p = Path(path)
    data = p.read_bytes()
    if not data.strip():
        raise ReadError(p, "the file is empty", expected=what)
    return data


def _column_words(header, fmt, path, columns):
    """Names of every column of a textExt particle file."""
    if fmt == "id_x_y_z_r_matId":
        return ["id", "x", "y", "z", "r", "matId"]
    # x_y_z_r_attrs: the last comment line "# x y z r <names>" (textExt writes it from comment=)
    named = [k for k, h in enumerate(header) if h[1:].split()[:4] == ["x", "y", "z", "r"]]
    if columns is not None:
        words = [str(c) for c in columns]
        if words[:4] == ["x", "y", "z", "r"]:
            words = words[4:]
        return ["x", "y", "z", "r"] + words
    if not named:
        raise ReadError(path, "no column-name line '# x y z r <attr names>' after '#format "
                              "x_y_z_r_attrs'", line=2,
                        expected="textExt(..., comment='id vx vy vz ...') naming the attrs, or "
                                 "columns=[...] naming them")
    return header[named[-1]][1:].split()


@register_reader("yade", sniff=sniff_textext,
                 description="YADE export.textExt spheres (x_y_z_r_attrs with an id attr) + "
                             "contacts=: interaction table (id1 id2 contactPoint normal "
                             "penetrationDepth normalForce shearForce [cellDist]); walls=: "
                             "wall body ids")
class YadeReader(Reader):
    """YADE ``export.textExt`` spheres with a one-line interaction export."""

    def __init__(self, path, contacts=None, walls=None, density=None, cell=None,
                 gravity=(0.0, 0.0, -9.81), columns=None, units="si", **options):
        super().__init__(path, contacts, walls, **options)
        if units not in (None, "si"):
            raise InputError(f"units: got {units!r}; YADE works in SI only (expected 'si')")
        if contacts == "infer":
            raise InputError("contacts='infer' is not supported for YADE; pass the interaction "
                             "table as contacts=")
        self.density = density
        self.gravity = gravity
        self.columns = columns
        self.cell = self._cell(cell)
        self.wall_map = self._wall_option(walls)

    # ------------------------------------------------------------------ options
    @staticmethod
    def _cell(cell):
        if cell is None:
            return None
        arr = np.asarray(cell, dtype=np.float64)
        if arr.shape == (3, 3):
            if np.any(arr - np.diag(np.diag(arr))):
                raise InputError("cell: the hSize matrix is not diagonal; sheared periodic cells "
                                 "are not supported (expected O.cell.size, 3 lengths)")
            arr = np.diag(arr)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
            raise InputError(f"cell: got {cell!r}, expected 3 positive edge lengths "
                             f"(O.cell.size)")
        return arr

    def _wall_option(self, walls):
        """``{id: label}``, ``"others"`` (walls=True) or None."""
        if walls is None or walls is False:
            return None
        if walls is True:
            return "others"
        if self.walls_path is not None:
            return self._wall_file(self.walls_path)
        if isinstance(walls, dict):
            items = walls.items()
        else:
            try:
                items = [(w, None) for w in walls]
            except TypeError:
                raise InputError(f"walls: got {walls!r}, expected a file of wall body ids, a "
                                 f"list of ids, a dict {{id: name}} or True") from None
        out = {}
        for w, name in items:
            try:
                key = int(w)
            except (TypeError, ValueError):
                raise InputError(f"walls: {w!r} is not a body id (an integer)") from None
            if key != w:
                raise InputError(f"walls: {w!r} is not a body id (an integer)")
            out[key] = key if name is None else name
        return out

    @staticmethod
    def _wall_file(p):
        out = {}
        names = {}
        text = p.read_bytes().decode(errors="replace")
        for k, raw in enumerate(text.splitlines(), start=1):
            words = raw.split("#", 1)[0].split()
            if not words:
                continue
            try:
                key = int(words[0])
            except ValueError:
                raise ReadError(p, f"field {words[0]!r} is not a body id", line=k, column=1,
                                expected="'id [name]' lines (an integer body id first)") from None
            if len(words) > 2:
                raise ReadError(p, f"found {len(words)} fields", line=k,
                                expected="'id [name]' (1 or 2 fields)")
            if key in out:
                raise ReadError(p, f"wall id {key} is listed twice", line=k,
                                expected="each wall body once")
            out[key] = key
            if len(words) == 2:
                names[key] = words[1]
        if not out:
            raise ReadError(p, "lists no wall body ids", expected="'id [name]' lines")
        if names:
            for key in out:
                out[key] = names.get(key, str(key))
        return out

    # ------------------------------------------------------------------ the contract
    def _table_files(self):
        return {"particles": self.path, "contacts": self.contacts_path,
                "wall_contacts": self.contacts_path}

    def _count_frames(self):
        return 1

    def _read_frame(self, k):
        ids, table, notes = self._particles()
        walls = self.wall_map
        wall_bodies = {}
        if isinstance(walls, dict):
            wall_bodies = walls
            fixed = np.isin(ids, np.fromiter(walls, dtype=np.int64, count=len(walls)))
            if fixed.any():
                keep = ~fixed
                notes["wall_spheres"] = [int(i) for i in ids[fixed]]
                ids = ids[keep]
                table = {c: v[keep] for c, v in table.items()}
        if len(ids) == 0:
            raise ReadError(self.path, "holds no particles (every sphere is a listed wall)",
                            expected="textExt rows of the spheres")
        x = np.column_stack([table["x"], table["y"], table["z"]])
        meta = {"source": {"format": "yade", "files": [display_name(f) for f in (
            self.path, self.contacts_path, self.walls_path) if f is not None], "frame": k,
            "precision": "textExt prints %g: positions, radii and masses to 6 significant digits",
            **notes}}
        shift = np.zeros_like(x)
        if self.cell is not None:
            L = self.cell
            wrapped = x - L * np.floor(x / L)
            wrapped = np.where(wrapped >= L, wrapped - L, wrapped)
            shift = wrapped - x
            for a, c in enumerate("xyz"):
                table[c] = wrapped[:, a]
            meta.update(domain=(np.zeros(3), L.copy()), periodic=(True, True, True))
            meta["source"]["positions"] = "wrapped into the periodic cell [0, L)"
        contacts = wall_contacts = None
        if self.contacts_path is not None:
            contacts, wall_contacts, info = self._interactions(ids, x, shift, table["radius"],
                                                               wall_bodies)
            meta["source"].update(info)
        elif walls is not None:
            meta["source"]["note"] = "walls= given without contacts=: no wall contacts read"
        notes, walls_missing = self._frame_notes()
        meta["source"].update(notes)
        walls = self.wall_map           # a subclass may find wall bodies in the contacts file
        if walls is not None or walls_missing:
            meta["walls"] = True
        if wall_contacts is None and walls is not None and self.contacts_path is not None \
                and not walls_missing:
            wall_contacts = {}
        return self._snapshot(table, contacts, wall_contacts, gravity=self.gravity,
                              **meta)

    def _frame_notes(self):
        """Notes on the frame for meta["source"], and whether wall contacts are known to be
        missing (the VTK reader drops interactions without contact points)."""
        return {}, False

    # ------------------------------------------------------------------ particles
    def _particles(self):
        p = self.path
        data = _read_bytes(p, "a file written by yade.export.textExt")
        header, start = _split_header(data)
        first = header[0] if header else data.split(b"\n", 1)[0].decode(errors="replace")
        if not first.startswith("#format "):
            raise ReadError(p, f"does not start with '#format <name>' (found {first[:40]!r})",
                            line=1, expected="a file written by yade.export.textExt")
        fmt = first[len("#format "):].strip()
        if fmt in NO_IDS:
            raise ReadError(p, f"textExt format '{fmt}' has no body ids, so interactions cannot "
                               f"be matched to its spheres", line=1,
                            expected="format='x_y_z_r_attrs' with attrs=['b.id', ...] (or "
                                     "'id_x_y_z_r_matId')")
        if fmt not in PARTICLE_FORMATS:
            raise ReadError(p, f"unknown textExt format '{fmt}'", line=1,
                            expected=" or ".join(PARTICLE_FORMATS))
        words = _column_words(header, fmt, p, self.columns)
        first_line = len(header) + 1
        arr = parse_block(data[start:], len(words), p, first_line, words)
        if len(arr) == 0:
            raise ReadError(p, "has no particle rows", line=first_line,
                            expected=f"rows of {len(words)} fields ({' '.join(words)})")
        col = {}
        for j, w in enumerate(words):
            if w in col and w in USED + ("x", "y", "z", "r"):
                raise ReadError(p, f"column name '{w}' appears twice in the header",
                                line=first_line - 1, expected="each column named once")
            col.setdefault(w, arr[:, j])
        if "id" not in col:
            raise ReadError(p, f"no 'id' column among {' '.join(words)}", line=first_line - 1,
                            expected="attrs=['b.id', ...] with 'id' in the comment")
        raw_id = col["id"]
        bad = np.flatnonzero((raw_id != np.round(raw_id)) | (raw_id < 0))
        if bad.size:
            r = int(bad[0])
            raise ReadError(p, f"id {raw_id[r]!r} is not a body id", line=first_line + r,
                            column=words.index("id") + 1, expected="a non-negative integer")
        big = np.flatnonzero(raw_id > MAX_EXACT_ID)
        if big.size:
            r = int(big[0])
            raise ReadError(p, f"id {raw_id[r]:.6g} is above {MAX_EXACT_ID}, which textExt's "
                               f"%g rounds", line=first_line + r, column=words.index("id") + 1,
                            expected=f"body ids up to {MAX_EXACT_ID}")
        ids = raw_id.astype(np.int64)
        order = np.argsort(ids, kind="stable")
        dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
        if dup.size:
            a, b = sorted((int(order[dup[0]]), int(order[dup[0] + 1])))
            raise ReadError(p, f"body id {ids[a]} appears twice (lines {first_line + a} and "
                               f"{first_line + b})", line=first_line + b,
                            column=words.index("id") + 1, expected="each sphere once")
        table = {"id": ids, "x": col["x"], "y": col["y"], "z": col["z"], "radius": col["r"]}
        for group in (("vx", "vy", "vz"), ("wx", "wy", "wz")):
            have = [g for g in group if g in col]
            if have and len(have) < 3:
                raise ReadError(p, f"has {' '.join(have)} but not all of {' '.join(group)}",
                                line=first_line - 1, expected="all three components")
            for g in have:
                table[g] = col[g]
        notes = {"textExt_format": fmt}
        if "mass" in col:
            table["mass"] = col["mass"]
            notes["mass"] = "from the file"
        elif "density" in col:
            table["density"] = col["density"]
            notes["mass"] = "from the file's density and the radius"
        elif self.density is not None:
            table["density"] = self._densities(col, p)
            notes["mass"] = "from density= and the radius"
        else:
            raise ReadError(p, "has no 'mass' or 'density' column", line=first_line - 1,
                            expected="attrs=[..., 'b.state.mass'] named 'mass', or density=")
        ignored = [w for w in words if w not in USED + ("x", "y", "z", "r")]
        if ignored:
            notes["ignored_columns"] = ignored
        return ids, table, notes

    def _densities(self, col, p):
        d = self.density
        n = len(col["x"])
        if isinstance(d, dict):
            if "matId" not in col:
                raise InputError(f"{p}: density= is a dict by material id, but the file has no "
                                 f"matId column (pass one density)")
            mat = col["matId"].astype(np.int64)
            out = np.empty(n)
            for m in np.unique(mat):
                if int(m) not in d:
                    raise InputError(f"density: no entry for material id {int(m)} (have "
                                     f"{sorted(d)})")
                out[mat == m] = float(d[int(m)])
            return out
        try:
            val = float(d)
        except (TypeError, ValueError):
            raise InputError(f"density: got {d!r}, expected a number (kg/m^3) or "
                             f"{{matId: density}}") from None
        if not (np.isfinite(val) and val > 0):
            raise InputError(f"density: got {d!r}, expected a positive number (kg/m^3)")
        return np.full(n, val)

    # ------------------------------------------------------------------ interactions
    def _interaction_table(self):
        p = self.contacts_path
        data = _read_bytes(p, "a table of YADE interactions")
        header, start = _split_header(data)
        first_line = len(header) + 1
        names = header[0][1:].split() if header else []
        if not ("id1" in names and "id2" in names):
            names = None        # no header, or a comment: the positional layout
        if names is None:
            row = data[start:].split(b"\n", 1)[0].split()
            if len(row) not in (15, 18):
                raise ReadError(p, f"found {len(row)} fields and no '# id1 id2 ...' header",
                                line=first_line,
                                expected="15 or 18 fields (" + " ".join(INTERACTION_COLUMNS) +
                                         ") or a header naming the columns")
            names = list(INTERACTION_COLUMNS[:len(row)])
        else:
            dup = [n for n in names if names.count(n) > 1]
            if dup:
                raise ReadError(p, f"column '{dup[0]}' is named twice", line=1,
                                expected="each column once")
        missing = [n for n in REQUIRED if n not in names]
        if missing:
            raise ReadError(p, f"the header lacks column '{missing[0]}'", line=1,
                            expected="id1 id2 Fnx Fny Fnz Fsx Fsy Fsz (and cpx cpy cpz)")
        for group in (("cpx", "cpy", "cpz"), ("nx", "ny", "nz"), ("cdx", "cdy", "cdz")):
            have = [g for g in group if g in names]
            if have and len(have) < 3:
                raise ReadError(p, f"the header has {' '.join(have)} but not all of "
                                   f"{' '.join(group)}", line=1, expected="all three components")
        arr = parse_block(data[start:], len(names), p, first_line, names)
        col = {n: arr[:, j] for j, n in enumerate(names)}
        for name in ("id1", "id2", "cdx", "cdy", "cdz"):
            if name in col:
                v = col[name]
                bad = np.flatnonzero(v != np.round(v))
                if bad.size:
                    r = int(bad[0])
                    raise ReadError(p, f"{name} {v[r]!r} is not an integer",
                                    line=first_line + r, column=names.index(name) + 1,
                                    expected="integer body ids and cellDist")
        return col, names, first_line

    def _interactions(self, ids, x, shift, radius, wall_bodies):
        p = self.contacts_path
        col, names, first_line = self._interaction_table()
        n_rows = len(col["id1"])
        id1 = int_column(col["id1"], p, "id1", first_line, names.index("id1") + 1,
                         what="a body id in")
        id2 = int_column(col["id2"], p, "id2", first_line, names.index("id2") + 1,
                         what="a body id in")
        F = np.column_stack([col["Fnx"] + col["Fsx"], col["Fny"] + col["Fsy"],
                             col["Fnz"] + col["Fsz"]])
        have_cp = "cpx" in col
        have_n = "nx" in col and "penetrationDepth" in col
        if not have_cp and not have_n:
            raise ReadError(p, "has neither the contact point (cpx cpy cpz) nor the normal and "
                               "penetrationDepth to rebuild it", line=1,
                            expected="cpx cpy cpz, or nx ny nz penetrationDepth")
        normal = np.column_stack([col["nx"], col["ny"], col["nz"]]) if "nx" in col else None
        pen = col.get("penetrationDepth")
        cd = np.column_stack([col["cdx"], col["cdy"], col["cdz"]]) if "cdx" in col else None

        # pairs that repeat
        if n_rows:
            key = np.sort(np.column_stack([id1, id2]), axis=1)
            _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
            if np.any(counts > 1):
                rep = np.flatnonzero(counts > 1)[0]
                a, b = key[first[rep]]
                rows = np.flatnonzero((key[:, 0] == a) & (key[:, 1] == b))
                raise ReadError(p, f"the interaction of bodies {a} and {b} is listed twice "
                                   f"(lines {first_line + rows[0]} and {first_line + rows[1]})",
                                line=first_line + int(rows[1]),
                                expected="one row per real interaction")
            same = np.flatnonzero(id1 == id2)
            if same.size:
                r = int(same[0])
                raise ReadError(p, f"interaction of body {id1[r]} with itself",
                                line=first_line + r, expected="id1 != id2")

        if cd is not None and np.any(cd != 0) and self.cell is None:
            r = int(np.flatnonzero(np.any(cd != 0, axis=1))[0])
            raise ReadError(p, f"interaction {id1[r]}-{id2[r]} has cellDist "
                               f"({int(cd[r, 0])}, {int(cd[r, 1])}, {int(cd[r, 2])}): a periodic "
                               f"run", line=first_line + r,
                            expected="--cell LX,LY,LZ = O.cell.size for periodic YADE runs "
                                     "(Python: cell=)")

        known = np.isin(id1, ids), np.isin(id2, ids)
        if isinstance(wall_bodies, dict) and wall_bodies:
            wl = np.fromiter(wall_bodies, dtype=np.int64, count=len(wall_bodies))
            w1, w2 = np.isin(id1, wl), np.isin(id2, wl)
        elif self.wall_map == "others":
            w1, w2 = ~known[0], ~known[1]
        else:
            w1 = w2 = np.zeros(n_rows, bool)
        for kn, wn, idn, name in ((known[0], w1, id1, "id1"), (known[1], w2, id2, "id2")):
            bad = np.flatnonzero(~kn & ~wn)
            if bad.size:
                r = int(bad[0])
                hint = ("is neither a particle nor a listed wall" if self.wall_map is not None
                        else "is not in the particle file")
                raise ReadError(p, f"body {idn[r]} ({name}) {hint}", line=first_line + r,
                                column=names.index(name) + 1,
                                expected="ids from the particle file; name wall bodies with "
                                         "walls= (a file of ids, a list, or True for every "
                                         "body not in the particle file)")
        pair = ~w1 & ~w2
        wall = w1 ^ w2
        info = {"interactions": n_rows, "pairs": int(pair.sum()), "wall_interactions":
                int(wall.sum()), "wall_wall_dropped": int((w1 & w2).sum()),
                "force_convention": "YADE Fn+Fs acts on id2; contact f = -(Fn+Fs) on i = id1"}

        # contact points, with each point moved by its particle's wrap shift
        if have_cp:
            cp = np.column_stack([col["cpx"], col["cpy"], col["cpz"]])
        else:
            cp = np.empty((n_rows, 3))
            info["contact_points"] = "rebuilt from normal and penetrationDepth (spheres)"

        contacts = None
        rows = np.flatnonzero(pair)
        if rows.size:
            r1 = match_rows(ids, id1[rows], p, "interaction", line=None)
            r2 = match_rows(ids, id2[rows], p, "interaction", line=None)
            c = cp[rows]
            if not have_cp:
                c = x[r1] + (radius[r1] - 0.5 * pen[rows])[:, None] * normal[rows]
            if self.cell is not None:
                info["branches"] = ("x2 + L*cellDist - x1, checked to be the minimum image"
                                    if cd is not None else "minimum image (no cellDist columns)")
                self._check_branches(x, r1, r2, cd[rows] if cd is not None else None, rows,
                                     radius, first_line)
                c = c + shift[r1]
            f = -F[rows]
            contacts = {"i": id1[rows], "j": id2[rows], "cx": c[:, 0], "cy": c[:, 1],
                        "cz": c[:, 2], "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]}
            if pen is not None:
                contacts["overlap"] = pen[rows]
            if normal is not None:
                contacts["nx"], contacts["ny"], contacts["nz"] = normal[rows].T

        wall_contacts = None
        rows = np.flatnonzero(wall)
        if rows.size:
            part_is_2 = w1[rows]                    # wall is id1, particle id2
            pid = np.where(part_is_2, id2[rows], id1[rows])
            wid = np.where(part_is_2, id1[rows], id2[rows])
            rp = match_rows(ids, pid, p, "interaction", line=None)
            f = np.where(part_is_2[:, None], F[rows], -F[rows])
            c = cp[rows]
            if not have_cp:
                # ScGeom's point: x1 + (r1 - d/2) n, i.e. x2 - (r2 - d/2) n seen from id2
                sgn = np.where(part_is_2, -1.0, 1.0)
                c = x[rp] + (sgn * (radius[rp] - 0.5 * pen[rows]))[:, None] * normal[rows]
            c = c + shift[rp]
            if isinstance(wall_bodies, dict) and wall_bodies:
                label = np.array([wall_bodies[int(w)] for w in wid], dtype=object)
            else:
                label = wid
            wall_contacts = {"i": pid, "wall": label, "cx": c[:, 0], "cy": c[:, 1],
                             "cz": c[:, 2], "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]}
        return contacts, wall_contacts, info

    def _check_branches(self, x_unwrapped, r1, r2, cd, rows, radius, first_line):
        """With cellDist, the branch x2 + L cellDist - x1 must be the minimum image and about
        as long as the two radii (a wrong cell= shows here)."""
        L = self.cell
        d = x_unwrapped[r2] - x_unwrapped[r1]
        mi = min_image(d, L)
        if cd is not None:
            b = d + L * cd
            reach = radius[r1] + radius[r2]
            off = np.linalg.norm(b, axis=1) > 1.5 * reach
            far = np.any(np.abs(b) >= 0.5 * L, axis=1)
            bad = np.flatnonzero(off | far | np.any(np.abs(b - mi) > 1e-9 * L, axis=1))
            if bad.size:
                k = int(bad[0])
                raise ReadError(self.contacts_path,
                                f"the branch x2 + L*cellDist - x1 of this interaction is "
                                f"{np.linalg.norm(b[k]):.6g} m long with cell= {tuple(L)} "
                                f"(radii sum {reach[k]:.6g} m)", line=first_line + int(rows[k]),
                                expected="cell= equal to O.cell.size of the run (and contacts "
                                         "shorter than half the cell)")
