"""StressField: a stress tensor per grid cell, with per-cell counts, packing and fabric."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .measures import asymmetry as _asymmetry
from .measures import rai as _rai

__all__ = ["StressField", "COMPONENTS"]

COMPONENTS = ("xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz")


class StressField:
    """The stress of one formula over every cell of a grid.

    Attributes
    ----------
    grid : Grid
    formula : str
    sigma : (nx, ny, nz, 3, 3) array
        Stress per cell in Pa, force index first, tension positive
        (docs/formulas.md#conventions). Empty cells hold zeros.
    volume : float
        Volume of one cell (m^3).
    count : (nx, ny, nz) int array
        Particles whose centroid is in the cell.
    solid_fraction : (nx, ny, nz) array
        Volume of the cell's particles over the cell volume.
    coordination : (nx, ny, nz) array
        Mean number of particle–particle contacts per particle of the cell (NaN when empty).
    fabric : (nx, ny, nz, 3, 3) array
        Mean ``n ⊗ n`` over the particle–particle contacts of the cell's particles.
    n_internal, n_external, n_wall : (nx, ny, nz) arrays
        Internal contacts, external contact sides and wall contacts of each cell.
    kinetic : (nx, ny, nz, 3, 3) array or None
        The kinetic term, when asked for.
    sums : PartialSums
        What the field was computed from.
    whole : (3, 3) array or None
        The stress of the grid's box as one region, when ``grid_stress(..., whole=True)``.
    """

    def __init__(self, sums, formula, kinetic=False):
        self.sums = sums
        self.whole = None
        self.grid = sums.target
        self.formula = formula
        shp = tuple(sums.shape)
        self.volume = float(sums.cell_volume[0])
        self.sigma = sums.sigma(formula).reshape(shp + (3, 3))
        self._shp = shp
        self.count = sums.count.round().astype(np.int64).reshape(shp)
        self.kinetic = sums.kinetic().reshape(shp + (3, 3)) if kinetic else None

    @property
    def solid_fraction(self) -> np.ndarray:
        return self.sums.solid_volume.reshape(self._shp) / self.volume

    @property
    def coordination(self) -> np.ndarray:
        count, sides = self.sums.count, self.sums.sides
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, sides / count, np.nan).reshape(self._shp)

    @property
    def fabric(self) -> np.ndarray:
        sides = self.sums.sides
        fab = self.sums.fabric_sum / np.where(sides > 0, sides, 1.0)[:, None, None]
        return fab.reshape(self._shp + (3, 3))

    @property
    def n_internal(self) -> np.ndarray:
        return self.sums.n_internal.reshape(self._shp).round().astype(np.int64)

    @property
    def n_external(self) -> np.ndarray:
        return self.sums.n_external.reshape(self._shp).round().astype(np.int64)

    @property
    def n_wall(self) -> np.ndarray:
        return self.sums.n_wall.reshape(self._shp).round().astype(np.int64)

    @property
    def shape(self) -> tuple:
        return self.sigma.shape[:3]

    @property
    def centers(self) -> np.ndarray:
        """Cell centres, ``(nx, ny, nz, 3)``."""
        return self.grid.centers

    def rai(self) -> np.ndarray:
        """Relative asymmetry index of every cell (fraction), ``(nx, ny, nz)``."""
        return _rai(self.sigma)

    def asymmetry(self) -> np.ndarray:
        """Axis-independent asymmetry of every cell (fraction), ``(nx, ny, nz)``."""
        return _asymmetry(self.sigma)

    def total(self) -> np.ndarray:
        """Volume-weighted mean of the cells' stresses, ``(3, 3)``.

        For the additive formulas (drescher, bagi, desaxce, nicot2, desaxce2) this equals the
        stress of the region the cells cover. For weber and nicot it does not: a contact between
        two cells is internal to neither, so its ``f ⊗ l`` is in no cell.
        """
        return self.sigma.reshape(-1, 3, 3).sum(axis=0) / self.sigma[..., 0, 0].size

    def component(self, name: str) -> np.ndarray:
        """One component by name, e.g. ``"zz"``, ``(nx, ny, nz)``."""
        if name not in COMPONENTS:
            from .errors import InputError

            raise InputError(f"component: got {name!r}, expected one of {', '.join(COMPONENTS)}")
        k = COMPONENTS.index(name)
        return self.sigma[..., k // 3, k % 3]

    def to_frame(self) -> pd.DataFrame:
        """A tidy table, one row per cell."""
        nx, ny, nz = self.shape
        ix, iy, iz = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
        c = self.centers.reshape(-1, 3)
        d = {"ix": ix.ravel(), "iy": iy.ravel(), "iz": iz.ravel(),
             "x": c[:, 0], "y": c[:, 1], "z": c[:, 2], "formula": self.formula,
             "count": self.count.ravel(), "solid_fraction": self.solid_fraction.ravel(),
             "coordination": self.coordination.ravel(),
             "internal": self.n_internal.ravel(), "external": self.n_external.ravel(),
             "wall": self.n_wall.ravel()}
        s = self.sigma.reshape(-1, 9)
        for k, name in enumerate(COMPONENTS):
            d["s_" + name] = s[:, k]
        d["rai"] = self.rai().ravel()
        d["asymmetry"] = self.asymmetry().ravel()
        if self.kinetic is not None:
            kin = self.kinetic.reshape(-1, 9)
            for k, name in enumerate(COMPONENTS):
                d["kin_" + name] = kin[:, k]
        return pd.DataFrame(d)

    def to_h5(self, path, overwrite=False):
        """Write the field to HDF5 (layout in docs/formats.md, "Grid fields")."""
        from pathlib import Path

        import h5py

        from .output.files import atomic_output

        with atomic_output(path, overwrite) as tmp, h5py.File(tmp, "w") as f:
            f.attrs["format"] = "stressgrid-field"
            f.attrs["schema_version"] = 1
            f.attrs["formula"] = self.formula
            f.attrs["lo"] = self.grid.lo
            f.attrs["hi"] = self.grid.hi
            f.attrs["shape"] = np.asarray(self.shape)
            f.attrs["cell_volume"] = self.volume
            for name, data in (("sigma", self.sigma), ("count", self.count),
                               ("solid_fraction", self.solid_fraction),
                               ("coordination", self.coordination), ("fabric", self.fabric),
                               ("rai", self.rai()), ("centers", self.centers)):
                f.create_dataset(name, data=data, compression="gzip")
        return Path(path)

    def to_vtk(self, path, overwrite=False):
        """Write the field as VTK image data (``.vti``); see :func:`stressgrid.output.vtk`."""
        from .output.vtk import write_field
        return write_field(self, path, overwrite=overwrite)

    def __repr__(self):
        return f"<StressField {self.formula} {self.shape[0]}x{self.shape[1]}x{self.shape[2]}>"
