"""MercuryDPM: ``.data`` particle snapshots (XBalls format 14) with the ``.fstat`` contact file.

``sg.read("run.data", contacts="run.fstat", density=2650)``; ``sg.open`` gives every snapshot of a
one-file run (``.data`` and ``.fstat`` hold the same number of snapshots, matched by index and
checked by time).

Layouts (MercuryDPM ``Kernel/DPMBase.cc`` ``outputXBallsData`` / ``readNextDataFile`` /
``writeFstatHeader`` / ``readNextFStatFile``, ``Kernel/DPMBaseXBalls.icc``
``outputXBallsDataParticle``, ``Kernel/Interactions/BaseInteraction.cc`` ``writeToFStat``):

- ``.data``, 3-D: per snapshot a header ``N t xmin ymin zmin xmax ymax zmax``, then N rows
  ``x y z vx vy vz r angle_x angle_y angle_z omega_x omega_y omega_z info`` (info = the species
  index unless a driver overrides ``getInfo``); runs on more than one MPI process append
  ``isMPIParticle isPeriodicGhostParticle``, and rows with either flag set are dropped. A particle's
  id is its 0-based row index in the snapshot. The 2-D format 8 is not supported.
- ``.fstat``: per snapshot three comment lines ``# t marker`` (marker 1: the rows carry the
  contact point; 0: the legacy "centre"), ``# xmin ymin zmin xmax ymax zmax``,
  ``# rmin rmax 0 0 0 0``; then one row per contact side, 16 columns
  ``time i j cx cy cz overlap tangential_overlap f_n |f_t| nx ny nz tx ty tz``.

Conventions, from the source (see tests/data/mercury/README.md for the lines):

- An interaction between P and I stores ``force_``, which ``computeInternalForce`` and
  ``computeForcesDueToWalls`` add to P (and subtract from I), and ``normal_``, a unit vector from
  I to P (``setNormal``; ``getInteractionWith`` sets it to ``(x_P - x_I)/|x_P - x_I|`` for pairs,
  and minus the wall's outward normal for walls). ``writeToFStat`` prints ``f_n = force_ . normal_``
  and ``|f_t|`` with ``t = f_t/|f_t|``.
- A particle–particle interaction is written twice: the P row with ``(normal_, t)`` and the I row
  (unless I is fixed or a periodic ghost) with ``(-normal_, -t)``. So on every pair row the force
  on the row's first particle is ``f_n n + |f_t| t``, and ``n`` points from the second particle to
  the first. One row per pair is kept (``j > i``, as ``readNextFStatFile`` keeps
  ``indexI >= indexP``); the mirror row is checked against it.
- A wall row (``j = -wallIndex - 1``) is written once, with ``n`` and ``t`` flipped (the source's
  "old bug" comment), so the force on the particle is ``-(f_n n + |f_t| t)``; ``n`` there points
  from the particle to the wall.
- Legacy files (marker 0) print the midpoint of the two centres (pairs) or the point on the wall
  (walls) instead of the contact point; the contact point is then rebuilt for spheres as
  ``x_i - (r_i - overlap/2) n`` (pairs) or ``x_i + (r_i - overlap/2) n`` (walls), and the reader
  says so in ``meta["source"]``.
- ``.data`` has no masses: ``density=`` (kg/m^3, or ``{species: density}``) is required.
"""

from __future__ import annotations

import mmap
from pathlib import Path

import numpy as np

from ..geometry import min_image, wrap_into
from ..errors import InputError, ReadError, display_name
from ._registry import register_reader
from ._text import parse_block
from .base import Reader

__all__ = ["MercuryReader", "DATA_COLUMNS", "FSTAT_COLUMNS"]

DATA_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "r", "angle_x", "angle_y", "angle_z",
                "omega_x", "omega_y", "omega_z", "species")
MPI_COLUMNS = ("isMPIParticle", "isPeriodicGhostParticle")
FSTAT_COLUMNS = ("time", "i", "j", "cx", "cy", "cz", "overlap", "tangential_overlap", "f_n",
                 "f_t", "nx", "ny", "nz", "tx", "ty", "tz")

PIECE_BYTES = 1 << 24
UNPAIRED_MODES = ("error", "keep")


def _numbers(line: bytes):
    try:
        return [float(t) for t in line.split()]
    except ValueError:
        return None


