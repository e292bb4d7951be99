"""Text dumps: a byte-offset index of frames, and a vectorised parser of numeric blocks.

LAMMPS and LIGGGHTS ``dump custom`` / ``dump local`` files are sequences of frames::

    ITEM: TIMESTEP            (optionally preceded by ITEM: UNITS / ITEM: TIME)
    <step>
    ITEM: NUMBER OF ATOMS     (or ENTRIES)
    <n>
    ITEM: BOX BOUNDS pp ff ff (and xy xz yz for triclinic)
    <lo> <hi> [tilt]          x3
    ITEM: ATOMS <names...>    (or ENTRIES)
    <n rows>

The index records where each frame starts (one pass of ``bytes.find``, no per-line work);
frame k is then read by seeking to it. Numeric blocks are parsed by pandas' C reader after one
compiled pass over the bytes that checks every line has the expected number of fields.
"""

from __future__ import annotations

import io
import mmap
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import pandas as pd

from ..errors import ReadError

__all__ = ["DumpFrame", "index_frames", "read_dump_frame", "parse_block"]


@numba.njit(cache=True, nogil=True)
def _field_counts(buf, ncols):
    """One pass over the bytes of a block.

    Returns ``(lines, bad, bad_count, layout)``: the number of lines, the first line (0-based)
    whose field count differs from ``ncols`` (-1 if none) and its count, and the layout:
    0 = fields separated by single spaces, 1 = the same with one trailing space on every line,
    2 = anything else (tabs, runs of spaces, leading spaces, CR).
    """
    line = 0
    fields = 0
    in_tok = False
    bad = -1
    bad_count = 0
    messy = False
    trailing = 0
    prev = 10
    n = buf.shape[0]
    for k in range(n):
        c = buf[k]
        if c == 10:  # newline
            if in_tok:
                fields += 1
                in_tok = False
            elif prev == 32:
                trailing += 1
            if fields != ncols and bad < 0:
                bad = line
                bad_count = fields
            line += 1
            fields = 0
        elif c == 32 or c == 9 or c == 13:
            if c != 32 or prev == 32 or prev == 10:
                messy = True
            if in_tok:
                fields += 1
                in_tok = False
        else:
            in_tok = True
        prev = c
    if in_tok:
        fields += 1
    if fields > 0 or (n > 0 and buf[n - 1] != 10):
        if fields != ncols and bad < 0:
            bad = line
            bad_count = fields
        line += 1
        messy = True
    layout = 2
    if not messy:
        if trailing == 0:
            layout = 0
        elif trailing == line:
            layout = 1
    return line, bad, bad_count, layout


def parse_block(data: bytes, ncols: int, path, first_line: int, names=None) -> np.ndarray:
    """Parse ``data`` (whitespace-separated numbers, one row a line) into ``(rows, ncols)``.

    ``first_line`` is the 1-based file line of the block's first row, for error messages.
    """
    if not data.strip():
        return np.zeros((0, ncols))
    buf = np.frombuffer(data, dtype=np.uint8)
    nlines, bad, count, layout = _field_counts(buf, ncols)
    if bad >= 0:
        what = "an empty line" if count == 0 else f"{count} fields"
        raise ReadError(path, f"found {what}", line=first_line + bad,
                        expected=f"{ncols} fields" + (f" ({' '.join(names)})" if names else ""))
    special = b"n" in data or b"N" in data          # nan / inf need pandas' NA handling
    opts = dict(header=None, engine="c", dtype=np.float64)
    if layout == 2:
        opts.update(sep=r"\s+", names=list(range(ncols)))
    else:
        opts.update(sep=" ", names=list(range(ncols + layout)), usecols=list(range(ncols)))
    if special:
        opts.update(na_filter=True, keep_default_na=False,
                    na_values=["nan", "-nan", "NaN", "-NaN"])
    else:
        opts.update(na_filter=False)
    try:
        arr = pd.read_csv(io.BytesIO(data), **opts).to_numpy()
    except (ValueError, pd.errors.ParserError):
        _locate_bad_token(data, path, first_line, names)
        raise
    return arr


def _locate_bad_token(data, path, first_line, names):
    """Error path only: find the first field that is not a number and raise naming it."""
    for k, raw in enumerate(data.split(b"\n")):
        for col, tok in enumerate(raw.split()):
            try:
                float(tok)
            except ValueError:
                label = f" ({names[col]})" if names and col < len(names) else ""
                raise ReadError(path, f"field {tok.decode(errors='replace')!r} is not a number",
                                line=first_line + k, column=col + 1,
                                expected=f"a number in column {col + 1}{label}") from None


