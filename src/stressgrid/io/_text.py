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


def parse_block(data, ncols: int, path, first_line: int, names=None, out=None,
                counts=None) -> np.ndarray:
    """Parse ``data`` (bytes or a memoryview of them: whitespace-separated numbers, one row a
    line) into ``(rows, ncols)``, written into ``out`` when it is given (its rows must match).

    ``first_line`` is the 1-based file line of the block's first row, for error messages;
    ``counts``: the block's :func:`_field_counts`, when the caller has them already.
    """
    buf = np.frombuffer(data, dtype=np.uint8)
    if _blank(buf):
        return np.zeros((0, ncols))
    nlines, bad, count, layout = counts if counts is not None else _field_counts(buf, ncols)
    if bad >= 0:
        what = "an empty line" if count == 0 else f"{count} fields"
        raise ReadError(path, f"found {what}", line=first_line + bad,
                        expected=f"{ncols} fields" + (f" ({' '.join(names)})" if names else ""))
    if layout != 2:
        return _parse_arrow(data, ncols, layout, path, first_line, names, nlines, out)
    data = bytes(data)
    special = b"n" in data or b"N" in data          # nan / inf need pandas' NA handling
    opts = dict(header=None, engine="c", dtype=np.float64, sep=r"\s+", names=list(range(ncols)))
    if special:
        opts.update(na_filter=True, keep_default_na=False, na_values=NA_TOKENS)
    else:
        opts.update(na_filter=False)
    try:
        arr = pd.read_csv(io.BytesIO(data), **opts).to_numpy()
    except (ValueError, pd.errors.ParserError):
        _locate_bad_token(data, path, first_line, names)
        raise
    if out is not None:
        out[:] = arr
        return out
    return arr


NA_TOKENS = ["nan", "-nan", "NaN", "-NaN"]


