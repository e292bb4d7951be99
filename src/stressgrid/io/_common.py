"""Checks every reader shares: compressed files, integer id columns, unique particle ids."""

from __future__ import annotations

import numpy as np

from ..errors import ReadError
from ..snapshot import first_non_integer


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


