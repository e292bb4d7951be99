"""What several readers share: integer id columns, unique ids, ids to rows, unit styles, the
contact points of sphere pairs, and the ``c_ID[k]`` / ``f_ID[k]`` column names of LAMMPS-style
dumps."""

from __future__ import annotations

import re
import weakref

import numpy as np

from ..errors import InputError, ReadError
from ..snapshot import first_non_integer
from ..units import UNIT_STYLES, dimensions

#: a dump column of a compute's vector, ``c_ID[k]``; of a fix's array, ``f_ID[k]``
COMPUTE_COLUMN = re.compile(r"^c_([^\[]+)\[(\d+)\]$")
FIX_COLUMN = re.compile(r"^f_([^\[]+)\[(\d+)\]$")


def int_column(values, path, name, first_line=None, column=None, what="an integer"):
    """``values`` (floats as parsed) as int64 ids; a NaN or non-integral value is a ReadError
    naming the file, the line (when ``first_line`` of the block is known) and the column."""
    values = np.asarray(values)
    if values.dtype.kind in "iu":
        return values.astype(np.int64)
    r = first_non_integer(values)
    if r >= 0:
        raise ReadError(path, f"{name} {float(values[r]):g} is not an integer",
                        line=None if first_line is None else first_line + r,
                        column=column, expected=f"{what} {name}")
    return values.astype(np.int64)


def unique_ids(ids, path, what="atom"):
    """Refuse a frame that lists one particle id twice (its contacts could not be matched)."""
    order = np.argsort(ids, kind="stable")
    dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if dup.size:
        k = int(dup[0])
        raise ReadError(path, f"{what} id {int(ids[order][k])} appears twice (rows "
                              f"{int(order[k]) + 1} and {int(order[k + 1]) + 1} of the frame)",
                        expected=f"unique {what} ids")
    return ids




def unit_dims(style):
    """Conversion factors to SI of a LAMMPS unit style (or a dict of them, as it is)."""
    if isinstance(style, dict):
        return style
    if style not in UNIT_STYLES:
        raise InputError(f"units: got {style!r}, expected one of {', '.join(UNIT_STYLES)} "
                         f"(LAMMPS unit styles)")
    return dimensions(style)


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