def sniff_data(head: bytes, path) -> bool:
    lines = head.split(b"\n", 2)
    if len(lines) < 3:
        return False
    h, row = _numbers(lines[0]), _numbers(lines[1])
    return (h is not None and row is not None and len(h) == 8 and h[0] >= 0
            and h[0] == int(h[0]) and len(row) in (14, 16))


def _read_line(mm, start):
    end = mm.find(b"\n", start)
    return mm[start:end if end >= 0 else len(mm)]


def _is_blank_tail(path: Path, start: int) -> bool:
    with open(path, "rb") as fh:
        fh.seek(start)
        while True:
            chunk = fh.read(1 << 20)
            if not chunk:
                return True
            if chunk.strip():
                return False


def _read_bytes(path: Path, start: int, end: int) -> bytes:
    with open(path, "rb") as fh:
        fh.seek(start)
        return fh.read(end - start)


def _pieces(fh):
    """(byte offset, uint8 array) of successive pieces of an open file."""
    off = 0
    while True:
        piece = fh.read(PIECE_BYTES)
        if not piece:
            return
        yield off, np.frombuffer(piece, np.uint8)
        off += len(piece)


class DataFile:
    """A MercuryDPM ``.data`` file: the byte offset of every snapshot's header line.

    A header says how many rows follow, so the next header is found by counting newlines
    (numpy, piece by piece); nothing is parsed but the headers.
    """

    def __init__(self, path):
        self.path = p = Path(path)
        self.size = size = p.stat().st_size
        if size == 0 or _is_blank_tail(p, 0):
            raise ReadError(p, "the file is empty",
                            expected="a MercuryDPM .data file (header 'N t xmin ymin zmin xmax "
                                     "ymax zmax', then N rows)")
        self.offsets, self.lines, self.counts, self.times, self.domains = [], [], [], [], []
        self.row_ends = []
        with open(p, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            target = self._header(mm, 0, 0)          # 0-based line of the next header
            before = 0                               # newlines before the current piece
            for off, buf in _pieces(fh):
                if target is None:
                    break
                nl = np.flatnonzero(buf == 10)
                while target is not None and target - 1 < before + len(nl):
                    start = off + int(nl[target - 1 - before]) + 1
                    self.row_ends.append(start)
                    target = self._header(mm, target, start) if start < size else None
                before += len(nl)
            lines_total = before + (0 if mm[size - 1:size] == b"\n" else 1)
        if target is not None and target > lines_total:
            k = len(self.offsets) - 1
            have = lines_total - self.lines[k]
            raise ReadError(p, f"snapshot {k} (t = {self.times[k]:.10g}) is truncated: "
                               f"{have} of {self.counts[k]} rows", line=lines_total + 1,
                            expected=f"{self.counts[k]} rows of {len(DATA_COLUMNS)} fields")
        if len(self.row_ends) < len(self.offsets):
            self.row_ends.append(size)

    def _header(self, mm, k, start):
        """Parse the header on 0-based line k at byte ``start``; the next header's line, or
        None at the end (only blank lines left)."""
        p = self.path
        line = _read_line(mm, start)
        if not line.strip():
            if _is_blank_tail(p, start):
                return None
            raise ReadError(p, "found an empty line where a snapshot header was expected",
                            line=k + 1, expected="'N t xmin ymin zmin xmax ymax zmax'")
        vals = _numbers(line)
        if vals is None or len(vals) not in (6, 8):
            raise ReadError(p, f"{line[:60].decode(errors='replace')!r} is not a snapshot "
                               f"header", line=k + 1,
                            expected="'N t xmin ymin zmin xmax ymax zmax' (3-D format 14)")
        if len(vals) == 6:
            raise ReadError(p, "this is a 2-D (format 8) .data file, which is not supported",
                            line=k + 1,
                            expected="a 3-D run (header 'N t xmin ymin zmin xmax ymax zmax')")
        n = vals[0]
        if n < 0 or n != int(n):
            raise ReadError(p, f"the particle count {line.split()[0].decode()!r} is not a "
                               f"non-negative integer", line=k + 1, column=1,
                            expected="N t xmin ymin zmin xmax ymax zmax")
        if self.times and vals[1] < self.times[-1]:
            raise ReadError(p, f"snapshot time {vals[1]:.10g} follows {self.times[-1]:.10g}: "
                               f"snapshots out of order", line=k + 1, column=2,
                            expected="increasing times (two runs appended to one file?)")
        self.offsets.append(start)
        self.lines.append(k + 1)
        self.counts.append(int(n))
        self.times.append(vals[1])
        self.domains.append((np.array(vals[2:5]), np.array(vals[5:8])))
        return k + 1 + int(n)

    def __len__(self):
        return len(self.offsets)

    def rows(self, k):
        """Rows of snapshot k: (array (N, 14 or 16), first row's 1-based line number)."""
        p = self.path
        block = _read_bytes(p, self.offsets[k], self.row_ends[k])
        first_nl = block.find(b"\n")
        body = block[first_nl + 1:] if first_nl >= 0 else b""
        line = self.lines[k] + 1
        if self.counts[k] == 0:
            return np.zeros((0, len(DATA_COLUMNS))), line
        head = body.split(b"\n", 1)[0]
        ncols = len(head.split())
        if ncols not in (14, 16):
            raise ReadError(p, f"found {ncols} fields", line=line,
                            expected="14 fields (" + " ".join(DATA_COLUMNS) + "), or 16 in MPI "
                                     "runs (+ " + " ".join(MPI_COLUMNS) + ")")
        names = DATA_COLUMNS + (MPI_COLUMNS if ncols == 16 else ())
        return parse_block(body, ncols, p, line, names), line


class FstatFile:
    """A MercuryDPM ``.fstat`` file: the byte offsets of every snapshot's three '#' lines.

    The lines that start with '#' are found with numpy, piece by piece; consecutive ones form a
    snapshot header, which must have exactly three.
    """

    def __init__(self, path):
        self.path = p = Path(path)
        self.size = p.stat().st_size
        if self.size == 0 or _is_blank_tail(p, 0):
            raise ReadError(p, "the file is empty",
                            expected="a MercuryDPM .fstat file (3 '#' lines per snapshot, then "
                                     "16-column contact rows)")
        lines, offsets = [], []
        with open(p, "rb") as fh:
            if fh.read(1) != b"#":
                raise ReadError(p, "does not start with a '#' comment line", line=1,
                                expected="'# t 1', the first of the 3 header lines of a snapshot")
            fh.seek(0)
            before = 0
            pending = (0, 0)             # (absolute offset, 0-based line) of a line start
            for off, buf in _pieces(fh):
                nl = np.flatnonzero(buf == 10)
                starts = nl + 1
                lineno = before + 1 + np.arange(len(nl), dtype=np.int64)
                if pending is not None:
                    starts = np.concatenate(([pending[0] - off], starts))
                    lineno = np.concatenate(([pending[1]], lineno))
                inside = starts < len(buf)
                pending = None
                if len(starts) and not inside[-1]:   # a line starts right after this piece
                    pending = (off + int(starts[-1]), int(lineno[-1]))
                starts, lineno = starts[inside], lineno[inside]
                hit = buf[starts] == ord("#")
                lines.append(lineno[hit])
                offsets.append(starts[hit].astype(np.int64) + off)
                before += len(nl)
        cl = np.concatenate(lines)
        co = np.concatenate(offsets)
        brk = np.flatnonzero(np.diff(cl) != 1) + 1
        g_start = np.concatenate(([0], brk)).astype(np.int64)
        g_len = np.diff(np.concatenate((g_start, [len(cl)])))
        bad = np.flatnonzero(g_len != 3)
        if bad.size:
            g = int(bad[0])
            raise ReadError(p, f"a snapshot header has {int(g_len[g])} '#' lines",
                            line=int(cl[g_start[g]]) + 1,
                            expected="exactly 3 ('# t marker', '# xmin ... zmax', '# rmin rmax "
                                     "...')")
        self.header_offsets = co[g_start]
        self.header_lines = cl[g_start] + 1          # 1-based

    def __len__(self):
        return len(self.header_offsets)

    def frame(self, k):
        """(time, marker, rows (n, 16), first data line) of snapshot k."""
        p = self.path
        start = int(self.header_offsets[k])
        end = int(self.header_offsets[k + 1]) if k + 1 < len(self) else self.size
        parts = _read_bytes(p, start, end).split(b"\n", 3)
        line0 = int(self.header_lines[k])
        first = parts[0].lstrip(b"#").split()
        try:
            time = float(first[0])
        except (IndexError, ValueError):
            raise ReadError(p, f"{parts[0][:40].decode(errors='replace')!r} does not give the "
                               f"snapshot time", line=line0, expected="'# t marker'") from None
        marker = 1
        if len(first) > 1:
            try:
                marker = int(float(first[1]))
            except ValueError:
                marker = None
        if marker not in (0, 1):
            raise ReadError(p, f"the contact-point marker {first[1].decode()!r} is not 0 or 1",
                            line=line0, expected="'# t 1' (contact points) or '# t 0' (legacy "
                                                 "centres)")
        body = parts[3] if len(parts) > 3 else b""
        rows = parse_block(body, len(FSTAT_COLUMNS), p, line0 + 3, FSTAT_COLUMNS)
        return time, marker, rows, line0 + 3


def _density_of(density, species, path, first_line):
    if density is None:
        raise InputError(f"{path}: MercuryDPM .data files hold no masses; pass density= "
                         f"(kg/m^3, one number or {{species: density}})")
    if isinstance(density, dict):
        table = {}
        for key, val in density.items():
            try:
                table[int(key)] = float(val)
            except (TypeError, ValueError):
                raise InputError(f"density: got {key!r}: {val!r}, expected integer species "
                                 f"indices mapped to densities in kg/m^3") from None
        sp = species.astype(np.int64)
        keys = np.array(sorted(table), dtype=np.int64)
        vals = np.array([table[k] for k in keys])
        pos = np.minimum(np.searchsorted(keys, sp), max(len(keys) - 1, 0))
        ok = (keys[pos] == sp) if len(keys) else np.zeros(len(sp), bool)
        if not np.all(ok):
            r = int(np.flatnonzero(~ok)[0])
            raise ReadError(path, f"particle row {r} has species {int(sp[r])}, which density= "
                                  f"does not list ({', '.join(map(str, keys))})",
                            line=first_line + r, column=14,
                            expected="a density for every species")
        rho = vals[pos]
    else:
        try:
            rho = np.full(len(species), float(density))
        except (TypeError, ValueError):
            raise InputError(f"density: got {density!r}, expected a number (kg/m^3) or "
                             f"{{species: density}}") from None
    bad = np.flatnonzero(~(rho > 0) | ~np.isfinite(rho))
    if bad.size:
        raise InputError(f"density: got {rho[bad[0]]!r}, expected a positive density in kg/m^3")
    return rho


def _periodic_axes(periodic, data_path):
    """``(lo, hi) or None per axis`` spec: 3 bools from ``"xz"``, a sequence of 3 bools, or the
    .restart file's ``PeriodicBoundary`` lines (with their distances) when ``periodic`` is None."""
    if periodic is None:
        restart = Path(str(data_path)).with_suffix(".restart")
        return _restart_periodic(restart) if restart.exists() else None
    if isinstance(periodic, str):
        axes = periodic.replace(",", "").lower()
        if not axes or set(axes) - set("xyz"):
            raise InputError(f"periodic: got {periodic!r}, expected the periodic axes, e.g. 'x' "
                             f"or 'xz' (CLI --periodic x,z)")
        return {"xyz".index(a): None for a in axes}
    try:
        flags = [bool(b) for b in periodic]
    except TypeError:
        flags = []
    if len(flags) != 3:
        raise InputError(f"periodic: got {periodic!r}, expected axes such as 'xz' or 3 booleans")
    return {a: None for a in range(3) if flags[a]} or None


def _restart_periodic(restart):
    """``{axis: (left, right)}`` from the ``PeriodicBoundary ... normal nx ny nz ...
    distanceLeft l distanceRight r`` lines of a MercuryDPM .restart file."""
    out = {}
    with open(restart, "r", errors="replace") as fh:
        for n, line in enumerate(fh, 1):
            w = line.split()
            if not w or w[0] != "PeriodicBoundary":
                continue
            try:
                normal = [float(v) for v in w[w.index("normal") + 1:w.index("normal") + 4]]
                left = float(w[w.index("distanceLeft") + 1])
                right = float(w[w.index("distanceRight") + 1])
            except (ValueError, IndexError):
                raise ReadError(restart, "a PeriodicBoundary line without normal, "
                                         "distanceLeft and distanceRight", line=n,
                                expected="PeriodicBoundary id K normal nx ny nz ... distanceLeft "
                                         "l distanceRight r ...") from None
            axis = int(np.argmax(np.abs(normal)))
            if sorted(np.abs(normal)) != [0.0, 0.0, 1.0]:
                raise ReadError(restart, f"a PeriodicBoundary with normal {normal}; stressgrid "
                                         f"reads periodic boundaries along x, y or z only",
                                line=n, expected="normal 1 0 0, 0 1 0 or 0 0 1")
            out[axis] = (left, right) if normal[axis] > 0 else (-right, -left)
    return out or None


def _ghosts(arr, keep, axes, lo, hi, path, first_line):
    """Row of the real particle of every .data row (itself when real), and the mask of ghosts:
    rows outside [lo, hi) on a periodic axis, matched to the real row at their position less
    whole periods."""
    from scipy.spatial import cKDTree

    x = arr[:, :3]
    period = np.zeros(3)
    outside = np.zeros(len(arr), bool)
    for a in axes:
        period[a] = hi[a] - lo[a]
        outside |= (x[:, a] < lo[a]) | (x[:, a] >= hi[a])
    ghost = keep & outside
    real = np.flatnonzero(keep & ~outside)
    real_of = np.full(len(arr), -1, np.int64)
    real_of[keep] = np.flatnonzero(keep)
    g = np.flatnonzero(ghost)
    if g.size:
        wrapped = wrap_into(x, lo, period)
        dist, hit = cKDTree(wrapped[real]).query(wrapped[g])
        tol = 1e-9 * float(period.max())
        bad = np.flatnonzero(dist > tol)
        if bad.size:
            r = int(g[bad[0]])
            raise ReadError(path, f"particle row {r} lies outside the domain on a periodic axis "
                                  f"but no particle sits one period away (a periodic ghost "
                                  f"without its real particle)", line=first_line + r,
                            expected="the real particle of each periodic ghost in the snapshot")
        real_of[g] = real[hit]
    return real_of, ghost, period


@register_reader("mercury", extensions=(".data",), sniff=sniff_data,
                 description="MercuryDPM .data (3-D format 14; density= required) + contacts=: "
                             ".fstat (pairs written twice, walls j<0)")
class MercuryReader(Reader):
    """MercuryDPM ``.data`` snapshots with their ``.fstat`` contacts.

    Options: ``density`` (kg/m^3, or ``{species: kg/m^3}``; required), ``gravity`` (the files do
    not record it; default (0, 0, -9.81)), ``unpaired`` ("error": every pair row must have its
    mirror row, as in a run without fixed particles or periodic ghosts; "keep": accept single
    rows, each giving the force on its first particle), ``wall_names`` (a sequence or mapping from
    wall index to a label; default the index), ``periodic`` (the periodic axes, e.g. ``"x"`` or
    ``"xz"``, with the period from the .data header's domain; default: the ``PeriodicBoundary``
    lines of ``<name>.restart`` beside the .data file when it exists, else none).

    Periodic runs: a serial MercuryDPM writes its periodic ghosts (copies of particles near a
    periodic face, shifted by one period) as .data rows of their own, and a contact of a real
    particle with a ghost as one .fstat row naming the ghost. The reader takes the particles
    outside the domain on a periodic axis as ghosts, maps each to its real particle (the one at
    its position less whole periods), and reads the contact as one between real particles, its
    branch vector by the minimum image.
    """

    def __init__(self, path, contacts=None, walls=None, density=None,
                 gravity=(0.0, 0.0, -9.81), unpaired="error", wall_names=None, periodic=None,
                 **options):
        super().__init__(path, contacts, walls, **options)
        self.periodic = _periodic_axes(periodic, self.path)
        if walls is not None:
            raise InputError("walls=: MercuryDPM wall contacts are the .fstat rows with j < 0; "
                             "pass the .fstat file as contacts= only")
        if unpaired not in UNPAIRED_MODES:
            raise InputError(f"unpaired: got {unpaired!r}, expected 'error' or 'keep'")
        if density is None:
            raise InputError(f"{self.path}: MercuryDPM .data files hold no masses; pass "
                             f"density= (kg/m^3, one number or {{species: density}})")
        self.density = density
        self.gravity = gravity
        self.unpaired = unpaired
        self.wall_names = wall_names
        self.data = DataFile(self.path)
        self.fstat = FstatFile(self.contacts_path) if self.contacts_path else None
        if self.fstat is not None and len(self.fstat) != len(self.data):
            raise ReadError(self.contacts_path, f"has {len(self.fstat)} snapshots but "
                                                f"{self.path.name} has {len(self.data)}",
                            expected="one .fstat snapshot per .data snapshot")

    def _table_files(self):
        return {"particles": self.path, "contacts": self.contacts_path,
                "wall_contacts": self.contacts_path}

    def _count_frames(self):
        return len(self.data)

    # ------------------------------------------------------------------ particles
    def _particles(self, k):
        arr, first_line = self.data.rows(k)
        n = len(arr)
        index = np.arange(n, dtype=np.int64)
        keep = np.ones(n, bool)
        if arr.shape[1] == 16:
            keep = (arr[:, 14] == 0) & (arr[:, 15] == 0)
        self._real_of = None
        if self.periodic:
            lo, hi = self._periodic_box(k)
            self._real_of, ghost, self._period = _ghosts(arr, keep, self.periodic, lo, hi,
                                                         self.path, first_line)
            self._n_ghosts = int(ghost.sum())
            keep = keep & ~ghost
        rho = _density_of(self.density, arr[:, 13], self.path, first_line)
        r = arr[:, 6]
        particles = {"id": index[keep], "x": arr[keep, 0], "y": arr[keep, 1], "z": arr[keep, 2],
                     "vx": arr[keep, 3], "vy": arr[keep, 4], "vz": arr[keep, 5],
                     "wx": arr[keep, 10], "wy": arr[keep, 11], "wz": arr[keep, 12],
                     "radius": r[keep], "mass": rho[keep] * 4.0 / 3.0 * np.pi * r[keep] ** 3}
        return particles, arr, keep, first_line

    def _periodic_box(self, k):
        """The domain, with the periodic axes' bounds from the .restart file where it gives
        them, else from the .data header."""
        lo, hi = (np.array(v, dtype=float) for v in self.data.domains[k])
        for a, bounds in self.periodic.items():
            if bounds is not None:
                lo[a], hi[a] = bounds
            if not hi[a] > lo[a]:
                raise ReadError(self.path, f"snapshot {k}: the domain along {'xyz'[a]} is "
                                           f"{lo[a]:g}..{hi[a]:g}, which gives no period",
                                expected="xmin < xmax on a periodic axis (the header's domain)")
        return lo, hi

    # ------------------------------------------------------------------ contacts
    def _contacts(self, k, arr, keep):
        fs = self.fstat
        p = fs.path
        time, marker, rows, first = fs.frame(k)
        t_data = self.data.times[k]
        if not np.isclose(time, t_data, rtol=1e-9, atol=0.0):
            raise ReadError(p, f"snapshot {k} is at t = {time:.10g} but snapshot {k} of "
                               f"{self.path.name} is at t = {t_data:.10g}",
                            line=int(fs.header_lines[k]), column=2,
                            expected="the same snapshot times in .data and .fstat")
        n_all = len(arr)
        line_no = first + np.arange(len(rows))
        i = rows[:, 1]
        j = rows[:, 2]
        for col, vals in ((2, i), (3, j)):
            badint = np.flatnonzero(vals != np.round(vals))
            if badint.size:
                r = int(badint[0])
                raise ReadError(p, f"particle index {float(vals[r]):g} is not an integer",
                                line=int(line_no[r]), column=col,
                                expected="integer indices (walls: j = -wallIndex-1)")
        i = i.astype(np.int64)
        j = j.astype(np.int64)
        for col, vals, what in ((2, i, "i"), (3, j, "j")):
            out = np.flatnonzero((vals >= n_all) | ((vals < 0) if what == "i" else False))
            if out.size:
                r = int(out[0])
                raise ReadError(p, f"contact row names particle index {int(vals[r])}, which is "
                                   f"not in snapshot {k} of {self.path.name} "
                                   f"({n_all} particles, indices 0..{n_all - 1})",
                                line=int(line_no[r]), column=col,
                                expected="particle indices of the same snapshot's .data rows")
        c = rows[:, 3:6]
        overlap = rows[:, 6]
        fn = rows[:, 8]
        ft = rows[:, 9]
        nrm = rows[:, 10:13]
        tan = rows[:, 13:16]
        f_row = fn[:, None] * nrm + ft[:, None] * tan   # pairs: force on the row's particle i
        wall = j < 0
        pair = ~wall
        if self._real_of is not None:
            # a contact with a periodic ghost is one with the ghost's real particle; rows owned
            # by a ghost repeat the real particle's row (see the class docstring)
            mapped = self._real_of[np.where(pair, j, 0)]
            j = np.where(pair & keep[i] & (mapped >= 0), mapped, j)
        # rows owned by dropped (MPI / periodic ghost) particles belong to another process
        owner_real = keep[i]
        partner_ghost = pair & owner_real & ~keep[np.where(pair, j, 0)]
        if partner_ghost.any():
            r = int(np.flatnonzero(partner_ghost)[0])
            raise ReadError(p, f"contact of particle {int(i[r])} with particle {int(j[r])}, an "
                               f"MPI or periodic-ghost copy in the .data snapshot, whose real "
                               f"particle is unknown", line=int(line_no[r]), column=3,
                            expected="contacts between real particles")
        pair &= owner_real
        wall &= owner_real
        pr = np.flatnonzero(pair)
        lo = np.minimum(i[pr], j[pr])
        hi = np.maximum(i[pr], j[pr])
        key = lo * n_all + hi
        order = np.argsort(key, kind="stable")
        ks = key[order]
        uniq, start, count = np.unique(ks, return_index=True, return_counts=True)
        if np.any(count > 2):
            g = int(np.flatnonzero(count > 2)[0])
            r = int(pr[order[start[g] + 2]])
            raise ReadError(p, f"the contact of particles {int(lo[order[start[g]]])} and "
                               f"{int(hi[order[start[g]]])} has more than two rows",
                            line=int(line_no[r]),
                            expected="two rows per particle pair (P->I, I->P)")
        two = np.flatnonzero(count == 2)
        a_rows = pr[order[start[two]]]
        b_rows = pr[order[start[two] + 1]]
        same_dir = i[a_rows] == i[b_rows]
        if same_dir.any():
            g = int(np.flatnonzero(same_dir)[0])
            raise ReadError(p, f"the contact {int(i[a_rows[g]])}->{int(j[a_rows[g]])} is "
                               f"written twice the same way round", line=int(line_no[b_rows[g]]),
                            expected="the second row of a pair as I->P (indices swapped)")
        self._check_mirrors(p, a_rows, b_rows, c, fn, ft, overlap, nrm, tan, line_no,
                            None if self._real_of is None else self._period)
        one = np.flatnonzero(count == 1)
        single = pr[order[start[one]]]
        if single.size and self.unpaired == "error":
            r = int(single[0])
            raise ReadError(p, f"the contact row {int(i[r])}->{int(j[r])} has no mirror row "
                               f"{int(j[r])}->{int(i[r])}", line=int(line_no[r]),
                            expected="two rows per pair (unpaired='keep' accepts single rows, "
                                     "as written for fixed particles; a periodic run needs "
                                     "periodic='x' or the like, CLI --periodic x)")
        # keep the row whose first index is the lower one (readNextFStatFile keeps I >= P)
        first_rows = np.where(i[a_rows] < i[b_rows], a_rows, b_rows)
        kept = np.sort(np.concatenate((first_rows, single)))
        x = np.column_stack([arr[:, 0], arr[:, 1], arr[:, 2]])
        rad = arr[:, 6]
        ci, cj = i[kept], j[kept]
        cp = c[kept]
        n_ij = -nrm[kept]                      # docs/formulas.md: unit normal from i to j
        if marker == 0:
            cp = x[ci] + (rad[ci] - 0.5 * overlap[kept])[:, None] * n_ij
        contacts = {"i": ci, "j": cj, "cx": cp[:, 0], "cy": cp[:, 1], "cz": cp[:, 2],
                    "fx": f_row[kept, 0], "fy": f_row[kept, 1], "fz": f_row[kept, 2],
                    "overlap": overlap[kept], "nx": n_ij[:, 0], "ny": n_ij[:, 1],
                    "nz": n_ij[:, 2]}
        wr = np.flatnonzero(wall)
        widx = -j[wr] - 1
        fw = -f_row[wr]                         # wall rows: n and t flipped ("old bug")
        wp = c[wr]
        if marker == 0:
            wp = x[i[wr]] + (rad[i[wr]] - 0.5 * overlap[wr])[:, None] * nrm[wr]
        walls = {"i": i[wr], "wall": self._wall_labels(widx), "cx": wp[:, 0], "cy": wp[:, 1],
                 "cz": wp[:, 2], "fx": fw[:, 0], "fy": fw[:, 1], "fz": fw[:, 2]}
        info = {"contact_points": "from the .fstat rows" if marker == 1 else
                "rebuilt from radii, overlaps and normals (legacy marker 0 .fstat)",
                "pair_rows": int(len(pr)), "pairs": int(len(kept)),
                "single_rows": int(len(single)), "wall_rows": int(len(wr))}
        return contacts, walls, info

    @staticmethod
    def _check_mirrors(p, a, b, c, fn, ft, overlap, nrm, tan, line_no, period=None):
        """The I->P row must repeat the P->I row with n and t reversed (the contact points of a
        contact across a periodic face may differ by whole periods)."""
        if not len(a):
            return
        scale = np.maximum(np.abs(fn[a]) + np.abs(ft[a]), np.finfo(float).tiny)
        dc = c[a] - c[b]
        if period is not None:
            dc = min_image(dc, period)
        checks = (
            ("contact point", np.abs(dc).max(axis=1),
             1e-9 * np.maximum(np.abs(c[a]).max(axis=1), 1e-300)),
            ("f_n", np.abs(fn[a] - fn[b]), 1e-9 * scale),
            ("|f_t|", np.abs(ft[a] - ft[b]), 1e-9 * scale),
            ("overlap", np.abs(overlap[a] - overlap[b]), 1e-9 * np.abs(overlap[a]) + 1e-300),
            ("normal (reversed)", np.abs(nrm[a] + nrm[b]).max(axis=1), np.full(len(a), 1e-8)),
            ("tangent (reversed)", np.abs(tan[a] + tan[b]).max(axis=1), np.full(len(a), 1e-8)),
        )
        for what, err, tol in checks:
            bad = np.flatnonzero(err > tol)
            if bad.size:
                g = int(bad[0])
                raise ReadError(p, f"the mirror row of the contact on line {int(line_no[a[g]])} "
                                   f"has a different {what}", line=int(line_no[b[g]]),
                                expected="the I->P row to repeat the P->I row with -n and -t")

    def _wall_labels(self, widx):
        names = self.wall_names
        if names is None:
            return widx.astype(np.int64)
        if isinstance(names, dict):
            table = names
        else:
            table = dict(enumerate(names))
        missing = [int(w) for w in np.unique(widx) if int(w) not in table]
        if missing:
            raise InputError(f"wall_names: no name for wall index {missing[0]} (the .fstat rows "
                             f"with j = {-missing[0] - 1})")
        return np.array([table[int(w)] for w in widx], dtype=object)

    # ------------------------------------------------------------------ frame
    def _read_frame(self, k):
        particles, arr, keep, _ = self._particles(k)
        lo, hi = self._periodic_box(k) if self.periodic else self.data.domains[k]
        meta = {"time": self.data.times[k]}
        if np.all(hi > lo):
            meta["domain"] = (lo, hi)
        if self.periodic:
            meta["domain"] = (lo, hi)
            meta["periodic"] = tuple(a in self.periodic for a in range(3))
        source = {"format": "mercury", "files": [display_name(f) for f in (self.path, self.contacts_path)
                                                  if f is not None], "frame": k,
                  "ids": "0-based row index in the .data snapshot"}
        contacts = walls = None
        if self.fstat is not None:
            contacts, walls, info = self._contacts(k, arr, keep)
            source.update(info)
            meta["walls"] = bool(len(walls["i"]))
        if arr.shape[1] == 16:
            source["dropped_ghost_rows"] = int((~keep).sum())
        if self.periodic:
            source["periodic_ghost_rows"] = self._n_ghosts
        meta["source"] = source
        return self._snapshot(particles, contacts, walls,
                              f" (snapshot {k}, t = {self.data.times[k]:.10g})",
                              gravity=self.gravity, **meta)