def _parse_arrow(data, ncols, trailing, path, first_line, names, nlines, out=None):
    """Single-space separated rows (``trailing``: one space at each line's end, as LAMMPS
    writes) by pyarrow's CSV reader, on every thread; NaN tokens become NaN."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    cols = [f"c{k}" for k in range(ncols + trailing)]
    try:
        table = pa_csv.read_csv(
            pa.py_buffer(data),
            read_options=pa_csv.ReadOptions(column_names=cols, block_size=1 << 22),
            parse_options=pa_csv.ParseOptions(delimiter=" "),
            convert_options=pa_csv.ConvertOptions(
                column_types={c: pa.float64() for c in cols[:ncols]},
                include_columns=cols[:ncols], null_values=NA_TOKENS, strings_can_be_null=False,
                quoted_strings_can_be_null=False))
    except (pa.ArrowInvalid, ValueError) as exc:
        _locate_bad_token(bytes(data), path, first_line, names)
        # a token Python reads as a number but a dump would not hold (1_000, infinity)
        raise ReadError(path, f"a field is not a plain number ({str(exc).splitlines()[0]})",
                        line=first_line, expected="numbers such as 1, -2.5, 1e-3, nan") from None
    if table.num_rows != nlines:
        raise ReadError(path, f"read {table.num_rows} rows where the block has {nlines} lines",
                        line=first_line, expected="one row of numbers a line")
    if out is None:
        out = np.empty((nlines, ncols))
    for k in range(ncols):
        out[:, k] = table.column(k).to_numpy(zero_copy_only=False)
    return out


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


def _pieces(p, begin, end, ncols, n, step, first_line, names, piece_bytes=PIECE_BYTES,
            out=None):
    """Parse the rows from byte ``begin`` to ``end`` in pieces of about ``piece_bytes`` that end
    at a newline; yield ``(row, block)`` for each (``block``: the piece's rows, a view of
    ``out`` when given). The pieces are read into one reused buffer (the few bytes of a line cut
    by a piece move to its front); a frame with more or fewer than ``n`` rows is a ReadError."""
    row = 0
    line = first_line
    from .._progress import Progress

    total_mb = (end - begin) / 1e6
    bar = Progress(total_mb, "MB", f"{p.name}: parsing ", enabled=total_mb > PROGRESS_MB)
    buf = bytearray(min(piece_bytes, max(end - begin, 1)) + min(piece_bytes, HEADER_BYTES))
    view = memoryview(buf)
    carry = 0                               # bytes of a cut line at the front of buf
    with bar, open(p, "rb") as fh:
        fh.seek(begin)
        left = end - begin
        while left > 0 or carry:
            want = min(piece_bytes - carry if carry < piece_bytes else len(buf) - carry, left)
            if want <= 0 and left > 0:      # one line longer than the buffer: grow it
                view.release()
                buf.extend(bytearray(len(buf)))
                view = memoryview(buf)
                continue
            got = fh.readinto(view[carry:carry + want]) if want > 0 else 0
            left -= got
            size = carry + got
            if left > 0:
                cut = buf.rfind(b"\n", 0, size) + 1
                if cut == 0:                # no newline yet: read more first
                    carry = size
                    if got == 0:
                        left = 0
                    continue
            else:
                cut = size
            piece = view[:cut]
            pbuf = np.frombuffer(piece, dtype=np.uint8)
            counts = (0, -1, 0, 0) if _blank(pbuf) else _field_counts(pbuf, ncols)
            del pbuf
            rows = counts[0]
            if row + rows > n:
                raise ReadError(p, f"frame at timestep {step} has more than {n} rows",
                                line=first_line + n,
                                expected="ITEM: TIMESTEP or the end of the file")
            block = parse_block(piece, ncols, p, line, names,
                                out=None if out is None else out[row:row + rows], counts=counts)
            del piece
            if len(block) != rows:   # blank lines inside the block
                raise ReadError(p, "found an empty line", line=line + len(block),
                                expected=f"{ncols} fields")
            if rows:
                yield row, block
            row += rows
            line += rows
            bar.update(cut / 1e6)
            rest = size - cut
            buf[:rest] = buf[cut:size]
            carry = rest
            if left == 0 and rest == 0:
                break
    view.release()
    if row < n:
        raise ReadError(p, f"frame at timestep {step} is truncated: {row} of {n} rows",
                        line=first_line + row, expected=f"{n} rows of {ncols} fields")


def _parse_region(p, begin, end, ncols, n, step, first_line, names):
    """All the rows of a frame in one preallocated (n, ncols) array, parsed piece by piece into
    it (memory stays near the array's size)."""
    out = np.empty((n, ncols))
    for _ in _pieces(p, begin, end, ncols, n, step, first_line, names, out=out):
        pass
    return out


@numba.njit(cache=True, nogil=True)
def _blank(buf):
    """True when the bytes are only white space (stops at the first other byte)."""
    for k in range(buf.shape[0]):
        c = buf[k]
        if c != 32 and c != 10 and c != 9 and c != 13:
            return False
    return True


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


def read_dump_frame(path, index, k, chunk_rows=None) -> DumpFrame:
    """Read frame ``k`` of a dump, given its ``index_frames`` result. With ``chunk_rows``, only
    its header: ``frame.chunks()`` then yields DumpFrames of consecutive pieces of its rows
    (at most about ``chunk_rows`` rows each, more for rows shorter than two bytes a field)."""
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
    if chunk_rows is not None:
        # the header now, the rows piece by piece as the caller iterates over .chunks
        head = DumpFrame(step, time, n, kind, boundary, lo, hi, names, None, units)
        per_row = max(room / max(n, 1), 2.0 * len(names))
        piece = max(256, int(int(chunk_rows) * per_row))

        def chunks():
            for _, block in _pieces(p, start + data_offset, end, len(names), n, step,
                                    first_data_line, names, piece_bytes=piece):
                yield DumpFrame(step, time, len(block), kind, boundary, lo, hi, names, block,
                                units)
        def rows(begin, stop, row0, count):
            """Rows ``row0`` to ``row0 + count - 1``, which lie in bytes ``[begin, stop)``."""
            parts = [block for _, block in _pieces(
                p, begin, stop, len(names), count, step, first_data_line + row0, names,
                piece_bytes=piece)]
            data = parts[0] if len(parts) == 1 else np.concatenate(parts)
            return DumpFrame(step, time, count, kind, boundary, lo, hi, names, data, units)
        head.chunks = chunks
        head.rows = rows
        head.region = (start + data_offset, end, first_data_line)
        return head
    data = _parse_region(p, start + data_offset, end, len(names), n, step, first_data_line, names)
    return DumpFrame(step, time, n, kind, boundary, lo, hi, names, data, units)


def block_offsets(path, begin, end, n, rows, comm):
    """Byte offsets of the first row of every block of ``rows`` rows in the ``n`` rows that
    fill bytes ``[begin, end)`` of a file, found by the ranks of ``comm`` together: each counts
    the newlines of an equal share of the bytes, and the rank whose share holds a block's first
    row finds its offset. Returns ``nb + 1`` offsets (the last is ``end``) on every rank."""
    p = Path(path)
    nb = -(-n // rows)
    rank, size = comm.Get_rank(), comm.Get_size()
    lo = begin + (end - begin) * rank // size
    hi = begin + (end - begin) * (rank + 1) // size
    counts = []
    with open(p, "rb") as fh:
        fh.seek(lo)
        at = lo
        while at < hi:
            data = fh.read(min(PIECE_BYTES, hi - at))
            if not data:
                break
            counts.append(data.count(b"\n"))
            at += len(data)
        before = comm.exscan(sum(counts)) if size > 1 else 0
        before = before or 0
        found = {}
        seen = before
        for piece, count in enumerate(counts):
            # row m (m >= 1) starts just after the m-th newline of the region
            firsts = [b for b in range(1, nb) if seen < b * rows <= seen + count]
            if firsts:
                start = lo + piece * PIECE_BYTES
                fh.seek(start)
                data = np.frombuffer(fh.read(min(PIECE_BYTES, hi - start)), dtype=np.uint8)
                newlines = np.flatnonzero(data == 10)
                for b in firsts:
                    found[b] = start + int(newlines[b * rows - seen - 1]) + 1
            seen += count
    merged = {}
    for part in comm.allgather(found):
        merged.update(part)
    missing = [b for b in range(1, nb) if b not in merged]
    if missing:
        raise ReadError(p, f"the frame is truncated: row {missing[0] * rows + 1} of {n} is "
                           f"missing", expected=f"{n} rows")
    return [begin] + [merged[b] for b in range(1, nb)] + [end]