HEADER_BYTES = 1 << 16          # a frame header is far shorter than this
PIECE_BYTES = 1 << 26           # data are parsed in pieces of about 64 MiB
PROGRESS_MB = 256               # blocks larger than this report progress on stderr


def _parse_region(p, begin, end, ncols, n, step, first_line, names):
    """Parse rows from byte ``begin`` to ``end`` in pieces that end at a newline, into one
    preallocated (n, ncols) array, so memory stays near the array's size."""
    out = np.empty((n, ncols))
    row = 0
    line = first_line
    from .._progress import Progress

    total_mb = (end - begin) / 1e6
    bar = Progress(total_mb, "MB", f"{p.name}: parsing ", enabled=total_mb > PROGRESS_MB)
    with bar, open(p, "rb") as fh:
        fh.seek(begin)
        left = end - begin
        carry = b""
        while left > 0 or carry:
            piece = fh.read(min(PIECE_BYTES, left)) if left > 0 else b""
            left -= len(piece)
            piece = carry + piece
            if left > 0:
                cut = piece.rfind(b"\n") + 1
                if cut == 0:
                    carry = piece
                    continue
                piece, carry = piece[:cut], piece[cut:]
            else:
                carry = b""
            rows = piece.count(b"\n") + (0 if piece.endswith(b"\n") or not piece else 1)
            if row + rows > n:
                raise ReadError(p, f"frame at timestep {step} has more than {n} rows",
                                line=first_line + n,
                                expected="ITEM: TIMESTEP or the end of the file")
            block = parse_block(piece, ncols, p, line, names)
            if len(block) != rows:   # blank lines inside the block
                raise ReadError(p, "found an empty line", line=line + len(block),
                                expected=f"{ncols} fields")
            out[row:row + rows] = block
            row += rows
            line += rows
            bar.update(len(piece) / 1e6)
    if row < n:
        raise ReadError(p, f"frame at timestep {step} is truncated: {row} of {n} rows",
                        line=first_line + row, expected=f"{n} rows of {ncols} fields")
    return out


@dataclass
class DumpFrame:
    step: int
    time: float | None
    n: int
    kind: str                 # "ATOMS" or "ENTRIES"
    boundary: tuple           # e.g. ("pp", "ff", "ff")
    lo: np.ndarray
    hi: np.ndarray
    names: list
    data: np.ndarray          # (n, len(names))
    units: str | None = None

    def column(self, name):
        return self.data[:, self.names.index(name)]


