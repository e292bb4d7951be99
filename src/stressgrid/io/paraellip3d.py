"""ParaEllip3d (the seed paper's own code; bbanerjee/ParSim ``ThirdParty/paraEllip3d_DEM_PD``):
ellipsoid particle files, contact files and boundary-contact files.

``sg.read("deposit_particle_003", contacts=["deposit_contact_003.p00000", ...],
walls="deposit_bdrycntc_003")``. One particle file is one snapshot.

Layouts (``Assembly::printParticle`` / ``readParticle``, ``Assembly::printContact``,
``DEMContact::write`` of ParSim's GranularSim, ``Boundary::printContactInfo`` /
``planeBoundary::printContactInfo``, ``BdryContact::print``):

- particle file: line 1 ``N``; line 2 the 29 header words; N rows ``id type a b c x y z``,
  the direction angles (radians) of the body axes a, b and c (3 each), ``vx vy vz``,
  ``wx wy wz``, ``Fx Fy Fz``, ``Mx My Mz``; then the gradation (a blank line, ``sieveNum``,
  ``percent size`` pairs, a blank line, ``ratioBA ratioCA``), which is skipped. The older serial
  ellip3d writes ``N 1`` and a container line ``cx cy cz dx dy dz`` before the header; that is
  read too (the container gives the domain).
- contact file: 28 columns ``ptcl_1 ptcl_2 point1(3) point2(3) radius_1 radius_2 penetration
  tangt_disp contact_radius R0 E0 normal_force tangt_force contact(3) normal(3) tangt(3)
  vibra_t_step impact_t_step``. ``printContact`` (one file per MPI rank, ``.pNNNNN``) puts a count
  line and the header first; GranularSim's ``DEMContact::write`` (one file, all ranks) has
  neither. Both are read, and several blocks or files may be given.
- boundary-contact file: per boundary its id, the contact count, a header
  ``pos_x ... pentr``, rows ``pos(3) normal(3) tangt(3) pentr``, and for plane boundaries a
  resultant row ``normal(3) tangt(3) pentr`` (checked against the rows).

Conventions, from the source (``Contact::contactForce``, ``Contact.h``, ``Particle::planeRBForce``,
``Particle::globalToLocal``/``localToGlobal``; tests/data/paraellip3d/README.md):

- The direction cosines ``cos(angle)`` of body axis a, b, c are the columns of the body-to-global
  rotation; they are made exactly orthonormal (polar decomposition) and converted to a unit
  quaternion, scalar first. A left-handed triple (an ellipsoid is symmetric under reversing an
  axis) has its c axis reversed, and the reader counts them.
- ``normal`` is ``normalForce``, "pointing from particle 2 to particle 1", and ``tangt`` is
  ``tgtForce``, "exerted on particle 1": ``contactForce`` adds both to ptcl_1 and subtracts them
  from ptcl_2. So the force on ptcl_1 from ptcl_2 is ``normal + tangt``, at the contact point
  ``(point1 + point2) / 2`` where the moments are applied. The contact file does not hold the
  normal damping or cohesion forces, which ``contactForce`` also applies (zero at rest).
- A pair found by two ranks (a contact across a block boundary) appears twice, possibly with
  ptcl_1 and ptcl_2 swapped; the first is kept and the second checked against it.
- A boundary row has no particle id. ``pos`` is ``pt1``, the point of the boundary plane deepest
  inside the particle, and ``normal``/``tangt`` are ``-normalForce``/``-tgtForce``, the force on
  the boundary. The force on the particle is ``-(normal + tangt)``; the particle is the one whose
  ellipsoid contains ``pos``; the contact point is the midpoint ``(pt1 + pt2)/2`` where
  ``planeRBForce`` applies the moments, ``pos + pentr/2 * normal/|normal|`` (``wall_point=
  "plane"`` gives ``pos`` itself).
- Density is ``specificG * 1000`` (``specific_gravity=2.65`` by default, the paper's value), mass
  ``density * 4/3 pi a b c``. The particle file's ``F``/``M`` are the total force and moment
  (gravity, contacts, boundaries and damping); with ``total_force=True`` (default) they give the
  data accelerations ``a = F/m`` and ``dw = I^-1 (M - w x I w)``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError, ReadError, display_name
from ._registry import register_reader
from ._text import parse_block
from .base import Reader

__all__ = ["ParaEllip3dReader", "PARTICLE_COLUMNS", "CONTACT_COLUMNS", "BOUNDARY_COLUMNS"]

PARTICLE_COLUMNS = ("id", "type", "radius_a", "radius_b", "radius_c", "position_x", "position_y",
                    "position_z", "axle_a_x", "axle_a_y", "axle_a_z", "axle_b_x", "axle_b_y",
                    "axle_b_z", "axle_c_x", "axle_c_y", "axle_c_z", "velocity_x", "velocity_y",
                    "velocity_z", "omga_x", "omga_y", "omga_z", "force_x", "force_y", "force_z",
                    "moment_x", "moment_y", "moment_z")
CONTACT_COLUMNS = ("ptcl_1", "ptcl_2", "point1_x", "point1_y", "point1_z", "point2_x",
                   "point2_y", "point2_z", "radius_1", "radius_2", "penetration", "tangt_disp",
                   "contact_radius", "R0", "E0", "normal_force", "tangt_force", "contact_x",
                   "contact_y", "contact_z", "normal_x", "normal_y", "normal_z", "tangt_x",
                   "tangt_y", "tangt_z", "vibra_t_step", "impact_t_step")
BOUNDARY_COLUMNS = ("pos_x", "pos_y", "pos_z", "normal_x", "normal_y", "normal_z", "tangt_x",
                    "tangt_y", "tangt_z", "pentr")

ORTHONORMAL_TOL = 1e-3     # largest |R - polar(R)| entry accepted from the direction angles
INSIDE_TOL = 1e-4          # a boundary point may lie this far (in ellipsoid units) outside
PIECE_BYTES = 1 << 24


def _numbers(line: bytes):
    try:
        return [float(t) for t in line.split()]
    except ValueError:
        return None


def sniff_particles(head: bytes, path) -> bool:
    lines = head.split(b"\n", 4)
    if len(lines) < 3:
        return False
    first = lines[0].split()
    if len(first) not in (1, 2) or _numbers(lines[0]) is None:
        return False
    header = lines[2] if len(first) == 2 else lines[1]
    words = header.split()
    return len(words) == 29 and words[2] == b"radius_a"


def _line_starts(path: Path, wanted):
    """Byte offsets of the 0-based lines in ``wanted`` (increasing; -1 for lines past the end)
    and the number of lines, counting newlines with numpy piece by piece."""
    wanted = np.asarray(wanted, dtype=np.int64)
    out = np.full(len(wanted), -1, dtype=np.int64)
    out[wanted == 0] = 0
    before = 0
    size = path.stat().st_size
    with open(path, "rb") as fh:
        off = 0
        last = b""
        while True:
            piece = fh.read(PIECE_BYTES)
            if not piece:
                break
            nl = np.flatnonzero(np.frombuffer(piece, np.uint8) == 10) + off
            idx = wanted - 1 - before           # newline index inside this piece
            hit = (wanted > 0) & (idx >= 0) & (idx < len(nl))
            out[hit] = nl[idx[hit]] + 1
            before += len(nl)
            off += len(piece)
            last = piece[-1:]
    out[out >= size] = -1
    return out, before + (1 if size and last != b"\n" else 0)


def _read(path: Path, start: int, end: int | None = None) -> bytes:
    with open(path, "rb") as fh:
        fh.seek(start)
        return fh.read() if end is None else fh.read(end - start)


def _ints(vals, path, lines, column, what):
    bad = np.flatnonzero(vals != np.round(vals))
    if bad.size:
        r = int(bad[0])
        raise ReadError(path, f"{what} {vals[r]!r} is not an integer", line=int(lines[r]),
                        column=column, expected=f"integer {what}s")
    return vals.astype(np.int64)


# ---------------------------------------------------------------------- particle file
def read_particle_file(path):
    """The particle rows (N, 29), the 1-based line of the first row and the container
    ``(lo, hi)`` (old ellip3d layout) or None."""
    p = Path(path)
    if p.stat().st_size == 0 or not _read(p, 0, 1 << 16).strip():
        raise ReadError(p, "the file is empty",
                        expected="a ParaEllip3d particle file (N, the 29 header words, N rows)")
    starts, nlines = _line_starts(p, [0, 1, 2, 3])
    head = _read(p, 0, int(starts[3]) if starts[3] > 0 else None).split(b"\n")
    first = head[0].split()
    domain = None
    if len(first) == 1 or (len(first) == 2 and _numbers(head[0]) is not None):
        vals = _numbers(head[0])
    else:
        vals = None
    if vals is None or vals[0] < 0 or vals[0] != int(vals[0]):
        raise ReadError(p, f"{head[0][:40].decode(errors='replace')!r} is not a particle count",
                        line=1, expected="the number of particles N on line 1")
    n = int(vals[0])
    header_line = 1
    if len(first) == 2:                     # ellip3d: "N 1", then the container line
        box = _numbers(head[1]) if len(head) > 1 else None
        if box is None or len(box) != 6:
            raise ReadError(p, "line 1 has two numbers but line 2 is not a container line",
                            line=2, expected="'cx cy cz dx dy dz' after 'N 1' (ellip3d layout), "
                                             "or 'N' alone on line 1")
        c, d = np.array(box[:3]), np.array(box[3:])
        domain = (c - d / 2, c + d / 2)
        header_line = 2
    words = head[header_line].split() if len(head) > header_line else []
    if len(words) != len(PARTICLE_COLUMNS) or words[0].lower() != b"id":
        raise ReadError(p, f"the header line has {len(words)} words", line=header_line + 1,
                        expected=f"{len(PARTICLE_COLUMNS)} words: " + " ".join(PARTICLE_COLUMNS))
    first_row = header_line + 1             # 0-based line of the first row
    (b0, b1), nlines = _line_starts(p, [first_row, first_row + n])
    if n == 0:
        return np.zeros((0, len(PARTICLE_COLUMNS))), first_row + 1, domain
    if b0 < 0:
        raise ReadError(p, f"the particle rows are truncated: 0 of {n}", line=nlines + 1,
                        expected=f"{n} rows of {len(PARTICLE_COLUMNS)} fields")
    block = _read(p, int(b0), int(b1) if b1 > 0 else None)
    try:
        rows = parse_block(block, len(PARTICLE_COLUMNS), p, first_row + 1, PARTICLE_COLUMNS)
    except ReadError as exc:
        if exc.line is None or "empty line" not in str(exc):
            raise
        have = exc.line - (first_row + 1)       # the gradation block starts with a blank line
        raise ReadError(p, f"the particle rows end after {have} of {n} (line {exc.line} is "
                           f"empty)", line=exc.line,
                        expected=f"{n} rows of {len(PARTICLE_COLUMNS)} fields, then the "
                                 f"gradation") from None
    if len(rows) < n:
        raise ReadError(p, f"the particle rows are truncated: {len(rows)} of {n}",
                        line=first_row + 1 + len(rows),
                        expected=f"{n} rows of {len(PARTICLE_COLUMNS)} fields")
    return rows, first_row + 1, domain


def rotation_from_angles(alpha_a, alpha_b, alpha_c):
    """Body-to-global rotations (n, 3, 3) from the direction angles of the body axes: columns
    ``cos(alpha)``, made orthonormal by polar decomposition; left-handed triples get their c axis
    reversed. Returns (R, deviation (n,), reversed (n,) bool)."""
    raw = np.stack([np.cos(alpha_a), np.cos(alpha_b), np.cos(alpha_c)], axis=2)
    u, _, vt = np.linalg.svd(raw)
    det = np.linalg.det(u @ vt)
    flip = det < 0
    raw[flip, :, 2] *= -1.0
    u, _, vt = np.linalg.svd(raw)
    rot = u @ vt
    dev = np.abs(rot - raw).max(axis=(1, 2)) if len(raw) else np.zeros(0)
    return rot, dev, flip


class _ContactRows:
    """The rows of one or more contact files with where each came from."""

    def __init__(self, paths):
        blocks, where = [], []
        for p in paths:
            for rows, first_line in self._blocks(Path(p)):
                blocks.append(rows)
                where.append((Path(p), first_line, len(rows)))
        self.rows = np.concatenate(blocks) if blocks else np.zeros((0, len(CONTACT_COLUMNS)))
        self.file = np.concatenate([np.full(n, k) for k, (_, _, n) in enumerate(where)]) \
            if where else np.zeros(0, np.int64)
        self.line = np.concatenate([first + np.arange(n) for _, first, n in where]) \
            if where else np.zeros(0, np.int64)
        self.paths = [w[0] for w in where]

    def where(self, r):
        return self.paths[int(self.file[r])], int(self.line[r])

    @staticmethod
    def _blocks(p: Path):
        """(rows, first 1-based line) of each block: 'count, header, rows' (printContact) or a
        headerless file (DEMContact::write)."""
        data = _read(p, 0)
        if not data.strip():
            raise ReadError(p, "the file is empty",
                            expected="a ParaEllip3d contact file (28 columns: "
                                     + " ".join(CONTACT_COLUMNS[:4]) + " ...)")
        body = data.rstrip() + b"\n"
        # header lines: a line whose first word is ptcl_1
        heads = []
        pos = body.find(b"ptcl_1")
        while pos >= 0:
            ls = body.rfind(b"\n", 0, pos) + 1
            if not body[ls:pos].strip():
                heads.append(ls)
            pos = body.find(b"ptcl_1", pos + 6)
        if not heads:
            yield parse_block(body, len(CONTACT_COLUMNS), p, 1, CONTACT_COLUMNS), 1
            return
        # each header must follow a count line; rows run to the next count line
        line_of = lambda off: body.count(b"\n", 0, off) + 1     # noqa: E731 (few blocks)
        count_starts = []
        for h in heads:
            cs = body.rfind(b"\n", 0, h - 1) + 1 if h > 0 else -1
            count_line = body[cs:h].strip() if h > 0 else b""
            vals = _numbers(count_line) if count_line else None
            if vals is None or len(vals) != 1 or vals[0] != int(vals[0]) or vals[0] < 0:
                raise ReadError(p, "the header line is not preceded by the contact count",
                                line=line_of(h), expected="a line with the number of contacts "
                                                          "before the 'ptcl_1 ptcl_2 ...' header")
            count_starts.append((cs, int(vals[0])))
        if count_starts[0][0] > 0 and body[:count_starts[0][0]].strip():
            raise ReadError(p, "rows before the first count line", line=1,
                            expected="the contact count, then the header 'ptcl_1 ptcl_2 ...'")
        for k, h in enumerate(heads):
            he = body.find(b"\n", h) + 1
            words = body[h:he].split()
            if len(words) != len(CONTACT_COLUMNS):
                raise ReadError(p, f"the header line has {len(words)} words", line=line_of(h),
                                expected=f"{len(CONTACT_COLUMNS)} words: "
                                         + " ".join(CONTACT_COLUMNS))
            end = count_starts[k + 1][0] if k + 1 < len(heads) else len(body)
            first = line_of(he)
            rows = parse_block(body[he:end], len(CONTACT_COLUMNS), p, first, CONTACT_COLUMNS)
            n = count_starts[k][1]
            if len(rows) != n:
                raise ReadError(p, f"the count line says {n} contacts but {len(rows)} rows "
                                   f"follow", line=line_of(count_starts[k][0]),
                                expected=f"{n} rows of {len(CONTACT_COLUMNS)} fields")
            yield rows, first


def read_boundary_file(path):
    """Per boundary row: boundary id, the 10 values and the 1-based line; resultant rows are
    checked against the sums of their rows."""
    p = Path(path)
    data = _read(p, 0)
    if not data.strip():
        raise ReadError(p, "the file is empty",
                        expected="a ParaEllip3d boundary-contact file (per boundary: id, count, "
                                 "header, rows)")
    lines = data.split(b"\n")               # small file: one split, then whole blocks
    ids, rows, first_lines = [], [], []
    k = 0
    nl = len(lines)

    def skip_blank(k):
        while k < nl and not lines[k].strip():
            k += 1
        return k

    def integer(k, what):
        vals = _numbers(lines[k]) if k < nl else None
        if vals is None or len(vals) != 1 or vals[0] != int(vals[0]):
            got = lines[k][:40].decode(errors="replace") if k < nl else "the end of the file"
            raise ReadError(p, f"{got!r} is not the {what}", line=k + 1,
                            expected=f"the {what} (one integer)")
        return int(vals[0])

    k = skip_blank(k)
    while k < nl:
        bid = integer(k, "boundary id")
        count = integer(k + 1, "contact count")
        words = lines[k + 2].split() if k + 2 < nl else []
        if len(words) != len(BOUNDARY_COLUMNS) or words[0] != b"pos_x":
            raise ReadError(p, f"the header line has {len(words)} words", line=k + 3,
                            expected=f"{len(BOUNDARY_COLUMNS)} words: "
                                     + " ".join(BOUNDARY_COLUMNS))
        first = k + 3
        if first + count > nl or (count and not lines[first + count - 1].strip()):
            raise ReadError(p, f"boundary {bid} is truncated", line=min(first + count, nl),
                            expected=f"{count} rows of {len(BOUNDARY_COLUMNS)} fields")
        block = b"\n".join(lines[first:first + count]) + b"\n"
        arr = parse_block(block, len(BOUNDARY_COLUMNS), p, first + 1, BOUNDARY_COLUMNS) \
            if count else np.zeros((0, len(BOUNDARY_COLUMNS)))
        if len(arr) != count:
            raise ReadError(p, f"boundary {bid} has {len(arr)} rows but its count says {count}",
                            line=first + 1, expected=f"{count} rows")
        k = first + count
        nxt = skip_blank(k)
        vals = _numbers(lines[nxt]) if nxt < nl else None
        if vals is not None and len(vals) == 7:          # planeBoundary's resultant row
            total = np.concatenate((arr[:, 3:9].sum(axis=0),
                                    [arr[:, 9].mean() if count else 0.0]))
            scale = np.abs(arr[:, 3:9]).sum() + 1e-300
            err = np.abs(np.array(vals[:6]) - total[:6]).max()
            if err > 1e-5 * scale:
                raise ReadError(p, f"the resultant row of boundary {bid} is not the sum of its "
                                   f"{count} rows", line=nxt + 1,
                                expected="normal and tangential sums of the rows, then the mean "
                                         "penetration")
            k = nxt + 1
        ids.append(np.full(count, bid, dtype=np.int64))
        rows.append(arr)
        first_lines.append(first + 1 + np.arange(count))
        k = skip_blank(k)
    cat = (lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape))  # noqa: E731
    return (cat(ids, (0,)).astype(np.int64), cat(rows, (0, len(BOUNDARY_COLUMNS))),
            cat(first_lines, (0,)).astype(np.int64))


@register_reader("paraellip3d", sniff=sniff_particles,
                 description="ParaEllip3d particle file (ellipsoids; contacts=: contact file(s), "
                             "walls=: boundary-contact file)")
class ParaEllip3dReader(Reader):
    """ParaEllip3d: one particle file, its contact file(s) and its boundary-contact file.

    Options: ``specific_gravity`` (default 2.65), ``gravity`` (default (0, 0, -9.81); ParaEllip3d
    uses its ``gravAccel`` parameter), ``duplicates`` ("check": a pair written twice must agree
    to ``duplicate_rtol``, default 1e-6; "first": keep the first silently), ``wall_point``
    ("midpoint" or "plane"), ``total_force`` (True: the particle file's F and M give the data
    accelerations).
    """

    def __init__(self, path, contacts=None, walls=None, specific_gravity=2.65,
                 gravity=(0.0, 0.0, -9.81), duplicates="check", duplicate_rtol=1e-6,
                 wall_point="midpoint", total_force=True, **options):
        many = isinstance(contacts, (list, tuple))
        super().__init__(path, None if many else contacts, walls, **options)
        self.contact_paths = [Path(c) for c in contacts] if many else (
            [self.contacts_path] if self.contacts_path is not None else [])
        for c in self.contact_paths:
            if not c.exists():
                raise InputError(f"{c}: no such file")
        if duplicates not in ("check", "first"):
            raise InputError(f"duplicates: got {duplicates!r}, expected 'check' or 'first'")
        if wall_point not in ("midpoint", "plane"):
            raise InputError(f"wall_point: got {wall_point!r}, expected 'midpoint' or 'plane'")
        try:
            self.density = float(specific_gravity) * 1000.0
        except (TypeError, ValueError):
            raise InputError(f"specific_gravity: got {specific_gravity!r}, expected a "
                             f"number") from None
        if not self.density > 0:
            raise InputError(f"specific_gravity: got {specific_gravity!r}, expected > 0")
        self.gravity = gravity
        self.duplicates = duplicates
        self.duplicate_rtol = float(duplicate_rtol)
        self.wall_point = wall_point
        self.total_force = total_force

    def _table_files(self):
        return {"particles": self.path,
                "contacts": ", ".join(str(c) for c in self.contact_paths) or None,
                "wall_contacts": self.walls_path}

    def _count_frames(self):
        return 1

    # ------------------------------------------------------------------ particles
    def _particles(self):
        p = self.path
        rows, first, domain = read_particle_file(p)
        lines = first + np.arange(len(rows))
        ids = _ints(rows[:, 0], p, lines, 1, "particle id")
        semi = rows[:, 2:5]
        rot, dev, flip = rotation_from_angles(rows[:, 8:11], rows[:, 11:14], rows[:, 14:17])
        bad = np.flatnonzero(dev > ORTHONORMAL_TOL)
        if bad.size:
            r = int(bad[0])
            raise ReadError(p, f"the axis direction angles of particle {int(ids[r])} do not "
                               f"give orthonormal axes (off by {dev[r]:.3g})", line=int(lines[r]),
                            column=9, expected="direction angles (radians) of three orthogonal "
                                               "unit axes")
        from scipy.spatial.transform import Rotation

        q = Rotation.from_matrix(rot).as_quat(scalar_first=True) if len(rot) else \
            np.zeros((0, 4))
        mass = self.density * 4.0 / 3.0 * np.pi * semi.prod(axis=1)
        part = {"id": ids, "x": rows[:, 5], "y": rows[:, 6], "z": rows[:, 7],
                "vx": rows[:, 17], "vy": rows[:, 18], "vz": rows[:, 19],
                "wx": rows[:, 20], "wy": rows[:, 21], "wz": rows[:, 22],
                "a": semi[:, 0], "b": semi[:, 1], "c": semi[:, 2],
                "q0": q[:, 0], "q1": q[:, 1], "q2": q[:, 2], "q3": q[:, 3], "mass": mass}
        if self.total_force:
            F, M, w = rows[:, 23:26], rows[:, 26:29], rows[:, 20:23]
            a = F / mass[:, None]
            chi = np.einsum("nik,nk,njk->nij", rot, mass[:, None] * semi ** 2 / 5.0, rot)
            inertia = np.trace(chi, axis1=1, axis2=2)[:, None, None] * np.eye(3) - chi
            gyro = np.cross(w, np.einsum("nij,nj->ni", inertia, w))
            dw = np.linalg.solve(inertia, (M - gyro)[:, :, None])[:, :, 0] if len(rows) else \
                np.zeros((0, 3))
            part.update(ax=a[:, 0], ay=a[:, 1], az=a[:, 2],
                        dwx=dw[:, 0], dwy=dw[:, 1], dwz=dw[:, 2])
        info = {"left_handed_axes_reversed": int(flip.sum()),
                "max_orthonormality_correction": float(dev.max()) if len(dev) else 0.0}
        return part, ids, rows, rot, domain, info

    # ------------------------------------------------------------------ contacts
    def _contacts(self, ids, semi_max):
        cr = _ContactRows(self.contact_paths)
        rows = cr.rows
        n = len(rows)
        if not n:
            return {k: np.zeros(0) for k in ("i", "j", "cx", "cy", "cz", "fx", "fy", "fz")}, {
                "contact_rows": 0, "duplicates_removed": 0}
        i = np.empty(n, np.int64)
        j = np.empty(n, np.int64)
        for col, out in ((0, i), (1, j)):
            bad = np.flatnonzero(rows[:, col] != np.round(rows[:, col]))
            if bad.size:
                path, line = cr.where(int(bad[0]))
                raise ReadError(path, f"particle id {rows[bad[0], col]!r} is not an integer",
                                line=line, column=col + 1, expected="integer particle ids")
            out[:] = rows[:, col].astype(np.int64)
        order = np.argsort(ids)
        sid = ids[order]
        for col, vals in ((1, i), (2, j)):
            pos = np.minimum(np.searchsorted(sid, vals), len(sid) - 1)
            bad = np.flatnonzero(sid[pos] != vals) if len(sid) else np.arange(len(vals))
            if bad.size:
                path, line = cr.where(int(bad[0]))
                raise ReadError(path, f"the contact names particle {int(vals[bad[0]])}, which "
                                      f"is not in the particle file {self.path.name}",
                                line=line, column=col,
                                expected="ptcl_1 and ptcl_2 among the particle file's ids")
        p1, p2 = rows[:, 2:5], rows[:, 5:8]
        c = 0.5 * (p1 + p2)
        rb = semi_max[order][np.searchsorted(sid, i)]
        off = np.abs(c - rows[:, 17:20]).max(axis=1)
        bad = np.flatnonzero(off > 1e-5 * np.maximum(np.abs(c).max(axis=1), rb))
        if bad.size:
            path, line = cr.where(int(bad[0]))
            raise ReadError(path, "contact_x, contact_y, contact_z is not the midpoint of point1 "
                                  "and point2", line=line, column=18,
                            expected="the 28 columns in printContact's order")
        f = rows[:, 20:23] + rows[:, 23:26]     # on ptcl_1: normalForce + tgtForce
        # duplicates: the same pair from two ranks, either way round
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        key = np.stack([lo, hi], axis=1)
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
        keep = np.zeros(n, bool)
        keep[first] = True
        dup = np.flatnonzero(~keep)
        if dup.size and self.duplicates == "check":
            ref = first[inverse[dup]]
            sign = np.where(i[dup] == i[ref], 1.0, -1.0)[:, None]
            df = np.linalg.norm(sign * f[dup] - f[ref], axis=1)
            scale = np.maximum(np.linalg.norm(f[ref], axis=1), 1e-300)
            dc = np.linalg.norm(c[dup] - c[ref], axis=1) / rb[ref]
            bad = np.flatnonzero((df > self.duplicate_rtol * scale) | (dc > self.duplicate_rtol))
            if bad.size:
                d, r = int(dup[bad[0]]), int(ref[bad[0]])
                path, line = cr.where(d)
                path0, line0 = cr.where(r)
                raise ReadError(path, f"the contact {int(i[d])}-{int(j[d])} is written twice "
                                      f"with different forces or points (first at "
                                      f"{path0.name}, line {line0})", line=line,
                                expected="duplicates (a pair seen by two ranks) to agree, or "
                                         "duplicates='first'")
        k = np.flatnonzero(keep)
        d = p1[k] - p2[k]                         # from particle 1 to particle 2
        dn = np.linalg.norm(d, axis=1)
        contacts = {"i": i[k], "j": j[k], "cx": c[k, 0], "cy": c[k, 1], "cz": c[k, 2],
                    "fx": f[k, 0], "fy": f[k, 1], "fz": f[k, 2], "overlap": rows[k, 10]}
        if np.all(dn > 0):
            nrm = d / dn[:, None]
            contacts.update(nx=nrm[:, 0], ny=nrm[:, 1], nz=nrm[:, 2])
        return contacts, {"contact_rows": int(n), "duplicates_removed": int(dup.size)}

    # ------------------------------------------------------------------ boundaries
    def _walls(self, ids, x, rot, semi):
        p = self.walls_path
        bid, rows, lines = read_boundary_file(p)
        if not len(rows):
            return {"i": np.zeros(0, np.int64), "wall": np.zeros(0, np.int64),
                    **{k: np.zeros(0) for k in ("cx", "cy", "cz", "fx", "fy", "fz")}}
        for col in range(rows.shape[1]):
            bad = ~(np.abs(rows[:, col]) <= 1e100)
            if bad.any():
                r = int(np.flatnonzero(bad)[0])
                raise ReadError(p, f"value {rows[r, col]:g} is not a finite number",
                                line=int(lines[r]) if lines is not None else None,
                                column=col + 1, expected="a finite number")
        pos = rows[:, 0:3]
        nrm, tan, pentr = rows[:, 3:6], rows[:, 6:9], rows[:, 9]
        # the particle whose ellipsoid contains pos
        kk = min(8, len(x))
        from scipy.spatial import cKDTree

        dist, cand = cKDTree(x).query(pos, k=kk, distance_upper_bound=semi.max() * (1 + 1e-9))
        dist, cand = dist.reshape(len(pos), kk), cand.reshape(len(pos), kk)
        valid = cand < len(x)
        cs = np.where(valid, cand, 0)
        local = np.einsum("mkji,mkj->mki", rot[cs], pos[:, None, :] - x[cs])
        form = np.where(valid, ((local / semi[cs]) ** 2).sum(axis=2), np.inf)
        best = np.argmin(form, axis=1)
        bf = form[np.arange(len(pos)), best]
        bad = np.flatnonzero(bf > 1 + INSIDE_TOL)
        if bad.size:
            r = int(bad[0])
            raise ReadError(p, f"the contact point of boundary {int(bid[r])} lies inside no "
                               f"particle of {self.path.name}", line=int(lines[r]), column=1,
                            expected="pos_x pos_y pos_z on the boundary, inside the particle "
                                     "that touches it")
        owner = cs[np.arange(len(pos)), best]
        f = -(nrm + tan)
        point = pos.copy()
        if self.wall_point == "midpoint":
            nn = np.linalg.norm(nrm, axis=1)
            unit = nrm / np.where(nn > 0, nn, 1.0)[:, None]
            point = pos + (0.5 * pentr)[:, None] * unit
        return {"i": ids[owner], "wall": bid, "cx": point[:, 0], "cy": point[:, 1],
                "cz": point[:, 2], "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]}

    # ------------------------------------------------------------------ frame
    def _read_frame(self, k):
        part, ids, rows, rot, domain, info = self._particles()
        semi = rows[:, 2:5]
        x = rows[:, 5:8]
        meta = {"source": {"format": "paraellip3d", "files": [display_name(self.path)] + [
            str(c) for c in self.contact_paths] + ([str(self.walls_path)] if self.walls_path
                                                   else []), **info}}
        if domain is not None and np.all(domain[1] > domain[0]):
            meta["domain"] = domain
        contacts = walls = None
        if self.contact_paths:
            contacts, cinfo = self._contacts(ids, semi.max(axis=1))
            meta["source"].update(cinfo)
        if self.walls_path is not None:
            walls = self._walls(ids, x, rot, semi)
            meta["walls"] = True
            meta["source"]["wall_point"] = self.wall_point
        return self._snapshot(part, contacts, walls, gravity=self.gravity, **meta)
