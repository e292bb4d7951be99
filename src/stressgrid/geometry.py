"""Regions and grids, and which particle belongs to which (docs/formulas.md, Ownership)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import ArgumentTypeError, InputError

__all__ = ["Box", "Region", "Grid", "wrap_into", "min_image", "quaternion_to_matrix"]


def _max_cells() -> int:
    """How many grid cells fit: their partial sums (82 float64 each, about 0.7 kB) and the
    fields made from them in at most half the machine's memory."""
    import os

    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        memory = 8 << 30
    return int(memory // 2 // (2 * 82 * 8))


MAX_CELLS = _max_cells()


def show(value) -> str:
    """A value as a user reads it: numbers plainly (``6.5``, not ``np.float64(6.5)``)."""
    if isinstance(value, np.ndarray):
        return repr(value.tolist()) if value.size <= 12 else f"an array of shape {value.shape}"
    if isinstance(value, np.generic):
        return repr(value.item())
    if isinstance(value, (list, tuple)):
        inner = ", ".join(show(v) for v in value)
        return f"[{inner}]" if isinstance(value, list) else f"({inner}{',' if len(value) == 1 else ''})"
    if isinstance(value, str):
        return repr(value)
    if value is None or isinstance(value, (bool, int, float)):
        return repr(value)
    return f"a {type(value).__name__}"


def _vec3(value, name) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise InputError(f"{name}: got {show(value)}, expected 3 finite numbers")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: got {show(value)}, expected 3 finite numbers") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: got {show(value)}, expected 3 finite numbers")
    return arr


def min_image(d: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Difference vectors (n, 3) by the minimum-image convention on periodic axes (``period``
    > 0: the box length; 0: not periodic, unchanged)."""
    period = np.asarray(period, dtype=np.float64)
    if not np.any(period > 0):
        return d
    safe = np.where(period > 0, period, 1.0)
    return d - np.where(period > 0, period * np.round(d / safe), 0.0)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3), body to global, of unit quaternions (n, 4), scalar first
    (normalised first)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def wrap_into(x: np.ndarray, lo: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Map positions into ``[lo, lo + L)`` on periodic axes (``period > 0``); others unchanged."""
    if not np.any(period > 0):
        return x
    safe = np.where(period > 0, period, 1.0)
    shifted = lo + np.mod(x - lo, safe)
    return np.where(period > 0, shifted, x)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box region ``lo <= x <= hi`` (closed on every face,
    docs/formulas.md, Ownership).

    Examples
    --------
    >>> import stressgrid as sg
    >>> box = sg.Box((0, 0, 0), (1, 2, 3))
    >>> box.volume
    6.0
    """

    lo: np.ndarray
    hi: np.ndarray

    def __init__(self, lo, hi):
        lo = _vec3(lo, "Box lo")
        hi = _vec3(hi, "Box hi")
        if not np.all(hi > lo):
            raise InputError(f"Box: hi {hi.tolist()} must exceed lo {lo.tolist()} on every axis")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def volume(self) -> float:
        return float(np.prod(self.hi - self.lo))

    def contains(self, x: np.ndarray) -> np.ndarray:
        return np.all((x >= self.lo) & (x <= self.hi), axis=1)

    def as_grid(self) -> "Grid":
        return Grid(self.lo, self.hi, (1, 1, 1))


@dataclass(frozen=True)
class Region:
    """A general region: a membership test on centroids ``(n, 3) -> (n,) bool`` and a volume.

    Examples
    --------
    >>> import numpy as np, stressgrid as sg
    >>> ball = sg.Region(lambda x: np.linalg.norm(x, axis=1) <= 1.0, 4 / 3 * np.pi, name="ball")
    >>> bool(ball.contains(np.zeros((1, 3)))[0])
    True
    """

    test: Callable[[np.ndarray], np.ndarray]
    volume: float
    name: str = "region"

    def __post_init__(self):
        if not callable(self.test):
            raise InputError("Region: the membership test must be callable")
        try:
            v = float(self.volume)
        except (TypeError, ValueError):
            v = float("nan")
        if isinstance(self.volume, bool) or not (np.isfinite(v) and v >= np.finfo(float).tiny):
            raise InputError(f"Region: volume {show(self.volume)} must be a positive, finite "
                             f"number")

    def contains(self, x: np.ndarray) -> np.ndarray:
        inside = np.asarray(self.test(x), dtype=bool)
        if inside.shape != (len(x),):
            raise InputError(
                f"Region '{self.name}': the membership test returned shape {inside.shape}, "
                f"expected ({len(x)},)")
        return inside


@dataclass(frozen=True)
class Grid:
    """A regular grid of ``shape = (nx, ny, nz)`` box cells over ``[lo, hi]``.

    Cells are half-open ``[lo, hi)`` on every axis, the last cell of each axis closed, so each
    centroid inside the bounds belongs to exactly one cell. Flat cell numbers are C-ordered:
    ``(ix * ny + iy) * nz + iz``.
    """

    lo: np.ndarray
    hi: np.ndarray
    shape: tuple

    def __init__(self, lo, hi, shape):
        lo = _vec3(lo, "grid lo")
        hi = _vec3(hi, "grid hi")
        if not np.all(hi > lo):
            raise InputError(f"grid bounds: hi {hi.tolist()} must exceed lo {lo.tolist()} "
                             f"on every axis")
        bad = InputError(f"grid shape: got {show(shape)}, expected 3 positive integers")
        if isinstance(shape, (str, bytes)) or shape is None:
            raise ArgumentTypeError(str(bad))
        try:
            items = list(shape)
        except TypeError:
            raise ArgumentTypeError(str(bad)) from None
        if any(isinstance(s, (bool, np.bool_, str, bytes)) or s is None for s in items):
            raise ArgumentTypeError(str(bad))
        try:
            shp = tuple(int(s) for s in items)
        except (TypeError, ValueError, OverflowError):
            raise bad from None
        if len(shp) != 3 or min(shp) < 1 or any(int(s) != s for s in items):
            raise bad
        cells = int(np.prod(shp, dtype=object))
        if cells > MAX_CELLS:
            raise InputError(f"grid shape: {'x'.join(map(str, shp))} is {cells:,} cells, more "
                             f"than the {MAX_CELLS:,} whose sums fit in this machine's memory")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "shape", shp)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    @property
    def spacing(self) -> np.ndarray:
        return (self.hi - self.lo) / np.asarray(self.shape)

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.spacing))

    @property
    def centers(self) -> np.ndarray:
        """Cell centres, ``(nx, ny, nz, 3)``."""
        axes = [self.lo[a] + (np.arange(self.shape[a]) + 0.5) * self.spacing[a] for a in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def edges(self, axis: int) -> np.ndarray:
        return np.linspace(self.lo[axis], self.hi[axis], self.shape[axis] + 1)

    def cell_of(self, x: np.ndarray) -> np.ndarray:
        """Flat cell number of each position, -1 outside the bounds."""
        from ._kernels import grid_cells

        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
        return grid_cells(x, self.lo, self.hi, self.spacing, np.asarray(self.shape, np.int64))

    def index_of(self, point) -> tuple:
        """(ix, iy, iz) of the cell containing ``point``; error when it is outside."""
        p = _vec3(point, "probe point")
        flat = int(self.cell_of(p[None, :])[0])
        if flat < 0:
            raise InputError(f"probe point {p.tolist()} is outside the grid bounds "
                             f"{self.lo.tolist()} .. {self.hi.tolist()}")
        return tuple(int(v) for v in np.unravel_index(flat, self.shape))