def index_frames(path):
    """Byte offsets of every frame start (``ITEM: TIMESTEP``, or a UNITS/TIME item before it)
    and the 1-based line number of each start: ``(offsets, lines)``."""
    p = Path(path)
    size = p.stat().st_size
    with open(p, "rb") as fh:
        blank = size == 0 or not fh.read(4096).strip() and size <= 4096
    if blank:
        raise ReadError(p, "the file is empty", expected="a LAMMPS-style dump")
    with open(p, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        offsets = []
        pos = mm.find(b"ITEM: TIMESTEP")
        if pos != 0 and not mm[:pos].lstrip().startswith(b"ITEM:"):
            raise ReadError(p, "does not start with an ITEM: line", line=1,
                            expected="ITEM: TIMESTEP (a LAMMPS/LIGGGHTS text dump)")
        while pos >= 0:
            start = pos
            # an ITEM: TIME / ITEM: UNITS block just before belongs to this frame
            for item in (b"ITEM: TIME\n", b"ITEM: UNITS\n"):
                back = mm.rfind(item, max(0, start - 200), start)
                if back >= 0 and (not offsets or back > offsets[-1]):
                    start = min(start, back)
            offsets.append(start)
            pos = mm.find(b"ITEM: TIMESTEP", pos + 14)
        lines = [1]
        for a, b in zip(offsets[:-1], offsets[1:]):
            lines.append(lines[-1] + mm[a:b].count(b"\n"))
        # frames in time order: a timestep below the one before is a damaged or mixed file
        prev = None
        for k, off in enumerate(offsets):
            at = mm.find(b"ITEM: TIMESTEP", off)
            words = mm[at + 14:at + 80].split()
            try:
                step = int(words[0])
            except (ValueError, IndexError):
                continue        # read_dump_frame reports a bad timestep with its line
            if prev is not None and step < prev:
                line = lines[k] + mm[off:at].count(b"\n") + 1
                raise ReadError(p, f"timestep {step} follows timestep {prev}: frames out of "
                                   f"order", line=line,
                                expected="increasing timesteps (two runs appended to one file, "
                                         "or a reset_timestep? split the file by run)")
            prev = step
    return np.asarray(offsets, dtype=np.int64), np.asarray(lines, dtype=np.int64)


def read_dump_frame(path, index, k) -> DumpFrame:
    """Read frame ``k`` of a dump, given its ``index_frames`` result."""
    offsets, first_lines = index
    p = Path(path)
    start = int(offsets[k])
    with open(p, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        end = int(offsets[k + 1]) if k + 1 < len(offsets) else size
        fh.seek(start)
        chunk = fh.read(min(end - start, HEADER_BYTES))
    base_line = int(first_lines[k])
    lines = chunk.split(b"\n", 40)
    pos = 0
    step = n = None
    time = units = None
    boundary = ("pp", "pp", "pp")
    lo = np.zeros(3)
    hi = np.zeros(3)
    names = kind = None
    offset = 0
    count_at = 0

    def bad(msg, at, expected=None):
        raise ReadError(p, msg, line=base_line + at, expected=expected)

    def value(at, conv, what):
        if at >= len(lines):
            bad(f"the file ends inside the {what} item", at, expected=what)
        try:
            return conv(lines[at].split()[0])
        except (ValueError, IndexError):
            bad(f"{lines[at][:40].decode(errors='replace')!r} is not a {what}", at,
                expected=what)

    while pos < len(lines):
        text = lines[pos].decode(errors="replace").strip()
        offset += len(lines[pos]) + 1
        if not text.startswith("ITEM:"):
            bad(f"unexpected line {text[:40]!r}", pos, expected="an ITEM: header")
        item = text[5:].strip()
        if item == "TIMESTEP":
            step = value(pos + 1, int, "timestep (integer)")
            offset += len(lines[pos + 1]) + 1
            pos += 2
        elif item == "TIME":
            time = value(pos + 1, float, "time (number)")
            offset += len(lines[pos + 1]) + 1
            pos += 2
        elif item == "UNITS":
            units = lines[pos + 1].decode(errors="replace").strip()
            offset += len(lines[pos + 1]) + 1
            pos += 2
        elif item in ("NUMBER OF ATOMS", "NUMBER OF ENTRIES"):
            n = value(pos + 1, int, f"{item.lower()} (an integer count)")
            if n < 0:
                bad(f"{item.lower()} is {n}", pos + 1, expected="a count >= 0")
            count_at = pos + 1
            offset += len(lines[pos + 1]) + 1
            pos += 2
        elif item.startswith("BOX BOUNDS"):
            flags = item.split()[2:]
            bflags = [f for f in flags if f not in ("xy", "xz", "yz")]
            triclinic = len(bflags) != len(flags)
            if len(bflags) == 3:
                boundary = tuple(bflags)
            for a in range(3):
                at = pos + 1 + a
                try:
                    vals = [float(v) for v in lines[at].split()]
                    lo[a], hi[a] = vals[0], vals[1]
                except (ValueError, IndexError):
                    bad("a box-bounds line is not two numbers", at, expected="lo hi [tilt]")
                if triclinic and len(vals) > 2 and vals[2] != 0.0:
                    bad(f"a triclinic box (tilt {vals[2]:g}); stressgrid reads orthogonal boxes "
                        f"only", at, expected="tilt factors xy xz yz of 0")
                offset += len(lines[at]) + 1
            pos += 4
        elif item.startswith("ATOMS") or item.startswith("ENTRIES"):
            kind = "ATOMS" if item.startswith("ATOMS") else "ENTRIES"
            names = item.split()[1:]
            data_offset = offset
            first_data_line = base_line + pos + 1
            break
        else:
            bad(f"unknown item {item[:30]!r}", pos,
                expected="TIMESTEP, NUMBER OF ..., BOX BOUNDS, ATOMS or ENTRIES")
    if names is None:
        bad("the frame has no ATOMS or ENTRIES item", 0, expected="ITEM: ATOMS <columns>")
    if step is None or n is None:
        bad("the frame lacks its TIMESTEP or NUMBER OF item", 0)
    # every field is at least one character and one separator: refuse a count the bytes
    # that follow cannot hold before allocating its array (a short block that fits in memory
    # is read, and reported truncated at its last line)
    room = end - (start + data_offset)
    if n * 2 * len(names) > room + 1 and n * len(names) * 8 > PIECE_BYTES:
        bad(f"NUMBER OF {kind} says {n:,} rows of {len(names)} fields, but only {room:,} bytes "
            f"follow", count_at, expected=f"at most {room // (2 * len(names)):,} rows")
    data = _parse_region(p, start + data_offset, end, len(names), n, step, first_data_line, names)
    return DumpFrame(step, time, n, kind, boundary, lo, hi, names, data, units)
